"""Fine-tuning a mainNet on observations: Adam on mini-batches of a fixed subset, cosine-decayed
learning rate, plain (or weighted) mapped-domain MSE, and quantization-aware final steps.

Quantization-aware training: the last ``qat_fraction(dtype)`` of the steps run the forward pass on
the weights rounded to the storage dtype (:func:`.quantization.qat_round`) and apply the gradient
to the float32 weights (straight-through estimator), so the stored network is the one that was
fitted. It starts from any mainNet (hyperNet output, a generic random start, an earlier fit).

Two backends follow the same algorithm and mini-batch sequence: numpy (vectorized forward/backward,
Adam as torch implements it), what the encoder always uses, and torch (autograd), kept to check the
numpy gradients and updates against. Each is deterministic for a seed; they agree to float32
rounding, not bit for bit, so the encoder never switches to torch when it happens to be installed:
the same input gives the same archive bytes with or without it. numpy is also the faster of the two
on these small products (``benchmarks/finetune_backends.py``).
"""

from __future__ import annotations

import math

import numpy as np

from ...errors import BrdfzError
from ...mainnet import Y_SCALE, mainnet_eval
from .quantization import qat_round, qat_round_torch
from .threads import SingleThreaded

BATCH = 4096  # mini-batch per Adam step, drawn from the fine-tuning subset
LR = 1e-2  # peak Adam learning rate (cosine decay to LR * MIN_LR_RATIO)
MIN_LR_RATIO = 0.05
WARMUP = 10  # steps of linear warm-up: keeps the first Adam steps from wrecking a good init
ADAM_BETAS = (0.9, 0.999)
ADAM_EPS = 1e-8
# Last fraction of the steps trained through the storage rounding. int8 rounding errors are about
# 30x those of float16 (1/254 of a tensor's or column's largest weight vs 2^-11 relative), so the
# int8 dtypes get half of the steps to adapt to them.
QAT_FRACTION = 0.25
QAT_FRACTIONS = {"float32": 0.0, "float16": QAT_FRACTION, "int8": 0.5, "mixed": 0.5, "mixed8": 0.5}


def qat_fraction(dtype: str) -> float:
    return QAT_FRACTIONS.get(dtype, QAT_FRACTION)


def loss_and_grads(layers, x, y, w=None):
    """Weighted MSE L = sum_i w_i ||mlp(x_i) - y_i||^2 / (C sum_i w_i) and dL/d(W, b) per layer.

    Computed in the layers' dtype (float64 inputs give float64 gradients: the gradient check).
    """
    dt = np.result_type(*(np.asarray(W).dtype for W, _ in layers))
    x = np.asarray(x, dt)
    y = np.asarray(y, dt)
    n, c = y.shape
    w = np.ones(n, dt) if w is None else np.asarray(w, dt)
    acts = [x]
    h = x
    for W, b in layers:
        h = h @ W
        h += b
        np.maximum(h, 0, out=h)
        acts.append(h)
    r = acts[-1] - y
    wn = w / (c * w.sum())
    loss = float(np.sum(wn[:, None] * r * r))
    g = (2 * wn)[:, None] * r  # dL/da_L
    grads = [None] * len(layers)
    for i in range(len(layers) - 1, -1, -1):
        g = g * (acts[i + 1] > 0)  # through the ReLU (derivative 0 at 0, as torch)
        gW = acts[i].T @ g
        gb = g.sum(axis=0)
        grads[i] = (gW, gb)
        if i:
            g = g @ layers[i][0].T
    return loss, grads


class _NumpyAdam:
    """torch.optim.Adam's update, on a list of arrays (same formula, same defaults)."""

    def __init__(self, params):
        self.m = [np.zeros_like(p) for p in params]
        self.v = [np.zeros_like(p) for p in params]
        self.t = 0

    def step(self, params, grads, lr):
        b1, b2 = ADAM_BETAS
        self.t += 1
        bc1 = 1 - b1 ** self.t
        bc2s = math.sqrt(1 - b2 ** self.t)
        for p, g, m, v in zip(params, grads, self.m, self.v):
            m *= b1
            m += (1 - b1) * g
            v *= b2
            v += (1 - b2) * (g * g)
            denom = np.sqrt(v) / bc2s + ADAM_EPS
            p -= (lr / bc1) * m / denom


def lr_at(step: int, steps: int, lr: float = LR) -> float:
    if step < WARMUP:
        return lr * (step + 1) / (WARMUP + 1)
    t = (step - WARMUP) / max(1, steps - WARMUP)
    return lr * (MIN_LR_RATIO + (1 - MIN_LR_RATIO) * 0.5 * (1 + math.cos(math.pi * min(t, 1.0))))


def _batches(n: int, steps: int, batch: int, seed: int, salt: int = 77):
    """Indices of each step's mini-batch into the fine-tuning subset (both backends use these)."""
    rng = np.random.default_rng([seed, salt])
    if batch >= n:
        return [None] * steps
    return [rng.integers(0, n, batch) for _ in range(steps)]


def _finetune_numpy(layers, x, y, w, steps, seed, lr, batch, qat_dtype, qat_from, salt, checkpoint):
    params = [np.array(t, np.float32) for W, b in layers for t in (W, b)]
    adam = _NumpyAdam(params)
    history = []
    for step, idx in enumerate(_batches(x.shape[0], steps, batch, seed, salt)):
        xb, yb, wb = (x, y, w) if idx is None else (x[idx], y[idx], w[idx])
        pairs = [(params[2 * i], params[2 * i + 1]) for i in range(len(params) // 2)]
        if qat_dtype != "float32" and step >= qat_from:
            pairs = [(qat_round(W, qat_dtype, True, i, len(pairs)), qat_round(b, qat_dtype, False, i, len(pairs)))
                     for i, (W, b) in enumerate(pairs)]
        loss, grads = loss_and_grads(pairs, xb, yb, wb)
        adam.step(params, [t for gw, gb in grads for t in (gw, gb)], lr_at(step, steps, lr))
        history.append(loss)
        if checkpoint is not None and (step + 1) % checkpoint[0] == 0:
            checkpoint[1](step + 1, [(params[2 * i].copy(), params[2 * i + 1].copy()) for i in range(len(params) // 2)])
    return [(params[2 * i], params[2 * i + 1]) for i in range(len(params) // 2)], history


def _finetune_torch(layers, x, y, w, steps, seed, lr, batch, qat_dtype, qat_from, salt, checkpoint):
    import torch

    params = [torch.tensor(np.array(t, np.float32), requires_grad=True) for W, b in layers for t in (W, b)]
    opt = torch.optim.Adam(params, lr=lr, betas=ADAM_BETAS, eps=ADAM_EPS)
    xt, yt, wt = torch.from_numpy(x), torch.from_numpy(y), torch.from_numpy(w)
    history = []
    for step, idx in enumerate(_batches(x.shape[0], steps, batch, seed, salt)):
        if idx is None:
            xb, yb, wb = xt, yt, wt
        else:
            it = torch.from_numpy(idx)
            xb, yb, wb = xt[it], yt[it], wt[it]
        qat = qat_dtype != "float32" and step >= qat_from
        h = xb
        for i in range(len(params) // 2):
            W, b = params[2 * i], params[2 * i + 1]
            if qat:  # straight-through: forward on rounded weights, gradient to the float ones
                W = W + (qat_round_torch(W, qat_dtype, True, i, len(params) // 2) - W).detach()
                b = b + (qat_round_torch(b, qat_dtype, False, i, len(params) // 2) - b).detach()
            h = torch.relu(h @ W + b)
        wn = wb / (yb.shape[1] * wb.sum())
        loss = (wn[:, None] * (h - yb) ** 2).sum()
        for g in opt.param_groups:
            g["lr"] = lr_at(step, steps, lr)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        history.append(float(loss.detach()))
        if checkpoint is not None and (step + 1) % checkpoint[0] == 0:
            now = [p.detach().numpy().copy() for p in params]
            checkpoint[1](step + 1, [(now[2 * i], now[2 * i + 1]) for i in range(len(now) // 2)])
    out = [p.detach().numpy().copy() for p in params]
    return [(out[2 * i], out[2 * i + 1]) for i in range(len(out) // 2)], history


def finetune_layers(layers, x, y, steps: int, seed: int = 0, weights=None, lr: float = LR,
                    batch: int = BATCH, qat_dtype: str = "float32", backend: str = "numpy",
                    qat_fraction_: float | None = None, salt: int = 77, checkpoint=None):
    """Fine-tune a mainNet on (x, y) with Adam; returns (float32 layers, loss per step).

    ``weights`` (N,) default to 1 (plain mapped-domain MSE); ``backend`` is "numpy" (the encoder's)
    or "torch" (the same algorithm with autograd, a check on the numpy one). The last ``qat_fraction_``
    (default :func:`qat_fraction` of ``qat_dtype``) of the steps train through ``qat_dtype``
    rounding when it is not float32. ``salt`` seeds the mini-batch sequence with ``seed``.
    ``checkpoint`` = (k, fn): fn(step, float32 layers) after every k-th step.
    """
    x = np.ascontiguousarray(x, np.float32)
    y = np.ascontiguousarray(y, np.float32)
    w = np.ones(x.shape[0], np.float32) if weights is None else np.ascontiguousarray(weights, np.float32)
    layers = [(np.asarray(W, np.float32), np.asarray(b, np.float32)) for W, b in layers]
    if steps <= 0:
        return [(W.copy(), b.copy()) for W, b in layers], []
    frac = qat_fraction(qat_dtype) if qat_fraction_ is None else float(qat_fraction_)
    qat_from = steps - int(round(frac * steps)) if qat_dtype != "float32" else steps
    run = {"torch": _finetune_torch, "numpy": _finetune_numpy}.get(backend)
    if run is None:
        raise BrdfzError(f"unknown fine-tuning backend {backend!r}")
    with SingleThreaded(backend == "torch"):
        return run(layers, x, y, w, int(steps), seed, lr, batch, qat_dtype, qat_from, salt, checkpoint)


def mapped_rmse(layers, x, y) -> float:
    d = mainnet_eval(layers, x).astype(np.float64) - np.asarray(y, np.float64)
    return float(np.sqrt(np.mean(d * d)))


# --- Objectives: which points the fine-tuning set is made of ---------------------------------
#
# The fine-tuning loss is always a mapped-domain MSE, but the points it is taken over decide what
# it measures. "mapped" draws them uniformly (over the observations or the MERL bins): the NP's own
# training loss, which barely notices a peak of f_r ~ 500 that comes out 30-40% low, because the
# mapping is ~log^4. "highlight" draws a share (HIGHLIGHT_SHARE) of them in proportion to the first-order *linear*
# render error a mapped error causes there,
#     (df/dy)^2 cos(theta_i)^2 cos(theta_o) x (the measure of the (w_i, w_o) pairs the point stands for),
# (cos theta_o: an orthographic camera's pixels per unit normal), and the rest uniformly, so that
# neither the highlight nor the dim rest of the lobe is left to chance. Drawing the points (with
# replacement) rather than weighting them keeps every mini-batch informative: the linear weights
# span ~1e9 from the diffuse floor to a sharp peak.
OBJECTIVES = ("mapped", "highlight")
# Share of the fine-tuning points drawn by the linear render weight: most of them, so the sharpest
# peaks keep their height, not all, so the dim rest of the lobe is still fitted (the shares tried:
# docs/research.md, "Fitting code: the measurements behind it").
HIGHLIGHT_SHARE = 0.8


def dfr_dy(f) -> np.ndarray:
    """d f_r / d y of the mapping f = expm1^4(Y_SCALE y), at f_r values f (any shape)."""
    v = np.clip(np.asarray(f, np.float64), 0, None)
    out = np.full(v.shape, Y_SCALE)
    for _ in range(4):  # d expm1(u)/du = 1 + expm1(u), from the outermost expm1 inwards
        out *= 1.0 + v
        v = np.log1p(v)
    return out


def merl_bin_measure(theta_h, theta_d) -> np.ndarray:
    """Measure of the (w_i, w_o) pairs in the MERL bins at these bin centres, up to a constant:
    d w_i d w_o = 4 cos theta_d d w_h d w_d, with theta_h's bins growing as (2i + 1) (the
    sqrt-spaced axis), theta_d's and phi_d's uniform."""
    i = np.floor(np.sqrt(np.asarray(theta_h, np.float64) / (np.pi / 2)) * 90)
    width_h = (2 * np.clip(i, 0, 89) + 1) / 8100.0
    return np.cos(theta_d) * np.sin(theta_d) * np.sin(theta_h) * width_h


def render_weights(theta_h, theta_d, phi_d, f, measure) -> np.ndarray:
    """Per point: the squared linear render error one unit of mapped error causes (see above),
    channels averaged; ``measure``: what each point stands for (:func:`merl_bin_measure` for bins)."""
    from ...geometry import cos_terms

    ci, co = cos_terms(theta_h, theta_d, phi_d)
    g = dfr_dy(f)
    w = np.mean(g * g, axis=1) * np.clip(ci, 0, None) ** 2 * np.clip(co, 0, None) * np.asarray(measure, np.float64)
    return np.where(np.isfinite(w), w, 0.0)


def objective_points(n: int, k: int, objective: str, weights=None, seed: int = 0, salt: int = 1,
                     share: float = HIGHLIGHT_SHARE) -> np.ndarray:
    """Indices (sorted, k of them) into n candidate points that make up a fine-tuning set.

    ``mapped``: k distinct points uniformly (all n when n <= k). ``highlight``: round(share k)
    drawn with replacement in proportion to ``weights`` (:func:`render_weights`), the others
    uniformly without replacement."""
    if objective not in OBJECTIVES:
        raise BrdfzError(f"unknown fine-tuning objective {objective!r} (one of {', '.join(OBJECTIVES)})")
    rng = np.random.default_rng([seed, salt])
    if objective == "mapped" or weights is None:
        return np.arange(n) if n <= k else np.sort(rng.choice(n, size=k, replace=False))
    w = np.asarray(weights, np.float64)
    total = float(w.sum())
    k_hi = int(round(share * k)) if total > 0 else 0
    k_lo = min(n, k - k_hi)
    lo = rng.choice(n, size=k_lo, replace=False)
    hi = rng.choice(n, size=k_hi, replace=True, p=w / total) if k_hi else np.zeros(0, np.int64)
    return np.sort(np.concatenate([lo, hi]))
