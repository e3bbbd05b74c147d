"""Quantized mainNets (dtypes int8, mixed, mixed8): a quantization-aware continuation of the
float16 fit, and the choice among its checkpoints by renders.

Fitting through the int8 rounding from the hyperNet's start (the last half of the fine-tuning
steps) left some materials far below their float16 entry: the rounding moves with the per-column
maxima while the learning rate is still high, and nothing checked the result. So a
quantized entry starts from the float16 entry's network (the same steps, the same bytes up to
that point) and continues it through the storage rounding for ``QAT_STEPS`` steps at two small
learning rates. Every ``CHECKPOINT_EVERY`` steps, and the plain rounding of the float16 network,
are candidates. Two measures rate them, and each alone misleads: the renders under the project's
four generated environments (``runtime/guard``: FIT and CHECK, never a bench environment; small
spheres, so a candidate can render them well by luck and a bench environment badly) and the
mapped-domain error on observations not fitted (a lower one is not a better rendering). The one
kept has the best sum of its two ranks, which lost less against float16 than either measure alone
(docs/research.md, "mainNet storage").
"""

from __future__ import annotations

import numpy as np

from .finetune import finetune_layers, mapped_rmse
from ...mainnet import flatten_layers, mainnet_eval
from .quantization import quantize_layers

QAT_STEPS = 300  # per continuation run
QAT_LRS = (1e-3, 4e-3)  # one run each: neither learning rate is best on every material
CHECKPOINT_EVERY = 25
BATCH_SALT = 78  # mini-batch sequences of the runs: seeds (seed, 78), (seed, 79)


def stored_or_none(layers, dtype):
    """The stored form of ``layers`` in ``dtype``, or None if it cannot be stored (NaN, overflow)."""
    from ...errors import BrdfzError

    if not np.all(np.isfinite(flatten_layers(layers))):
        return None
    try:
        return quantize_layers(layers, dtype)
    except BrdfzError:
        return None


def render_score(obs):
    """score(layers) -> mean PSNR (dB) of the mainNet's renders against the input's own, under the
    generated FIT and CHECK environments (higher is better; -inf when it cannot be rendered)."""
    from ...mainnet import mainnet_features, unmap_values
    from ..guard import CHECK, FIT, GenericRenders

    sets = [GenericRenders(obs, FIT), GenericRenders(obs, CHECK)]
    xs = [mainnet_features(*g.angles).astype(np.float32) for g in sets]

    def score(layers) -> float:
        with np.errstate(all="ignore"):
            v = float(np.mean([g.score(unmap_values(mainnet_eval(layers, x).astype(np.float64)))
                               for g, x in zip(sets, xs)]))
        return v if np.isfinite(v) else float("-inf")

    return score


def mapped_error(x, y):
    """error(layers) -> mapped-domain RMSE on (x, y) (inf when it cannot be evaluated)."""
    def error(layers) -> float:
        with np.errstate(all="ignore"):
            v = mapped_rmse(layers, x, y)
        return v if np.isfinite(v) else float("inf")

    return error


def _ranks(values) -> np.ndarray:
    """0 for the smallest; ties share the lower rank."""
    v = np.asarray(values, np.float64)
    return np.searchsorted(np.sort(v), v, side="left")


def choose(scores, errors) -> int:
    """The candidate with the smallest rank of -score plus rank of error (ties: the earliest);
    without scores (None), the smallest error."""
    errors = np.asarray(errors, np.float64)
    if scores is None:
        return int(np.argmin(errors))
    return int(np.argmin(_ranks(-np.asarray(scores, np.float64)) + _ranks(errors)))


def quantized_continuation(start, x, y, w, dtype: str, seed: int, score, error):
    """From float32 ``start`` layers (the float16 fit) to the stored ``dtype`` network chosen by
    :func:`choose` (``score``: higher is better, or None; ``error``: lower is better) among the plain
    rounding of ``start`` and the continuation checkpoints.

    Returns (stored layers or None when nothing could be stored, index of the chosen candidate:
    0 the plain rounding, then the checkpoints of each run in order)."""
    candidates = [stored_or_none(start, dtype)]

    def keep(_step, layers):
        candidates.append(stored_or_none(layers, dtype))

    for k, lr in enumerate(QAT_LRS):
        finetune_layers(start, x, y, QAT_STEPS, seed=seed, weights=w, lr=lr, qat_dtype=dtype,
                        qat_fraction_=1.0, salt=BATCH_SALT + k, checkpoint=(CHECKPOINT_EVERY, keep))
    errors = [error(c) if c is not None else float("inf") for c in candidates]
    scores = None if score is None else [score(c) if c is not None else float("-inf") for c in candidates]
    best = choose(scores, errors)
    return candidates[best], best
