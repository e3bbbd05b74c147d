"""The mainNet of spec/FORMAT.md section 10: its angle features, value mapping, numpy evaluation,
sizes and parameter layout, the one definition the archive reader, the encoder, the renderers and
the exporters (and the NP model's own brdfz-np7 conventions) share.

A mainNet is a plain MLP on the angle features ``x`` (4 wide) to a mapped RGB value ``y`` (3 wide):
dense layers ``h = relu(h @ W + b)``, ``W`` of shape (in, out), ReLU after every layer including the
last (a latent entry's residual network, spec section 7.1, has none after its last layer).

    x   = (sqrt(theta_h / (pi/2)), theta_d / (pi/2), sin(2 phi_d), cos(2 phi_d))
    f_r = expm1(expm1(expm1(expm1(0.15 * y))))      per RGB channel, 1/sr, linear RGB
    f_r = 0 where cos theta_i <= 0 or cos theta_o <= 0

The square root is MERL's own theta_h warp: it spreads the specular peak over the input range, so a
ReLU network needs fewer kinks to represent a sharp highlight. 2 phi_d makes the features invariant
under the reciprocity symmetry phi_d -> phi_d + pi. The mapping y = log1p^4(f_r) / 0.15 (the
paper's) makes highlights of 1e4 /sr and dark diffuse values of 1e-3 /sr both matter to a squared
error. The default widths are the paper's 4 -> 16 -> 32 -> 32 -> 16 -> 3 (2,259 parameters);
parameters are flattened in storage order: W1 (row-major), b1, W2, b2, ...
"""

from __future__ import annotations

import math

import numpy as np

from .errors import ModelError
from .geometry import cos_terms

HALF_PI = np.pi / 2
Y_SCALE = 0.15
N_FEATURES = 4
DEFAULT_WIDTHS = (4, 16, 32, 32, 16, 3)
DECODE_CHUNK = 1 << 15  # rows per evaluation chunk: memory stays bounded on a full table


# --- features and value mapping -----------------------------------------------------------------

def mainnet_features(theta_h, theta_d, phi_d) -> np.ndarray:
    """Rusinkiewicz angles (radians, broadcast) -> features x, shape (N, 4), float32.

    Computed in float64, rounded once to float32. ``theta_h`` below 0 is clamped to 0.
    """
    th, td, pd = np.broadcast_arrays(
        *(np.asarray(a, dtype=np.float64).ravel() for a in (theta_h, theta_d, phi_d))
    )
    x = np.stack(
        [np.sqrt(np.clip(th, 0.0, None) / HALF_PI), td / HALF_PI, np.sin(2 * pd), np.cos(2 * pd)],
        axis=-1,
    )
    return x.astype(np.float32)


def mainnet_angles(x) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Features x (N, 4) -> the Rusinkiewicz angles they stand for (float64; phi_d in [0, pi))."""
    x = np.asarray(x, np.float64)
    th = np.clip(x[:, 0], 0, None) ** 2 * HALF_PI
    td = x[:, 1] * HALF_PI
    pd = np.mod(0.5 * np.arctan2(x[:, 2], x[:, 3]), np.pi)
    return th, td, pd


def unmap_output(y) -> np.ndarray:
    """Mapped output y -> f_r (1/sr): expm1 applied four times to 0.15 * y. float64, +inf on overflow."""
    v = Y_SCALE * np.asarray(y, dtype=np.float64)
    with np.errstate(over="ignore"):
        for _ in range(4):
            v = np.expm1(v)
    return v


def map_output(f_r) -> np.ndarray:
    """Inverse of :func:`unmap_output` (training targets): log1p four times, divided by 0.15."""
    v = np.asarray(f_r, dtype=np.float64)
    for _ in range(4):
        v = np.log1p(v)
    return v / Y_SCALE


def unmap_values(y) -> np.ndarray:
    """:func:`unmap_output` with mapped values below 0 taken as 0 (spec: a decoder's or a residual's
    output may be negative), float64."""
    return unmap_output(np.clip(np.asarray(y, dtype=np.float64), 0, None))


def map_values(f) -> np.ndarray:
    """:func:`map_output` of f_r with values below 0 taken as 0, float32 (fitting targets)."""
    return map_output(np.clip(np.asarray(f, dtype=np.float64), 0, None)).astype(np.float32)


# --- the network --------------------------------------------------------------------------------

def _layers_of(layers):
    return layers.layers if hasattr(layers, "layers") else layers


def mainnet_eval(layers, x, last_relu: bool = True, chunk: int = DECODE_CHUNK) -> np.ndarray:
    """The MLP at features x (N, 4) -> mapped y (N, 3), in the layers' dtype (float32 for stored
    networks). ``layers``: [(W (in, out), b (out,)), ...] or an entry with ``.layers``.
    ``last_relu=False``: no ReLU after the last layer (a residual network: the output may be negative).
    Evaluated ``chunk`` rows at a time; the chunking is part of the result's last bits (a BLAS product
    of a row depends on how many rows are multiplied together), so every caller uses the same."""
    layers = _layers_of(layers)
    dt = np.result_type(*(np.asarray(W).dtype for W, _ in layers))
    x = np.asarray(x, dt).reshape(-1, np.shape(layers[0][0])[0])
    out = np.empty((x.shape[0], np.shape(layers[-1][0])[1]), dt)
    for s in range(0, x.shape[0], chunk):
        h = x[s:s + chunk]
        for i, (W, b) in enumerate(layers):
            h = h @ np.asarray(W, dt)
            h += np.asarray(b, dt)
            if last_relu or i < len(layers) - 1:
                np.maximum(h, 0, out=h)
        out[s:s + chunk] = h
    return out


def residual_eval(layers, x) -> np.ndarray:
    """A latent entry's residual network (spec section 7.1) at features x: (N, 4) -> (N, 3) mapped
    correction of either sign (:func:`mainnet_eval` without the ReLU after its last layer)."""
    return mainnet_eval(layers, x, last_relu=False)


def mainnet_brdf(layers, theta_h, theta_d, phi_d) -> np.ndarray:
    """f_r (N, 3) of a mainNet at Rusinkiewicz angles, 0 below the horizon (the whole spec pipeline)."""
    th, td, pd = np.broadcast_arrays(
        *(np.asarray(a, dtype=np.float64).ravel() for a in (theta_h, theta_d, phi_d))
    )
    f = unmap_output(mainnet_eval(layers, mainnet_features(th, td, pd)))
    ci, co = cos_terms(th, td, pd)
    f[(ci <= 0) | (co <= 0)] = 0.0
    return f


# --- sizes and parameter layout -----------------------------------------------------------------

def layer_shapes(widths) -> list[tuple[tuple[int, int], tuple[int]]]:
    return [((int(a), int(b)), (int(b),)) for a, b in zip(widths[:-1], widths[1:])]


def param_count(widths) -> int:
    return sum(a * b + b for (a, b), _ in layer_shapes(widths))


def widths_of(layers) -> tuple[int, ...]:
    layers = _layers_of(layers)
    return (int(np.shape(layers[0][0])[0]),) + tuple(int(np.shape(W)[1]) for W, _ in layers)


def flatten_layers(layers) -> np.ndarray:
    """Layers -> flat float32 vector in storage order: W1 (row-major), b1, W2, b2, ..."""
    return np.concatenate([np.asarray(t, np.float32).ravel() for W, b in layers for t in (W, b)])


def unflatten_params(params, widths=DEFAULT_WIDTHS) -> list[tuple[np.ndarray, np.ndarray]]:
    """Flat parameter vector (P,) (or (1, P)) -> [(W (in, out), b (out,)), ...] float32 copies."""
    p = np.asarray(params, np.float32).reshape(-1)
    if p.size != param_count(widths):
        raise ModelError(f"{p.size} mainNet parameters do not fit widths {list(widths)} "
                         f"({param_count(widths)} needed)")
    out, pos = [], 0
    for (a, b), _ in layer_shapes(widths):
        W = p[pos:pos + a * b].reshape(a, b).copy()
        pos += a * b
        out.append((W, p[pos:pos + b].copy()))
        pos += b
    return out


# --- random weights -----------------------------------------------------------------------------

def init_layers(widths=DEFAULT_WIDTHS, seed: int = 0, y_mean=None) -> list[tuple[np.ndarray, np.ndarray]]:
    """A random starting mainNet (He-normal weights, zero hidden biases). The last layer starts
    small with its bias at ``y_mean`` (per channel) so that no output starts dead under the ReLU."""
    rng = np.random.default_rng([seed, 4242])
    layers = []
    n = len(widths) - 1
    for i, ((a, b), _) in enumerate(layer_shapes(widths)):
        std = math.sqrt(2.0 / a) * (0.1 if i == n - 1 else 1.0)
        W = rng.normal(0.0, std, (a, b)).astype(np.float32)
        bias = np.full(b, 0.01, np.float32)
        if i == n - 1:
            bias = np.full(b, 0.5, np.float32) if y_mean is None else np.asarray(y_mean, np.float32).copy()
        layers.append((W, bias))
    return layers


def random_layers(widths=DEFAULT_WIDTHS, seed: int = 0) -> list[tuple[np.ndarray, np.ndarray]]:
    """He-initialised float32 weights and small random biases (tests, examples, test vectors)."""
    rng = np.random.default_rng(seed)
    return [
        (rng.normal(0, np.sqrt(2.0 / a), (a, b)).astype(np.float32), rng.normal(0, 0.05, b).astype(np.float32))
        for a, b in zip(widths[:-1], widths[1:])
    ]
