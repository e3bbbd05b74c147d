"""The mainNet as a network: parameter layout, flat <-> layer conversion, starting weights, and the
numpy reference evaluation.

A mainNet (spec/FORMAT.md, "mainnet entries") is a plain MLP on the angle features x of
``brdfz.features`` to the mapped value y: layers ``h = relu(h @ W + b)`` with W of shape (in, out),
ReLU after every layer including the last; f_r = ``unmap_values(y)``. The default widths are the
paper's 4 -> 16 -> 32 -> 32 -> 16 -> 3 (2,259 parameters). Parameters are flattened in storage
order: W1 (row-major), b1, W2, b2, ...
"""

from __future__ import annotations

import math

import numpy as np

from ...errors import ModelError

DEFAULT_WIDTHS = (4, 16, 32, 32, 16, 3)
DECODE_CHUNK = 1 << 15  # rows per evaluation chunk


def layer_shapes(widths) -> list[tuple[tuple[int, int], tuple[int]]]:
    return [((int(a), int(b)), (int(b),)) for a, b in zip(widths[:-1], widths[1:])]


def param_count(widths) -> int:
    return sum(a * b + b for (a, b), _ in layer_shapes(widths))


def widths_of(layers) -> tuple[int, ...]:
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


def mainnet_eval_numpy(layers, x, chunk: int = DECODE_CHUNK, last_relu: bool = True) -> np.ndarray:
    """Reference evaluation in the layers' dtype (float32 normally): (N, 4) -> mapped y (N, 3).
    ``last_relu=False``: no ReLU after the last layer (a latent entry's residual network)."""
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


def residual_eval_numpy(layers, x) -> np.ndarray:
    """A latent entry's residual network at features x: (N, 4) -> (N, 3) mapped correction, of
    either sign (spec/FORMAT.md section 7.1: no ReLU after the last layer)."""
    return mainnet_eval_numpy(layers, x, last_relu=False)
