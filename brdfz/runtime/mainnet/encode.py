"""The mapped fit of a mainNet on a material's samples (:func:`mainnet_from_latent`): one of the
candidates ``input_fit`` weighs for ``brdfz encode --mode mainnet`` (an RGL file's samples fit).

1. the model folder's ``hypernet.onnx`` maps the material's latent z to all mainNet parameters
   (flat, in storage order W1, b1, W2, b2, ... with every W row-major (in, out));
2. those weights are fine-tuned on the input's own observations (``finetune.finetune_layers``):
   Adam on a fixed random subset (``FINETUNE_POINTS``), plain mapped-domain MSE (the NP's own
   training loss; the render-oriented weightings tried rendered worse), the last steps through
   the float16 rounding. The start is the hyperNet output unless a generic random
   mainNet already fits better. The int8 dtypes (mixed8, mixed, int8) then continue that fit
   through their own rounding and choose among its checkpoints (``quantized``);
3. the result is rounded to the storage dtype exactly as the archive writer stores it, and the
   mapped-domain RMSE (unweighted, on an independent random subset of the observations) of the
   hyperNet output and of the stored network are reported.
"""

from __future__ import annotations

import os
import threading

import numpy as np

from ...errors import BrdfzError, ModelError
from ...mainnet import DEFAULT_WIDTHS, init_layers, mainnet_eval, unflatten_params, widths_of
from .finetune import finetune_layers, mapped_rmse
from .quantization import QUANTIZED_DTYPES, check_dtype
from .quantized import mapped_error, quantized_continuation, stored_or_none as _stored_or_none
from .sampling import uniform_features

FINETUNE_POINTS = 32768  # observations fine-tuned on (fixed random subset)
EVAL_POINTS = 65536  # observations the reported errors are measured on (another subset)
# Decoder pseudo-observations added to inputs with fewer than FINETUNE_POINTS observations, as a
# prior where there are none. Off: sparse inputs did not make the mainNet overfit, and the prior
# pulled it towards the decoder's errors instead.
PRIOR_POINTS = 0
PRIOR_WEIGHT = 0.1  # loss weight of one pseudo-observation relative to one observation
INTERPOLANT_POINTS = 32768  # points of a source's own interpolation added to the fine-tuning set
FALLBACK_PRIOR_POINTS = 16384  # prior points when the plain fit extrapolates wildly (see below)
EXTRAPOLATION_MARGIN = 1.0  # mapped units above the largest observed value (~100x in f_r near 1e3)

_HYPER_SESSIONS: dict = {}
_LOCK = threading.Lock()


def mainnet_widths(runtime) -> tuple[int, ...]:
    spec = runtime.manifest.get("mainnet") or {}
    return tuple(int(v) for v in spec.get("widths", DEFAULT_WIDTHS))


def _hypernet_session(runtime):
    if not hasattr(runtime, "manifest") or not runtime.has("hypernet"):
        raise ModelError(f"model {getattr(runtime, 'name', '?')!r} has no hyperNet (hypernet.onnx): mainnet "
                         "mode needs one (brdfz train-hypernet)", getattr(runtime, "folder", None))
    spec = runtime.manifest.get("mainnet") or {}
    distilled_from = spec.get("decoder_sha256")
    current = runtime.manifest.get("decoder_sha256")
    if distilled_from and current and distilled_from != current:
        raise ModelError("the hyperNet was distilled from another decoder than this model's: rerun "
                         "brdfz train-hypernet", runtime.folder)
    path = os.path.join(runtime.folder, runtime.manifest["files"]["hypernet"])
    try:
        st = os.stat(path)
    except OSError as e:
        raise ModelError(f"cannot read the hyperNet: {e.strerror}", path) from None
    key = (os.path.abspath(path), st.st_size, st.st_mtime_ns, runtime.threads)
    with _LOCK:
        sess = _HYPER_SESSIONS.get(key)
        if sess is None:
            from ..session import make_session

            with open(path, "rb") as f:
                sess = make_session(f.read(), runtime.threads)
            _HYPER_SESSIONS[key] = sess
    return sess


def hypernet_layers(runtime, z) -> list[tuple[np.ndarray, np.ndarray]]:
    """Latent z (d,) -> the hyperNet's mainNet layers (float32)."""
    sess = _hypernet_session(runtime)
    z = np.asarray(z, np.float32).reshape(1, -1)
    params = sess.run(None, {sess.get_inputs()[0].name: z})[0]
    return unflatten_params(params, mainnet_widths(runtime))


def _subset(n: int, k: int, seed: int, salt: int) -> np.ndarray:
    if n <= k:
        return np.arange(n)
    return np.sort(np.random.default_rng([seed, salt]).choice(n, size=k, replace=False))


def mainnet_from_latent(runtime, z, x, y, settings, dense=None, teacher=None, score=None, init=None):
    """hyperNet(z) -> fine-tune on the observations (x, y) -> round to ``settings.mainnet_dtype``.

    ``dense`` (x, y), when given, are points of the source's own continuous BRDF
    (:func:`interpolant_points`) added to the fine-tuning set: an RGL file's ~7,000 adaptive
    samples leave grazing angles nearly empty, where a net fitted to them alone can overshoot by
    orders of magnitude, while the file's interpolation, which renderers use, defines the BRDF
    there. The reported errors stay those on the observations.

    Returns (stored float32 layers, info) where info holds plain numbers for the entry's
    ``errors`` metadata: mapped-domain RMSE of the hyperNet output and of the stored mainNet
    (both measured after the storage rounding, on up to EVAL_POINTS observations), and whether
    the fine-tuning started from the hyperNet output (1) or from a generic random mainNet (0,
    when that fits the observations better, e.g. a latent far outside the training distribution).
    ``teacher(x)``: the decoder's mapped values at mainNet features x for this latent (prior points);
    by default ``runtime.decode_mapped(x, z)``, right when the model's features are the mainNet's.
    ``score(layers)``: how well a candidate quantized network renders (``quantized.render_score``),
    with its mapped RMSE on the evaluation subset what the int8 dtypes choose their network by.
    ``init``: the start (default: the hyperNet's mainNet for z), e.g. that start resized to another
    topology.
    """
    if teacher is None:
        def teacher(xp):
            return runtime.decode_mapped(xp, np.asarray(z, np.float32))
    dtype = getattr(settings, "mainnet_dtype", "float16")
    steps = int(getattr(settings, "finetune_steps", 300))
    seed = int(getattr(settings, "seed", 0))
    check_dtype(dtype)
    x = np.ascontiguousarray(x, np.float32)
    y = np.ascontiguousarray(y, np.float32)
    init = hypernet_layers(runtime, z) if init is None else init
    ev = _subset(x.shape[0], EVAL_POINTS, seed, 2)
    xe, ye = x[ev], y[ev]
    init_q = _stored_or_none(init, dtype)
    info = {"hypernet_mapped_rmse": _rmse_or_inf(init_q, xe, ye)}
    tr = _subset(x.shape[0], FINETUNE_POINTS, seed, 1)
    xt, yt = x[tr], y[tr]
    if dense is not None and len(dense[0]):
        xt = np.concatenate([xt, np.asarray(dense[0], np.float32)])
        yt = np.concatenate([yt, np.asarray(dense[1], np.float32)])
    layers, info = _finetune(teacher, init, xt, yt, xe, ye, steps, seed, dtype, info,
                             PRIOR_POINTS if xt.shape[0] < FINETUNE_POINTS else 0, score)
    y_known = y if dense is None else np.concatenate([y, np.asarray(dense[1], np.float32)])
    if steps > 0 and _extrapolates_wildly(layers, y_known):
        # Observations that leave parts of the domain uncovered (an RGL file's adaptive pattern)
        # can let the ReLU net grow without bound there; anchor those parts to the decoder.
        layers, info = _finetune(teacher, init, xt, yt, xe, ye, steps, seed, dtype, info,
                                 FALLBACK_PRIOR_POINTS, score)
        info["prior_points"] = FALLBACK_PRIOR_POINTS
    return layers, {k: float(f"{v:.5g}") for k, v in info.items() if np.isfinite(v)}


def _extrapolates_wildly(layers, y_obs) -> bool:
    """True when the net predicts, somewhere on the MERL grid, far above anything observed."""
    from ..grid import merl_grid_features

    yg = mainnet_eval(layers, merl_grid_features())
    return not np.all(np.isfinite(yg)) or float(yg.max()) > float(np.max(y_obs)) + EXTRAPOLATION_MARGIN


def _finetune(teacher, init, xt, yt, xe, ye, steps, seed, dtype, info, prior_points, score):
    info = dict(info)
    wt = np.ones(xt.shape[0], np.float32)
    if steps > 0 and prior_points > 0:
        # The decoder's prediction where observations are missing: a weak prior (PRIOR_WEIGHT per point).
        xp = uniform_features(np.random.default_rng([seed, 3]), prior_points)
        yp = np.asarray(teacher(xp), np.float32)
        xt, yt = np.concatenate([xt, xp]), np.concatenate([yt, yp])
        wt = np.concatenate([wt, np.full(prior_points, PRIOR_WEIGHT, np.float32)])
    start = init
    generic = init_layers(widths_of(init), seed, y_mean=yt.mean(0))
    if steps > 0 and _weighted_mse(generic, xt, yt, wt) < _weighted_mse(init, xt, yt, wt):
        start = generic
    info["finetune_from_hypernet"] = int(start is init)
    quantized = dtype in QUANTIZED_DTYPES and steps > 0
    # The int8 dtypes: the float16 fit first (the float16 entry's network), then a continuation.
    tuned, _hist = finetune_layers(start, xt, yt, steps, seed=seed, weights=wt,
                                   qat_dtype="float16" if quantized else dtype)
    if quantized:
        tuned = _stored_or_none(tuned, "float16") or tuned
        tuned_q, info["qat_checkpoint"] = quantized_continuation(tuned, xt, yt, wt, dtype, seed, score,
                                                                 mapped_error(xe, ye))
    else:
        tuned_q = _stored_or_none(tuned, dtype)
    err = _rmse_or_inf(tuned_q, xe, ye)
    layers = tuned_q
    if not err <= info["hypernet_mapped_rmse"]:  # never store something worse than the start
        layers, err = _stored_or_none(init, dtype), info["hypernet_mapped_rmse"]
    if layers is None:
        raise BrdfzError(f"the mainNet has weights that {dtype} cannot store (the hyperNet output is "
                         "unusable and fine-tuning did not recover): try more --finetune-steps")
    info["mainnet_mapped_rmse"] = err
    # Metadata: finite numbers only, 5 significant digits (the entry stays small; no timings, so
    # that the same input and seed give the same archive bytes).
    return layers, info


def _rmse_or_inf(layers, x, y) -> float:
    if layers is None:
        return float("inf")
    with np.errstate(all="ignore"):
        v = mapped_rmse(layers, x, y)
    return v if np.isfinite(v) else float("inf")


def _weighted_mse(layers, x, y, w) -> float:
    with np.errstate(all="ignore"):
        d = mainnet_eval(layers, x).astype(np.float64) - y
        v = float(np.sum(w[:, None] * d * d) / (3 * np.sum(w)))
    return v if np.isfinite(v) else float("inf")

