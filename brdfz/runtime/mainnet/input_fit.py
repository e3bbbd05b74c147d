"""A mainNet fitted to an input so that its renders keep the highlights (``brdfz encode --mode
mainnet`` and the mainNet levels of ``--level / --max-bytes / --target-psnr``).

Candidates, all started from the hyperNet's mainNet for the input's latent (resized to the
topology asked for, ``resize``), and the one stored is the one that passes the physical checks
(``runtime.plausible``) and whose renders as a path tracer sees them (``runtime.truth``: CHECK's
environments, never a bench environment, silhouettes included, against the input as its renderer
evaluates it) come closest to the input's own:

1. the ``highlight`` fit (``convert.fit_table``) on the input as a dense MERL table: 80% of the
   bins drawn by the linear render error a mapped error causes there, so sharp peaks keep their
   height (the plain mapped-domain error lets the network flatten them);
2. for an input whose dense table is its own interpolation (an RGL file), also the mapped fit on
   its measured samples plus points of that interpolation (``encode.mainnet_from_latent``): the
   interpolation at the bin centres can reach far above the samples at grazing angles, and the
   highlight fit chases it there, while on files with a sharp measured peak it is the highlight
   fit that keeps the peak; neither is best on every file, so both are made and renders choose.
   Otherwise, when the highlight fit renders worse than its start, the plain mapped fit on the
   table;
3. the start itself, rounded to the storage dtype.

What each choice was measured on: docs/research.md, "Fitting code: the measurements behind it".
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ...errors import BrdfzError
from .sampling import observations_table

FIT_POINTS = 65536  # bins of the dense table fitted on, as brdfz convert
DEFAULT_FINETUNE_STEPS = 1500  # Adam steps of each candidate's float16 fit




def check_renders(obs):
    """The CHECK renders of the input: what the stored ``check_psnr`` is measured by."""
    from ..guard import CHECK, GenericRenders

    return GenericRenders(obs, CHECK)


def check_psnr_of_layers(obs, layers, check=None) -> float:
    """Mean PSNR (dB) of a mainNet's renders under the CHECK environments against the input's."""
    from ...mainnet import mainnet_eval, mainnet_features, unmap_values

    if layers is None:
        return float("-inf")
    check = check or check_renders(obs)
    x = mainnet_features(*check.angles).astype(np.float32)
    with np.errstate(all="ignore"):
        v = check.score(unmap_values(mainnet_eval(layers, x).astype(np.float64)))
    return float(v) if np.isfinite(v) else float("-inf")


def resize(start, widths, seed: int = 0):
    """The hyperNet's mainNet ``start`` as a network of ``widths`` (None when it cannot be)."""
    from ...mainnet import widths_of
    from ..grid import merl_grid_features
    from .resize import resize_layers

    if start is None or widths_of(start) == tuple(widths):
        return start
    return resize_layers(start, widths, merl_grid_features()[::97], seed)


def fit_input(obs, runtime, z, widths, dtype: str, steps: int = DEFAULT_FINETUNE_STEPS, seed: int = 0,
              mean_cos_input: bool = False, table=None):
    """(stored float32 layers, info) of the best candidate (module docstring) for the input ``obs``.

    ``runtime``: the model with the hyperNet (``None``: a seeded random start, the highlight fit
    only); ``z``: the input's latent in it. info: the errors metadata of the stored network
    (mapped RMSEs, ``check_psnr``) plus ``objective``: "highlight", "mapped" (on the table),
    "samples" (mapped, on the measured samples) or "start"."""
    from .table_fit import ConvertSettings, _start_layers, fit_table
    from .encode import mainnet_widths
    from ..truth import TruthRenders
    from .quantized import stored_or_none

    widths = tuple(int(w) for w in widths)
    start = None
    if runtime is not None:
        start = resize(_start_layers(runtime, z, mainnet_widths(runtime)), widths, seed)
    table = observations_table(obs) if table is None else table
    choice = TruthRenders(obs)
    settings = ConvertSettings(dtype=dtype, steps=int(steps), seed=seed, objective="highlight", points=FIT_POINTS)
    candidates = []  # (truth renders' dB, order, objective, layers, info)

    def add(objective, layers, info):
        score = choice.score_layers(layers)
        candidates.append((score, -len(candidates), objective, layers, info))
        return score

    def scored(fit):
        def run():
            layers, info = fit()
            return layers, info, choice.score_layers(layers)
        return run

    def mapped_fit():
        return fit_table(table, dataclasses.replace(settings, objective="mapped"), start=start, widths=widths)

    fits = [("highlight", scored(lambda: fit_table(table, settings, start=start, widths=widths)))]
    if steps > 0 and obs.interpolant is not None and runtime is not None and start is not None:
        fits.append(("samples", scored(lambda: _samples_fit(obs, runtime, z, start, dtype, steps, seed,
                                                           mean_cos_input))))
    elif steps > 0 and parallel_fits() >= 2:
        # The table's mapped fit is a candidate only when the highlight fit renders worse than its
        # start, known after both are fitted: with a second core it is fitted meanwhile (the
        # same entry as fitting it afterwards, in the time of one fit).
        fits.append(("mapped", scored(mapped_fit)))
    results = side_by_side([run for _, run in fits])
    high = results[0][2]
    start_q = stored_or_none(start, dtype) if start is not None else None
    floor = choice.score_layers(start_q)
    for (objective, _), (layers, info, score) in zip(fits, results):
        if objective != "mapped" or high < floor:
            candidates.append((score, -len(candidates), objective, layers, info))
    if [o for o, _ in fits] == ["highlight"] and steps > 0 and high < floor:
        add("mapped", *mapped_fit())
    if start_q is not None:
        candidates.append((floor, -len(candidates), "start", start_q, {}))
    score, objective, layers, info = best_plausible(obs, candidates, f"{dtype} mainNet of {'-'.join(map(str, widths))}")
    stored_check = check_psnr_of_layers(obs, layers, check_renders(obs))
    return layers, dict(info, check_psnr=round(stored_check, 2), objective=objective)


def best_plausible(obs, candidates, what: str):
    """(score, objective, layers, info) of the best-scoring candidate ``(score, order, objective,
    layers, info)`` that passes the physical checks (``runtime.plausible``), which only the
    candidates tried are paid for."""
    from ..plausible import ImplausibleError, input_albedo, mainnet_check

    reference = None
    reasons = []
    for score, _, objective, layers, info in sorted(candidates, key=lambda c: (c[0], c[1]), reverse=True):
        if layers is None or not np.isfinite(score):
            continue
        reference = reference or input_albedo(obs)
        verdict = mainnet_check(layers, reference)
        if verdict.ok:
            return score, objective, layers, info
        reasons.append(f"{objective}: {verdict.reason()}")
    if not reasons:
        raise BrdfzError(f"no {what} renders the input")
    raise ImplausibleError(f"no {what} passes the physical checks ({'; '.join(reasons)})")


def parallel_fits() -> int:
    """How many fits run side by side: the cores this process may use (``BRDFZ_THREADS``, as
    ``brdfz encode -j`` sets it per worker)."""
    from ..session import default_threads

    return default_threads()


def side_by_side(runs):
    """The results of the calls ``runs``, in order; with two or more cores (``BRDFZ_THREADS``, as
    ``brdfz encode -j`` sets it per worker) they run in threads. Each fit is deterministic on its
    own and single-threaded inside (``threads.SingleThreaded``), so the results do not depend on
    how they are scheduled; numpy's products release the GIL, and two fits side by side take
    0.62x the time of one after the other on 2 cores (``benchmarks/finetune_backends.py``)."""
    from concurrent.futures import ThreadPoolExecutor

    workers = min(len(runs), parallel_fits())
    if workers < 2:
        return [run() for run in runs]
    with ThreadPoolExecutor(workers, thread_name_prefix="brdfz-mainnet-fit") as pool:
        futures = [pool.submit(run) for run in runs]
        return [f.result() for f in futures]


def _samples_fit(obs, runtime, z, start, dtype, steps, seed, mean_cos_input):
    """The mapped fit on the measured samples and points of the input's own interpolation."""
    from .encode import INTERPOLANT_POINTS, mainnet_from_latent
    from .quantization import QUANTIZED_DTYPES
    from .quantized import render_score
    from .sampling import interpolant_points, observation_arrays
    from .teacher import decoder_teacher

    x, y = observation_arrays(obs)
    dense = interpolant_points(obs.interpolant, INTERPOLANT_POINTS, seed)
    settings = _FitSettings(dtype, steps, seed)
    layers, info = mainnet_from_latent(
        runtime, z, x, y, settings, dense=dense, init=start,
        teacher=lambda xp: decoder_teacher(runtime, xp, z, mean_cos_input),
        score=render_score(obs) if dtype in QUANTIZED_DTYPES else None)
    return layers, {k: v for k, v in info.items() if k.endswith("mapped_rmse")}


@dataclasses.dataclass
class _FitSettings:
    mainnet_dtype: str
    finetune_steps: int
    seed: int
