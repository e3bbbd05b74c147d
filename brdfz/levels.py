"""Levels: a ladder of representations from ~80 bytes to ~16 KB per BRDF, and the choice among them.

``brdfz encode --level NAME | --max-bytes N | --target-psnr DB`` (docs/size-knob.md). Each level
is one representation:

  - ``tiny``: the latent entry (``brdfz encode``'s default: 7-D latent, refined, with the latent+
    correction when it renders better), ~80 bytes plus the shared decoder;
  - ``small``: that latent entry plus a 4-8-8-3 float16 residual network on its decoder's output
    (``brdfz.runtime.mainnet.residual_fit``), ~360 bytes plus the shared decoder; the residual is
    kept only when the CHECK renders come out better with it (else the entry is the latent alone);
  - the others: standalone mainNets of a fixed topology and storage dtype, made as
    ``brdfz encode --mode mainnet`` makes its network (``brdfz.runtime.mainnet.input_fit``): from
    the hyperNet's mainNet for the input's latent, resized to the level's topology, the
    ``highlight`` fit to the input as a dense table (sharp peaks keep their height), for an RGL file
    also the mapped fit to its measured samples, the one stored chosen by its CHECK renders. The
    ``default`` level is exactly mainnet mode's entry.

The ladder keeps only levels on the Pareto front of bytes against rendering PSNR measured on both
real sets (``benchmarks/size_curve.py``, numbers in docs/size-knob.md).

Every level's entry carries its CHECK score (``errors.check_psnr``: mean PSNR of small spheres
under the two generated CHECK environments of ``brdfz.runtime.guard``, never a bench environment),
the encoder's own estimate of how well it renders; ``--target-psnr`` chooses by it.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from .errors import BrdfzError
from .mainnet import DEFAULT_WIDTHS, param_count
from .runtime.plausible import ImplausibleError
from .runtime.mainnet.input_fit import DEFAULT_FINETUNE_STEPS as STEPS
from .runtime.mainnet.input_fit import check_psnr_of_layers  # noqa: F401 (the levels' API)
from .runtime.mainnet.sampling import observations_table  # noqa: F401 (the levels' API)
from .runtime.mainnet.resize import resize_layers  # noqa: F401 (the levels' API)
from .runtime.mainnet.residual_fit import RESIDUAL_DTYPE, RESIDUAL_STEPS, RESIDUAL_WIDTHS


@dataclass(frozen=True)
class Level:
    name: str
    kind: str  # "latent" | "residual" (latent + residual network) | "mainnet"
    widths: tuple = ()
    dtype: str = ""
    steps: int = 0  # fine-tuning steps of the float16 fit (mainnet levels)
    summary: str = ""

    @property
    def params(self) -> int:
        return param_count(self.widths) if self.kind in ("mainnet", "residual") else 0


LEVELS = (
    Level("tiny", "latent", summary="7-D latent (+ latent+ correction), shared decoder"),
    Level("small", "residual", RESIDUAL_WIDTHS, RESIDUAL_DTYPE, RESIDUAL_STEPS,
          "the tiny entry + a 4-8-8-3 float16 residual network, shared decoder"),
    Level("default", "mainnet", DEFAULT_WIDTHS, "mixed8", STEPS, "4-16-32-32-16-3 mainNet, mixed8 (--mode mainnet)"),
    Level("large", "mainnet", (4, 32, 64, 64, 32, 3), "mixed8", STEPS, "4-32-64-64-32-3 mainNet, mixed8"),
    Level("max", "mainnet", (4, 32, 64, 64, 32, 3), "float16", STEPS, "4-32-64-64-32-3 mainNet, float16"),
)
LEVEL_NAMES = tuple(lv.name for lv in LEVELS)
DEFAULT_LEVEL = "tiny"  # brdfz encode's default stays the latent entry
LATENT_DIM = 7  # the shipped models' latent dimension (what the size of a latent level is counted with)


def get_level(name: str) -> Level:
    for lv in LEVELS:
        if lv.name == name:
            return lv
    raise BrdfzError(f"unknown level {name!r} (one of {', '.join(LEVEL_NAMES)})")


def level_of_entry(entry) -> str | None:
    """The ladder level an entry's representation is (its kind, topology and dtype), or None."""
    from .archive import LatentEntry, MainnetEntry

    if isinstance(entry, LatentEntry):
        res = entry.residual
        if res is None:
            return "tiny"
        for lv in LEVELS:
            if lv.kind == "residual" and tuple(res.widths) == lv.widths and res.dtype == lv.dtype:
                return lv.name
        return None
    if isinstance(entry, MainnetEntry):
        for lv in LEVELS:
            if lv.kind == "mainnet" and tuple(entry.widths) == lv.widths and entry.dtype == lv.dtype:
                return lv.name
    return None


# --- choosing a level ---------------------------------------------------------------------------

def entry_bytes(entry, metadata_mode: str = "compact", latent_dtype: str | None = None) -> int:
    """Bytes of the entry as a one-entry archive file (what ``brdfz encode`` writes for it)."""
    from .archive import Archive
    from .archive.storage import stored_form

    args = (metadata_mode,) if latent_dtype is None else (metadata_mode, latent_dtype)
    return len(Archive([stored_form(entry, *args)]).to_bytes())


def predicted_bytes(level: Level, name: str = "brdf") -> int:
    """Bytes of a one-entry file of ``level`` before it is encoded (the format's arithmetic, spec
    section 18; the default compact metadata and unnamed model). The latent entry in its largest
    form (a gain/offset correction); a network's payload frame as zstd stores random normal weights
    of its topology and dtype, which compress about as little as fitted ones (the encoder checks the
    real entry's bytes against a budget anyway)."""
    from .archive.sizes import header_size, latent_body_size, mainnet_body_size, record_size

    if level.kind == "mainnet":  # compact metadata: mainnet_mapped_rmse and check_psnr
        return header_size() + record_size(name, 2, mainnet_body_size(level.widths, _payload_frame(level)))
    residual = mainnet_body_size(level.widths, _payload_frame(level)) if level.kind == "residual" else 0
    body = latent_body_size(LATENT_DIM, correction_values=6, residual_body=residual)
    return header_size(model_names=[""]) + record_size(name, 1, body)  # compact metadata: check_psnr


@lru_cache(maxsize=None)
def _payload_frame(level: Level) -> int:
    """zstd frame bytes of a payload of ``level``'s topology and dtype holding random normal weights."""
    from .archive import MainnetEntry
    from .archive.frames import compress

    rng = np.random.default_rng(0)
    layers = [(rng.standard_normal((a, b)).astype(np.float32), rng.standard_normal(b).astype(np.float32))
              for a, b in zip(level.widths[:-1], level.widths[1:])]
    return len(compress(MainnetEntry("brdf", layers, level.dtype).quantized_bytes))


def levels_within(max_bytes: int, name: str = "brdf") -> list[Level]:
    """The levels whose one-entry file fits ``max_bytes``, smallest first."""
    return [lv for lv in LEVELS if predicted_bytes(lv, name) <= max_bytes]


def _mainnet_runtime():
    """The shipped mainnet-mode model (its hyperNet starts the default topology's fit)."""
    from .runtime.model import load_model

    return load_model(mode="mainnet")


def encode_level(obs, level: Level, runtime, settings, source_file: str = "", name: str | None = None,
                 latent=None):
    """(entry, CHECK PSNR, seconds) of one level. ``runtime``: the latent model (levels tiny and
    small); ``latent``: the tiny level's entry when it is already made (the small level starts
    from it)."""
    import dataclasses

    from .codec import LEVEL_FIELDS, encode_observations

    t = time.perf_counter()
    if level.kind == "latent" and latent is not None:
        return latent, float(latent.metadata["errors"]["check_psnr"]), 0.0
    if level.kind == "latent":
        plain = dataclasses.replace(settings, mode="latent", **{k: None for k in LEVEL_FIELDS})
        res = encode_observations(obs, runtime, plain, source_file, name)
        entry = res.entry
        entry.metadata.setdefault("encoder", {})["level"] = level.name
        return entry, float(entry.metadata["errors"]["check_psnr"]), time.perf_counter() - t
    if level.kind == "residual":
        if latent is None:
            latent, _, _ = encode_level(obs, LEVELS[0], runtime, settings, source_file, name)
        steps = level.steps if settings.level_steps is None else int(settings.level_steps)
        entry, score = with_residual(obs, latent, runtime, level, steps, settings.seed)
        return entry, score, time.perf_counter() - t
    from .codec import encode_prepared

    steps = level.steps if settings.level_steps is None else int(settings.level_steps)
    # A mainNet level is mainnet mode at the level's topology and dtype (the default level is
    # exactly what `brdfz encode --mode mainnet` stores).
    plain = dataclasses.replace(settings, mode="mainnet", mainnet_dtype=level.dtype, finetune_steps=steps,
                                **{k: None for k in LEVEL_FIELDS})
    entry = encode_prepared(obs, _mainnet_runtime(), plain, source_file, name, widths=level.widths).entry
    entry.metadata["encoder"]["level"] = level.name
    return entry, float(entry.metadata["errors"]["check_psnr"]), time.perf_counter() - t


def with_residual(obs, latent, runtime, level: Level, steps: int, seed: int = 0):
    """(entry, CHECK PSNR) of the latent entry ``latent`` with a residual network of ``level``'s
    topology and dtype fitted to ``obs`` (``residual_fit``: on the input's table, and for an RGL
    file also on its samples, side by side), the one that renders best as a path tracer sees it
    (``runtime.truth``, as the mainNet levels are chosen) and passes the energy check, or
    ``latent`` itself when no residual renders better than none."""
    from .archive import LatentEntry, MainnetEntry
    from .archive.correction import entry_decoding
    from .runtime.mainnet.input_fit import check_renders, side_by_side
    from .runtime.truth import TruthRenders
    from .runtime.mainnet.residual_fit import fit_residual, residual_targets, sample_targets
    from .runtime.plausible import input_albedo, latent_check

    correction, mean_cos = entry_decoding(latent)
    args = (runtime, latent.z, correction, mean_cos, seed)
    fits = [lambda: fit_residual(residual_targets(observations_table(obs), *args), level.widths, steps, seed,
                                 level.dtype)]
    if obs.interpolant is not None:
        fits.append(lambda: fit_residual(sample_targets(obs, *args), level.widths, steps, seed, level.dtype))
    nets = [n for n in side_by_side(fits) if n is not None and (np.any(n[-1][0]) or np.any(n[-1][1]))]
    if not nets:  # nothing fitted (zero steps: r = 0 is the latent itself)
        return latent, float(latent.metadata["errors"]["check_psnr"])
    without, *scores = residual_scores(runtime, latent, TruthRenders(obs), [None] + nets)
    reference = None
    for best, _, net in sorted(((v, -i, n) for i, (v, n) in enumerate(zip(scores, nets))),
                               key=lambda c: c[:2], reverse=True):
        if not best > without:
            break
        residual = MainnetEntry(latent.name, net, level.dtype)
        entry = LatentEntry(latent.name, latent.z, latent.model_hash, latent.model_name, latent.metadata,
                            dtype=latent.dtype, correction=latent.correction, residual=residual)
        reference = reference or input_albedo(obs)
        if not latent_check(runtime, entry, reference).ok:
            continue  # a residual that invents energy at grazing angles is never stored
        check = residual_scores(runtime, latent, check_renders(obs), [net])[0]
        meta = json.loads(json.dumps(latent.metadata))
        meta.setdefault("encoder", {})["level"] = level.name
        meta.setdefault("errors", {})["check_psnr"] = float(f"{check:.4g}")
        return LatentEntry(latent.name, latent.z, latent.model_hash, latent.model_name, meta, dtype=latent.dtype,
                           correction=latent.correction, residual=residual), check
    return latent, float(latent.metadata["errors"]["check_psnr"])


def residual_scores(runtime, latent, renders, nets) -> list[float]:
    """The score (``renders``: ``input_fit.check_renders`` or ``runtime.truth.TruthRenders``) of the latent
    entry ``latent`` with each residual network of ``nets`` (None: without one), as spec section
    7.1 decodes it; the decoder is evaluated once for all of them."""
    from .archive.correction import entry_decoding
    from .mainnet import mainnet_features, residual_eval
    from .runtime.refine import PointDecoder

    correction, mean_cos = entry_decoding(latent)
    decoder = PointDecoder(runtime, *renders.angles, mean_cos)
    y = decoder.mapped(latent.z)
    x = mainnet_features(*renders.angles)
    out = []
    for net in nets:
        with np.errstate(all="ignore"):
            v = renders.score(decoder.fr(y if net is None else y + residual_eval(net, x), correction))
        out.append(float(v) if np.isfinite(v) else float("-inf"))
    return out


def encode_at_level(obs, runtime, settings, source_file: str = "", name: str | None = None):
    """Encode as ``brdfz encode`` does: the size knob's choice when the settings ask for one
    (``level``, ``max_bytes``, ``target_psnr``), else :func:`brdfz.codec.encode_observations`."""
    from .codec import encode_observations, prepare_observations

    if not settings.uses_levels:
        return encode_observations(obs, runtime, settings, source_file, name)
    return encode_by_level(prepare_observations(obs, settings, source_file), runtime, settings, source_file, name)


def encode_by_level(obs, runtime, settings, source_file: str = "", name: str | None = None):
    """``brdfz encode --level / --max-bytes / --target-psnr``: an EncodeResult of the chosen level.

    --level: that level. --max-bytes N: the largest level whose one-entry file (default compact
    metadata) fits N bytes (if the encoded entry comes out larger, the next smaller level), or the
    latent entry when that renders better under CHECK. With
    --target-psnr DB (alone, or within --max-bytes' levels): levels are encoded from the smallest
    up and the first whose CHECK score reaches DB is stored; when none does, the one with the best
    CHECK score (its score says by how much the target was missed)."""
    from .codec import EncodeResult

    entry_name = name or obs.name or "brdf"
    if settings.level is not None:
        pool = [get_level(settings.level)]
    else:
        pool = list(LEVELS)
    if settings.max_bytes is not None:
        fits = {lv.name for lv in levels_within(int(settings.max_bytes), entry_name)}
        pool = [lv for lv in pool if lv.name in fits]
        if not pool:
            smallest = min(predicted_bytes(lv, entry_name) for lv in LEVELS)
            raise BrdfzError(f"no level fits {settings.max_bytes} bytes (the smallest, {LEVELS[0].name}, "
                             f"takes up to {smallest})", source_file or None)
    if settings.target_psnr is None:
        order = pool[::-1]  # the best first; smaller ones only if it comes out over the budget
    else:
        order = pool  # the smallest first
    seconds, scores, done = {}, {}, []
    chosen = None
    t0 = time.perf_counter()
    made = {}  # the tiny level's (entry, score, seconds): the small level starts from its entry

    def encode(lv):
        if lv.kind in ("latent", "residual") and "tiny" not in made:
            made["tiny"] = encode_level(obs, LEVELS[0], runtime, settings, source_file, name)
        if lv.kind == "latent":
            return made["tiny"]
        if lv.kind == "residual":
            entry, score, dt = encode_level(obs, lv, runtime, settings, source_file, name, made["tiny"][0])
            return entry, score, dt + made["tiny"][2]
        return encode_level(obs, lv, runtime, settings, source_file, name)

    fallbacks = {}  # level -> why it was not stored (physical checks, or no closer than the latent)
    for lv in order:
        t_level = time.perf_counter()
        try:
            entry, score, dt = encode(lv)
        except ImplausibleError as e:
            seconds[lv.name] = time.perf_counter() - t_level
            fallbacks[lv.name] = e.message
            continue  # the next level down (or up, towards a target) is tried instead
        seconds[lv.name] = dt
        scores[lv.name] = round(score, 2)
        if settings.max_bytes is not None and entry_bytes(entry) > settings.max_bytes:
            continue
        done.append((lv, entry, score))
        if settings.target_psnr is None or score >= settings.target_psnr:
            chosen = done[-1]
            break
    tiny = LEVELS[0]
    if settings.target_psnr is None and chosen is not None and chosen[0] is not tiny:
        # A level is stored only if it renders closer to the input than the latent entry as a path
        # tracer sees it (``runtime.truth``: silhouettes included, against the input as its
        # renderer evaluates it); on RGL files the larger levels often do not. The latent entry
        # costs a few seconds.
        from .runtime.truth import TruthRenders

        entry, score, dt = encode(tiny)
        seconds[tiny.name], scores[tiny.name] = dt, round(score, 2)
        truth = TruthRenders(obs)
        mine, theirs = truth.score_entry(chosen[1], runtime), truth.score_entry(entry, runtime)
        if not mine > theirs:
            fallbacks[chosen[0].name] = (f"renders no closer to the input than the {tiny.name} entry as a path "
                                         f"tracer sees it ({mine:.2f} against {theirs:.2f} dB)")
            chosen = (tiny, entry, score)
    if chosen is None:
        if not done:
            raise BrdfzError(f"no level's entry fits {settings.max_bytes} bytes", source_file or None)
        chosen = max(done, key=lambda d: d[2])  # target missed: the best CHECK score
    lv, entry, score = chosen
    seconds["total"] = time.perf_counter() - t0
    stored = level_of_entry(entry) or lv.name  # the small level without its residual is the tiny entry
    res = EncodeResult(entry, seconds, int(len(obs)), choice=stored)
    res.level, res.level_scores, res.fallbacks = stored, scores, fallbacks
    return res
