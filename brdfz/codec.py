"""Encode inputs into archive entries: the library under ``brdfz encode`` (entries back into tables:
``brdfz.runtime.entry_table``)."""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, field

import numpy as np

from .archive.correction import correction_block
from .archive.storage import DEFAULT_MAINNET_DTYPE
from .brdf import Observations
from .errors import BrdfzError
from .runtime.mainnet.input_fit import DEFAULT_FINETUNE_STEPS
from .runtime.model import NPRuntime
from .runtime.refine import OBJECTIVES, RefineSettings
from .runtime.sparse import fit_sparse_latent, is_sparse


MAINNET_REFINE = RefineSettings(iterations=8, points=4096)


@dataclass
class EncodeSettings:
    mode: str = "latent"  # "latent" | "mainnet"
    refine: bool = True
    # None: the mode's own. Latent mode: 4 render-space iterations. Mainnet mode: 8 mapped-domain
    # iterations on 4,096 observations, the starting latent its entries have always had (so mainnet
    # entries of the same input stay byte-identical).
    refine_iterations: int | None = None
    refine_points: int | None = None
    # None: "render" in latent mode (the stored latent is judged by renders), "mapped" in mainnet
    # mode, where z only starts a fine-tuning on the plain mapped-domain error.
    refine_objective: str | None = None
    # latent+: also fit a 6-value per-channel correction (spec correction kind 1), kept only if
    # it renders better under the CHECK environments (benchmarks/latent_released.py).
    correction: bool = True
    fraction: float = 1.0  # keep this fraction of observations (sparse-input experiments)
    seed: int = 0
    mainnet_dtype: str = DEFAULT_MAINNET_DTYPE
    finetune_steps: int = DEFAULT_FINETUNE_STEPS
    # The size knob (brdfz.levels, docs/size-knob.md): a named level, the best level within a byte
    # budget, and/or the smallest level whose CHECK renders reach a PSNR. None: mode/dtype as above.
    level: str | None = None
    max_bytes: int | None = None
    target_psnr: float | None = None
    level_steps: int | None = None  # fitting steps of the levels small to max (None: each level's own)

    @property
    def iterations(self) -> int:
        if self.refine_iterations is not None:
            return self.refine_iterations
        return MAINNET_REFINE.iterations if self.mode == "mainnet" else RefineSettings.iterations

    @property
    def points(self) -> int:
        if self.refine_points is not None:
            return self.refine_points
        return MAINNET_REFINE.points if self.mode == "mainnet" else RefineSettings.points

    @property
    def objective(self) -> str:
        if self.refine_objective is not None:
            return self.refine_objective
        return "mapped" if self.mode == "mainnet" else "render"

    def to_dict(self) -> dict:
        d = {"mode": self.mode, "refine": self.refine, "seed": self.seed}
        if self.refine:
            d.update(refine_iterations=self.iterations, refine_objective=self.objective)
            if self.objective == "mapped":
                d["refine_points"] = self.points
        if self.mode == "latent":
            d["correction"] = self.correction
        if self.fraction < 1:
            d["fraction"] = self.fraction
        if self.mode == "mainnet":
            d.update(mainnet_dtype=self.mainnet_dtype, finetune_steps=self.finetune_steps)
        for k in LEVEL_FIELDS:
            if getattr(self, k) is not None:
                d[k] = getattr(self, k)
        return d

    @property
    def uses_levels(self) -> bool:
        return self.level is not None or self.max_bytes is not None or self.target_psnr is not None


LEVEL_FIELDS = ("level", "max_bytes", "target_psnr", "level_steps")


@dataclass
class EncodeResult:
    entry: object
    seconds: dict = field(default_factory=dict)
    n_observations: int = 0
    # latent mode: mean PSNR under the CHECK environments of each candidate, and the one stored.
    candidates: dict = field(default_factory=dict)
    choice: str = "encoder"
    # the size knob: the level stored and the CHECK score of each level encoded on the way
    level: str | None = None
    level_scores: dict = field(default_factory=dict)
    fallbacks: dict = field(default_factory=dict)  # level -> why it gave way to the one below


@dataclass
class LatentChoice:
    z: np.ndarray
    correction: np.ndarray | None
    name: str
    scores: dict  # candidate name -> mean PSNR under the CHECK environments
    candidates: dict  # candidate name -> (z, correction or None)


def choose_latent(runtime: NPRuntime, obs: Observations, mu, logvar, settings: EncodeSettings,
                  mean_cos_input: bool, seconds: dict) -> LatentChoice:
    """Refine z (and fit a latent+ correction) on FIT renders; keep what renders best under CHECK.

    The encoder's own latent is always a candidate, so the stored entry never renders worse than
    it under the CHECK environments (brdfz.runtime.guard). With neither refinement nor correction
    it is the only one, and its CHECK score is still the entry's error estimate.
    """
    from .runtime.guard import CHECK, FIT, GenericRenders
    from .runtime.refine import PointDecoder, fit_correction, refine_render

    rs = RefineSettings(iterations=settings.iterations, points=settings.points, seed=settings.seed)
    t = time.perf_counter()
    check = GenericRenders(obs, CHECK)
    if settings.refine or settings.correction:  # only these fit anything to the FIT renders
        fit = GenericRenders(obs, FIT)
        fit_dec = PointDecoder(runtime, *fit.angles, mean_cos_input=mean_cos_input)
    check_dec = PointDecoder(runtime, *check.angles, mean_cos_input=mean_cos_input)
    latents = {"encoder": np.asarray(mu, np.float32)}
    if settings.refine:
        latents["refined"], _ = refine_render(fit, fit_dec, mu, logvar, rs)
    seconds["refine"] = time.perf_counter() - t
    t = time.perf_counter()
    candidates = {}
    for name, z in latents.items():
        y_check = check_dec.mapped(z)
        candidates[name] = (z, None, check.score(check_dec.fr(y_check)))
        if settings.correction:
            v, _ = fit_correction(fit, fit_dec, fit_dec.mapped(z), rs)
            candidates[name + "+correction"] = (z, v, check.score(check_dec.fr(y_check, v)))
    seconds["check"] = time.perf_counter() - t
    order = sorted(candidates, key=lambda k: candidates[k][2], reverse=True)  # stable: ties keep the encoder's own first
    best = first_plausible(runtime, obs, order, candidates, mean_cos_input)
    z, v, _ = candidates[best]
    return LatentChoice(z, v, best, {k: round(c[2], 2) for k, c in candidates.items()},
                        {k: (c[0], c[1]) for k, c in candidates.items()})


def first_plausible(runtime, obs, order, candidates, mean_cos_input: bool) -> str:
    """The first latent candidate in ``order`` that passes the energy check down to grazing angles
    (``runtime.plausible``); the best-scoring one when none does (the latent is the floor of every
    level: there is nothing below it to give way to)."""
    from types import SimpleNamespace

    from .runtime.plausible import input_albedo, latent_check

    reference = input_albedo(obs)
    for name in order:
        z, v, _ = candidates[name]
        entry = SimpleNamespace(name=obs.name or "brdf", z=z, correction=correction_block(v, mean_cos_input),
                                residual_layers=None)
        if latent_check(runtime, entry, reference).ok:
            return name
    return order[0]


def encode_observations(obs: Observations, runtime: NPRuntime, settings: EncodeSettings,
                        source_file: str = "", name: str | None = None) -> EncodeResult:
    """Encode observations in the settings' mode (latent or mainnet). The size knob's settings
    (level, max_bytes, target_psnr) go through :func:`brdfz.levels.encode_at_level` instead."""
    if settings.uses_levels:  # the size knob sits above this module (brdfz.levels imports it)
        raise BrdfzError("level, max_bytes and target_psnr are chosen by brdfz.levels.encode_at_level")
    obs = prepare_observations(obs, settings, source_file)
    return encode_prepared(obs, runtime, settings, source_file, name)


def prepare_observations(obs: Observations, settings: EncodeSettings, source_file: str = "") -> Observations:
    """The checks and the sample selection every encode starts with (settings and observations)."""
    if not 0 < settings.fraction <= 1:
        raise BrdfzError(f"fraction must be in (0, 1], got {settings.fraction}")
    if settings.objective not in OBJECTIVES:
        raise BrdfzError(f"unknown refinement objective {settings.objective!r} (one of {', '.join(OBJECTIVES)})")
    if settings.mode not in ("latent", "mainnet"):
        raise BrdfzError(f"unknown mode {settings.mode!r} (latent or mainnet)")
    if settings.fraction < 1:
        obs = obs.random_fraction(settings.fraction, seed=settings.seed)
    ok = np.all(np.isfinite(obs.rgb), axis=1)
    if not ok.all():
        obs = obs.subset(ok) if obs.interpolant is None else obs
    if len(obs) == 0:
        raise BrdfzError("no valid observations to encode", source_file or None)
    if is_sparse(obs) and (settings.mode != "latent" or settings.uses_levels):
        raise BrdfzError(f"{len(obs)} scattered samples encode to a latent entry (the sparse fit, "
                         "docs/samples.md): drop --mode mainnet and the size knob", source_file or None)
    return obs


def encode_prepared(obs: Observations, runtime: NPRuntime, settings: EncodeSettings,
                    source_file: str = "", name: str | None = None, widths=None) -> EncodeResult:
    """Encode observations that :func:`prepare_observations` returned, in the settings' mode.
    ``widths``: mainnet mode's topology (default: the hyperNet's, 4-16-32-32-16-3)."""
    from .archive import LatentEntry

    mean_cos_input = runtime.uses_mean_cos(obs)
    t0 = time.perf_counter()
    mu, logvar = runtime.encode(obs, seed=settings.seed)
    seconds = {"encoder": time.perf_counter() - t0}
    metadata = {
        "source_file": os.path.basename(source_file) if source_file else "",
        "source_format": obs.source_format or "observations",
        "encoder": settings.to_dict(),
        "errors": {},
        "extra": {"observations": int(len(obs))},
    }
    entry_name = name or obs.name or "brdf"
    result = EncodeResult(None, seconds, int(len(obs)))
    if settings.mode == "latent" and is_sparse(obs):
        # A sample list (a plan's directions, measured): the MAP fit under the training latents'
        # prior; refinement, latent+ and CHECK renders need a table's worth of bins.
        fit = fit_sparse_latent(runtime, obs, mu, seconds=seconds)
        result.choice, result.candidates = "sparse-map", {}
        metadata["encoder"] = {"mode": "latent", "sparse": fit.method, "seed": settings.seed}
        metadata["errors"].update(sample_log_rmse=fit.rmse)
        entry = LatentEntry(entry_name, fit.z, runtime.sha256, runtime.name, _rounded_errors(metadata),
                            correction=correction_block(None, fit.mean_cos))
    elif settings.mode == "latent":
        # Always through the CHECK renders, even with nothing to choose (--no-refine --no-correction):
        # their PSNR is the error estimate a compact entry keeps for the user to trust it by.
        choice = choose_latent(runtime, obs, mu, logvar, settings, mean_cos_input, seconds)
        z, correction = choice.z, choice.correction
        result.candidates, result.choice = choice.scores, choice.name
        metadata["errors"].update(check_psnr=choice.scores[choice.name],
                                  encoder_check_psnr=choice.scores["encoder"])
        entry = LatentEntry(entry_name, np.asarray(z, np.float32), runtime.sha256, runtime.name,
                            _rounded_errors(metadata), correction=correction_block(correction, mean_cos_input))
    else:
        from .runtime.mainnet.encode import mainnet_widths
        from .runtime.mainnet.input_fit import fit_input
        from .runtime.refine import refine_mapped

        z = mu
        if settings.refine:
            t1 = time.perf_counter()
            xm, ym = runtime.encoder_inputs(obs, settings.seed)
            rs = RefineSettings(settings.iterations, settings.points, seed=settings.seed)
            z, _ = refine_mapped(runtime, xm, ym, mu, logvar, rs)
            seconds["refine"] = time.perf_counter() - t1
        t2 = time.perf_counter()
        layers, info = fit_input(obs, runtime, z, widths or mainnet_widths(runtime), settings.mainnet_dtype,
                                 settings.finetune_steps, settings.seed, mean_cos_input)
        seconds["mainnet"] = time.perf_counter() - t2
        # A mainnet entry is meant to be tiny: keep only what identifies how it was made, its
        # errors and its CHECK score (what --target-psnr and brdfz info read).
        metadata["encoder"] = {k: metadata["encoder"][k] for k in ("mode", "mainnet_dtype", "finetune_steps", "seed")}
        metadata["encoder"]["objective"] = info["objective"]
        metadata["errors"] = {k: v for k, v in info.items() if k.endswith("mapped_rmse") or k == "check_psnr"}
        from .archive import MainnetEntry

        entry = MainnetEntry(entry_name, layers, settings.mainnet_dtype, _rounded_errors(metadata))
    seconds["total"] = time.perf_counter() - t0
    result.entry = entry
    return result


def _rounded_errors(metadata: dict) -> dict:
    """Error estimates to 4 significant digits: informative, and a few bytes instead of 18 digits.

    Applied before the entry is built because entries keep their own copy of the metadata.
    """
    return dict(metadata, errors={k: float(f"{v:.4g}") for k, v in metadata["errors"].items()})
