"""The angle features and value mapping shared by the NP model, the mainNets and the spec.

x = (sqrt(theta_h / (pi/2)), theta_d / (pi/2), sin 2 phi_d, cos 2 phi_d). The square root is MERL's
own theta_h warp: it spreads the specular peak over the input range, so a ReLU network needs
fewer kinks to represent a sharp highlight. 2 phi_d makes the features invariant under the
reciprocity symmetry phi_d -> phi_d + pi.

y = log1p(log1p(log1p(log1p(f_r)))) / 0.15 per channel (the paper's compressive mapping), so that
highlights of 1e4 /sr and dark diffuse values of 1e-3 /sr both matter to a squared error.
"""

from __future__ import annotations

import numpy as np

Y_SCALE = 0.15
N_FEATURES = 4


def angle_features(theta_h, theta_d, phi_d) -> np.ndarray:
    theta_h = np.asarray(theta_h, dtype=np.float64)
    return np.stack(
        [np.sqrt(np.clip(theta_h, 0, None) / (np.pi / 2)), np.asarray(theta_d) / (np.pi / 2),
         np.sin(2 * np.asarray(phi_d)), np.cos(2 * np.asarray(phi_d))], axis=-1,
    ).astype(np.float32)


def map_values(f: np.ndarray) -> np.ndarray:
    v = np.clip(np.asarray(f, dtype=np.float64), 0, None)
    for _ in range(4):
        v = np.log1p(v)
    return (v / Y_SCALE).astype(np.float32)


def unmap_values(y: np.ndarray) -> np.ndarray:
    v = Y_SCALE * np.clip(np.asarray(y, dtype=np.float64), 0, None)
    for _ in range(4):
        v = np.expm1(v)
    return v


RENDER_WEIGHT_FLOOR = 0.05


def render_weight(x, floor: float = RENDER_WEIGHT_FLOOR) -> np.ndarray:
    """Per-point loss weight ``floor + cos(theta_i) cos(theta_o)``, from the features alone.

    A rendering sees f_r times cos theta_i, from viewers at cos theta_o > 0 mostly facing the
    light: grazing entries hardly reach an image. The floor keeps them from being ignored.
    With x = (sqrt(th/(pi/2)), td/(pi/2), sin 2pd, cos 2pd): cos_i cos_o = cos^2 th cos^2 td
    - sin^2 th sin^2 td cos^2 pd, and cos^2 pd = (1 + cos 2pd) / 2.
    """
    x = np.asarray(x, np.float64)
    th = x[:, 0] ** 2 * (np.pi / 2)
    td = x[:, 1] * (np.pi / 2)
    cos2pd = 0.5 * (1.0 + x[:, 3])
    cc = (np.cos(th) * np.cos(td)) ** 2 - (np.sin(th) * np.sin(td)) ** 2 * cos2pd
    return (floor + np.clip(cc, 0.0, 1.0)).astype(np.float32)
