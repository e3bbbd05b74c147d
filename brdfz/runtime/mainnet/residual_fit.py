"""A residual network for a latent entry (the ``small`` level of ``brdfz encode --level``): a small
network whose output is added to the decoder's mapped output (spec/FORMAT.md section 7.1,
correction kinds 4-7), fitted so that the latent entry renders closer to its input.

The latent's decoder stays fixed: the fit only needs its mapped output at the fitting points, so
one decoder pass over them and ~1,500 Adam steps of a 4-8-8-3 network take 2-3 s. The loss is the
mapped error of what the decoder computes, ``max(y + offset + r(x), 0)``, against the input's
mapped value with the entry's gain and mean-cosine form divided out. Fitting sets, as for the
mainNet levels (``input_fit``):

- ``table``: 65,536 bins of the input as a dense table (``sampling.observations_table``) drawn by
  the ``highlight`` objective (80% by the linear render error a mapped error causes there);
- ``samples``, for an RGL file: its measured samples plus 32,768 points of its interpolation
  clipped at the largest measured value. The table's bins of an RGL file carry the
  interpolation's grazing spikes, which a table fit chases; which set renders better differs from
  file to file, so ``levels.with_residual`` fits both and chooses by renders.

The residual's last layer starts at zero, so every fit starts from the latent entry itself.
"""

from __future__ import annotations

import numpy as np

from .finetune import BATCH, LR, _batches, _NumpyAdam, lr_at, merl_bin_measure, objective_points, render_weights
from ..refine import PointDecoder
from .threads import SingleThreaded

RESIDUAL_WIDTHS = (4, 8, 8, 3)
RESIDUAL_DTYPE = "float16"
RESIDUAL_STEPS = 1500
RESIDUAL_POINTS = 65536  # bins of the dense table fitted on
INTERPOLANT_POINTS = 32768  # points of an RGL file's own interpolation beside its samples


def residual_loss_and_grads(layers, x, y, base):
    """L = mean ||max(base + r(x), 0) - y||^2 over points and channels, r the network without its
    last ReLU, and dL/d(W, b) per layer (computed in the layers' dtype)."""
    dt = np.result_type(*(np.asarray(W).dtype for W, _ in layers))
    x, y, base = (np.asarray(a, dt) for a in (x, y, base))
    n, c = y.shape
    acts = [x]
    h = x
    last = len(layers) - 1
    for i, (W, b) in enumerate(layers):
        h = h @ W
        h += b
        if i == last:
            h += base
        np.maximum(h, 0, out=h)
        acts.append(h)
    r = acts[-1] - y
    loss = float(np.mean(r * r))
    g = (2.0 / (n * c)) * r
    grads = [None] * len(layers)
    for i in range(last, -1, -1):
        g = g * (acts[i + 1] > 0)
        grads[i] = (acts[i].T @ g, g.sum(axis=0))
        if i:
            g = g @ layers[i][0].T
    return loss, grads


def initial_residual(widths=RESIDUAL_WIDTHS, seed: int = 0):
    """He-normal hidden layers and a zero last layer: r(x) = 0, so the fit starts at the latent."""
    rng = np.random.default_rng([seed, 5151])
    layers = []
    pairs = list(zip(widths[:-1], widths[1:]))
    for i, (a, b) in enumerate(pairs):
        if i == len(pairs) - 1:
            layers.append((np.zeros((a, b), np.float32), np.zeros(b, np.float32)))
        else:
            layers.append((rng.normal(0.0, np.sqrt(2.0 / a), (a, b)).astype(np.float32), np.full(b, 0.01, np.float32)))
    return layers


def train_residual(layers, x, y, base, steps: int, seed: int = 0, lr: float = LR, batch: int = BATCH):
    """Adam on mini-batches (the fine-tuning's schedule and batch sequence); float32 layers."""
    params = [np.array(t, np.float32) for W, b in layers for t in (W, b)]
    adam = _NumpyAdam(params)
    x, y, base = (np.ascontiguousarray(a, np.float32) for a in (x, y, base))
    with SingleThreaded(False):
        for step, idx in enumerate(_batches(x.shape[0], steps, batch, seed, salt=91)):
            xb, yb, bb = (x, y, base) if idx is None else (x[idx], y[idx], base[idx])
            pairs = [(params[2 * i], params[2 * i + 1]) for i in range(len(params) // 2)]
            _, grads = residual_loss_and_grads(pairs, xb, yb, bb)
            adam.step(params, [t for gw, gb in grads for t in (gw, gb)], lr_at(step, steps, lr))
    return [(params[2 * i], params[2 * i + 1]) for i in range(len(params) // 2)]


def residual_targets(table, runtime, z, correction, mean_cos_input: bool, seed: int = 0,
                     points: int = RESIDUAL_POINTS):
    """(features x, base, target y) at the fitting points: ``points`` valid bins of the table drawn
    by the ``highlight`` objective. base is the decoder's mapped output there (evaluated at the bin
    centres, only there: the decoder is what costs) plus the entry's offset; y the input's f_r with
    the entry's gain and mean-cosine form divided out, in the decoder's value mapping (what
    max(base + r, 0) should equal)."""
    from ...brdf import MERL_SCALE, merl_geometric_mask, merl_grid_angles
    from ..grid import grid_mean_cos, merl_grid_features

    mask = merl_geometric_mask()
    f = table.stored[mask] * MERL_SCALE
    ok = np.all(np.isfinite(f) & (table.stored[mask] >= 0), axis=1)
    f = np.where(ok[:, None], f, 0.0)
    th, td, pd = (g[mask] for g in merl_grid_angles())
    valid = np.flatnonzero(ok)
    w = render_weights(th[valid], td[valid], pd[valid], f[valid], merl_bin_measure(th[valid], td[valid]))
    pick = valid[objective_points(valid.size, points, "highlight", w, seed, salt=1)]
    base = PointDecoder(runtime, th[pick], td[pick], pd[pick]).mapped(z)
    ft = f[pick]
    if correction is not None:
        c = np.asarray(correction, np.float64)
        base = base + c[3:]
        ft = ft * np.exp(-c[:3])
    if mean_cos_input:
        ft = ft * grid_mean_cos()[pick][:, None]
    y = runtime.conventions.map_values(ft)  # the decoder's own value mapping, where r is added
    return merl_grid_features()[pick], base, np.asarray(y, np.float64)


def sample_targets(obs, runtime, z, correction, mean_cos_input: bool, seed: int = 0,
                   points: int = INTERPOLANT_POINTS):
    """(features x, base, target y) as :func:`residual_targets`, at an input's measured samples
    plus ``points`` uniform points of its own interpolation clipped at the largest measured value
    per channel (an RGL file: the samples are what was measured; its interpolation at the bin
    centres reaches 1e6-5e7 1/sr at grazing angles where most files' samples peak far lower)."""
    from ...mainnet import mainnet_features
    from ...geometry import mean_cos
    from .sampling import uniform_angles

    ok = np.all(np.isfinite(obs.rgb), axis=1)
    th, td, pd, f = obs.theta_h[ok], obs.theta_d[ok], obs.phi_d[ok], np.asarray(obs.rgb[ok], np.float64)
    if obs.interpolant is not None and points:
        t2, d2, p2 = uniform_angles(np.random.default_rng([seed, 4]), points)
        f2 = np.asarray(obs.interpolant(t2, d2, p2), np.float64).reshape(-1, 3)
        f2 = np.minimum(f2, np.max(f, axis=0)) if len(f) else f2
        th, td, pd, f = (np.concatenate(a) for a in ((th, t2), (td, d2), (pd, p2), (f, f2)))
    good = np.all(np.isfinite(f), axis=1)
    th, td, pd, f = th[good], td[good], pd[good], np.clip(f[good], 0, None)
    base = PointDecoder(runtime, th, td, pd).mapped(z)
    if correction is not None:
        c = np.asarray(correction, np.float64)
        base = base + c[3:]
        f = f * np.exp(-c[:3])
    if mean_cos_input:
        f = f * mean_cos(th, td, pd)[:, None]
    return mainnet_features(th, td, pd), base, np.asarray(runtime.conventions.map_values(f), np.float64)


def fit_residual(targets, widths=RESIDUAL_WIDTHS, steps: int = RESIDUAL_STEPS, seed: int = 0,
                 dtype: str = RESIDUAL_DTYPE):
    """The stored (rounded to ``dtype``) layers of a residual network fitted to ``targets`` (x,
    base, y of :func:`residual_targets` or :func:`sample_targets`); None when no finite network
    can be stored."""
    from .quantized import stored_or_none

    x, base, y = targets
    layers = train_residual(initial_residual(tuple(widths), seed), x, y, base, int(steps), seed)
    return stored_or_none(layers, dtype)
