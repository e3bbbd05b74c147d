"""A mainNet fitted to a dense MERL table (``fit_table``): the target of ``brdfz convert --to
mainnet`` (a latent entry's decoded table) and of the highlight candidate of ``input_fit`` (the
input's own table).

1. the start is the given network (the hyperNet's mainNet for the latent) unless a generic random
   mainNet fits better;
2. fine-tuning on the table's bins under the objective (``finetune.OBJECTIVES``; ``highlight``:
   80% of the points drawn by the linear render error a mapped error causes, so sharp peaks keep
   their height); the int8 dtypes then continue the float16 fit through their rounding and choose
   a checkpoint by renders of the table under the generated environments and by the objective's
   error on held-out bins (``quantized``).

Deterministic: fixed seeds, single-threaded torch products, and nothing measured in time is
stored.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...archive.storage import DEFAULT_MAINNET_DTYPE
from ...errors import BrdfzError, ModelError
from ...mainnet import DEFAULT_WIDTHS, init_layers, widths_of
from .finetune import HIGHLIGHT_SHARE, OBJECTIVES, finetune_layers, mapped_rmse, merl_bin_measure, objective_points, render_weights
from .quantization import QUANTIZED_DTYPES, check_dtype
from .quantized import mapped_error, quantized_continuation, render_score, stored_or_none


CONVERT_POINTS = 65536  # bins fine-tuned on (of the ~1.1M above the horizon)
CONVERT_EVAL_POINTS = 65536  # bins the stored network is judged on (another draw)


@dataclass
class ConvertSettings:
    dtype: str = DEFAULT_MAINNET_DTYPE
    steps: int = 1000
    seed: int = 0
    objective: str = "highlight"  # one of finetune.OBJECTIVES
    points: int = CONVERT_POINTS
    share: float = HIGHLIGHT_SHARE  # highlight objective: share of the points drawn by render weight

    def check(self) -> None:
        check_dtype(self.dtype)
        if self.objective not in OBJECTIVES:
            raise BrdfzError(f"unknown objective {self.objective!r} (one of {', '.join(OBJECTIVES)})")
        if self.steps < 0 or self.points < 1 or not 0 <= self.share <= 1:
            raise BrdfzError("steps must be >= 0, points >= 1 and share in [0, 1]")


def table_targets(table):
    """(features (N, 4) float32, mapped y (N, 3) float32, render weights (N,)) of a dense table's
    bins above the horizon, in the order ``decode_mainnet_table`` writes them."""
    from ...brdf import MERL_SCALE, merl_geometric_mask, merl_grid_angles
    from ...mainnet import map_values
    from ..grid import merl_grid_features

    mask = merl_geometric_mask()
    f = table.stored[mask] * MERL_SCALE
    ok = np.all(np.isfinite(f) & (table.stored[mask] >= 0), axis=1)
    if not ok.any():
        raise BrdfzError(f"entry {table.name!r}: its decoded table has no valid bins")
    th, td, pd = (g[mask] for g in merl_grid_angles())
    x = merl_grid_features()
    f = np.where(ok[:, None], f, 0.0)
    w = render_weights(th, td, pd, f, merl_bin_measure(th, td)) * ok
    return x[ok], map_values(f[ok]), w[ok]


def _start_layers(runtime, z, widths):
    """The hyperNet's mainNet for z, or None when the entry's model has no (usable) hyperNet."""
    from .encode import hypernet_layers

    if runtime is None or not hasattr(runtime, "has"):
        return None
    try:
        if not runtime.has("hypernet"):
            return None
        layers = hypernet_layers(runtime, z)
    except ModelError:
        return None
    return layers if widths_of(layers) == tuple(widths) else None


def fit_table(table, settings: ConvertSettings, start=None, widths=DEFAULT_WIDTHS):
    """A stored (rounded to ``settings.dtype``) mainNet fitted to a dense MERL table.

    Returns (layers, info): info holds the mapped-domain RMSE of the start and of the stored
    network on held-out bins (uniform ones, comparable with encode's numbers), and whether the
    fit started from the hyperNet (1) or a generic mainNet (0)."""
    settings.check()
    x, y, w = table_targets(table)
    n = x.shape[0]
    tr = objective_points(n, settings.points, settings.objective, w, settings.seed, salt=1, share=settings.share)
    ev = objective_points(n, CONVERT_EVAL_POINTS, settings.objective, w, settings.seed, salt=2, share=settings.share)
    uni = objective_points(n, CONVERT_EVAL_POINTS, "mapped", None, settings.seed, salt=3)
    xt, yt, xe, ye = x[tr], y[tr], x[ev], y[ev]
    error = mapped_error(xe, ye)
    generic = init_layers(tuple(widths), settings.seed, y_mean=yt.mean(0))
    candidates = [s for s in (start, generic) if s is not None]
    errs = [error(s) for s in candidates]
    first = candidates[int(np.argmin(errs))]
    info = {"finetune_from_hypernet": int(start is not None and first is start)}
    dtype = settings.dtype
    quantized = dtype in QUANTIZED_DTYPES and settings.steps > 0
    tuned, _ = finetune_layers(first, xt, yt, settings.steps, seed=settings.seed,
                               qat_dtype="float16" if quantized else dtype)
    if quantized:
        tuned = stored_or_none(tuned, "float16") or tuned
        score = render_score(table.to_observations())
        stored, info["qat_checkpoint"] = quantized_continuation(
            tuned, xt, yt, np.ones(xt.shape[0], np.float32), dtype, settings.seed, score, error)
    else:
        stored = stored_or_none(tuned, dtype)
    first_q = stored_or_none(first, dtype)
    if stored is None or (first_q is not None and not error(stored) <= error(first_q)):
        stored = first_q  # never store something that fits worse than where it started
    if stored is None:
        raise BrdfzError(f"entry {table.name!r}: the fitted mainNet has weights that {dtype} cannot store")
    with np.errstate(all="ignore"):
        if start is not None:
            s_q = stored_or_none(start, dtype)
            if s_q is not None:
                info["hypernet_mapped_rmse"] = mapped_rmse(s_q, x[uni], y[uni])
        info["mainnet_mapped_rmse"] = mapped_rmse(stored, x[uni], y[uni])
    return stored, {k: float(f"{v:.4g}") for k, v in info.items() if np.isfinite(v)}
