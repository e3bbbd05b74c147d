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
