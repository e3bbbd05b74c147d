"""Encode inputs into archive entries and decode entries into tables: the library under the CLI."""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, field

import numpy as np

from .brdf import MerlTable, Observations
from .errors import BrdfzError, ModelError
from .runtime.model import NPRuntime, observation_arrays
from .runtime.refine import WEIGHTINGS, RefineSettings, refine_latent


@dataclass
class EncodeSettings:
    mode: str = "latent"  # "latent" | "mainnet"
    refine: bool = True
    refine_iterations: int = RefineSettings.iterations
    refine_points: int = RefineSettings.points
    # None: "render" in latent mode (what the stored latent is judged by), "uniform" in mainnet
    # mode, where z only starts a fine-tuning on the plain mapped-domain error. A render-weighted
    # start cost the mainnet 0.5 / 0.4 / 0.6 dB (default / Grace / Uffizi) on the 19 RGL files
    # (44.45 / 47.10 / 44.94 vs 44.94 / 47.48 / 45.51; commit 71a1a9c, where mainnet mode used it,
    # `python benchmarks/run_reference_bench.py --only <the 19 RGL names> --methods brdfz-mainnet`).
    refine_weighting: str | None = None
    fraction: float = 1.0  # keep this fraction of observations (sparse-input experiments)
    seed: int = 0
    mainnet_dtype: str = "float16"
    finetune_steps: int = 1000

    @property
    def weighting(self) -> str:
        if self.refine_weighting is not None:
            return self.refine_weighting
        return "uniform" if self.mode == "mainnet" else RefineSettings.weighting

    def to_dict(self) -> dict:
        d = {"mode": self.mode, "refine": self.refine, "seed": self.seed}
        if self.refine:
            d.update(refine_iterations=self.refine_iterations, refine_points=self.refine_points,
                     refine_weighting=self.weighting)
        if self.fraction < 1:
            d["fraction"] = self.fraction
        if self.mode == "mainnet":
            d.update(mainnet_dtype=self.mainnet_dtype, finetune_steps=self.finetune_steps)
        return d


@dataclass
class EncodeResult:
    entry: object
    seconds: dict = field(default_factory=dict)
    n_observations: int = 0


def encode_observations(obs: Observations, runtime: NPRuntime, settings: EncodeSettings,
                        source_file: str = "", name: str | None = None) -> EncodeResult:
    from .archive import LatentEntry

    if not 0 < settings.fraction <= 1:
        raise BrdfzError(f"fraction must be in (0, 1], got {settings.fraction}")
    if settings.weighting not in WEIGHTINGS:
        raise BrdfzError(f"unknown refinement weighting {settings.weighting!r} (one of {', '.join(WEIGHTINGS)})")
    if settings.fraction < 1:
        obs = obs.random_fraction(settings.fraction, seed=settings.seed)
    x, y = observation_arrays(obs)
    if x.shape[0] == 0:
        raise BrdfzError("no valid observations to encode", source_file or None)
    t0 = time.perf_counter()
    mu, logvar = runtime.encode_points(x, y)
    seconds = {"encoder": time.perf_counter() - t0}
    z = mu
    meta_errors = {}
    if settings.refine:
        t1 = time.perf_counter()
        z, hist = refine_latent(runtime.decode_mapped, x, y, mu, logvar,
                                RefineSettings(settings.refine_iterations, settings.refine_points,
                                               seed=settings.seed, weighting=settings.weighting))
        seconds["refine"] = time.perf_counter() - t1
        if hist[0] > 0:
            meta_errors["refine_energy_ratio"] = float(hist[-1] / hist[0])
    metadata = {
        "source_file": os.path.basename(source_file) if source_file else "",
        "source_format": obs.source_format or "observations",
        "encoder": settings.to_dict(),
        "errors": meta_errors,
        "extra": {"observations": int(x.shape[0])},
    }
    entry_name = name or obs.name or "brdf"
    if settings.mode == "latent":
        entry = LatentEntry(entry_name, np.asarray(z, np.float32), runtime.sha256, runtime.name,
                            _rounded_errors(metadata))
    elif settings.mode == "mainnet":
        from .runtime.mainnet import INTERPOLANT_POINTS, interpolant_points, mainnet_from_latent

        t2 = time.perf_counter()
        dense = None
        if obs.interpolant is not None:  # e.g. an RGL file: its own interpolation covers grazing angles
            dense = interpolant_points(obs.interpolant, INTERPOLANT_POINTS, settings.seed)
        layers, info = mainnet_from_latent(runtime, z, x, y, settings, dense=dense)
        seconds["mainnet"] = time.perf_counter() - t2
        metadata["errors"].update(info)
        # A mainnet entry is meant to be tiny: keep only what identifies how it was made.
        metadata["encoder"] = {k: metadata["encoder"][k] for k in ("mode", "mainnet_dtype", "finetune_steps", "seed")}
        metadata["errors"] = {k: v for k, v in metadata["errors"].items() if k.endswith("mapped_rmse")}
        from .archive import MainnetEntry

        entry = MainnetEntry(entry_name, layers, settings.mainnet_dtype, _rounded_errors(metadata))
    else:
        raise BrdfzError(f"unknown mode {settings.mode!r} (latent or mainnet)")
    seconds["total"] = time.perf_counter() - t0
    return EncodeResult(entry, seconds, int(x.shape[0]))


def _rounded_errors(metadata: dict) -> dict:
    """Error estimates to 4 significant digits: informative, and a few bytes instead of 18 digits.

    Applied before the entry is built because entries keep their own copy of the metadata.
    """
    return dict(metadata, errors={k: float(f"{v:.4g}") for k, v in metadata["errors"].items()})


def decode_entry(entry, archive=None, runtime: NPRuntime | None = None, progress=None) -> MerlTable:
    """A latent or mainnet entry -> the dense MERL table (missing = below the horizon)."""
    from .archive import LatentEntry, MainnetEntry

    if isinstance(entry, MainnetEntry):
        from .runtime.mainnet import decode_mainnet_table

        return decode_mainnet_table(entry.layers, name=entry.name)
    if isinstance(entry, LatentEntry):
        runtime = runtime or runtime_for(entry, archive)
        if not entry.matches_model(runtime.sha256):  # format 2.0 stores a 16-byte model ID
            raise ModelError(
                f"entry {entry.name!r} needs model {entry.model_name} ({bytes(entry.model_hash).hex()[:16]}), "
                f"but {runtime.name} ({runtime.sha256.hex()[:16]}) is loaded")
        return runtime.decode_table(entry.z, name=entry.name, progress=progress)
    raise BrdfzError(f"entry {getattr(entry, 'name', '?')!r} is not a decodable BRDF entry")


_RUNTIMES: dict = {}


def runtime_for(entry, archive=None) -> NPRuntime:
    """The runtime whose decoder hash matches a latent entry: embedded in the archive, or shipped."""
    key = bytes(entry.model_id)  # the first 16 bytes of the model's SHA-256
    if key in _RUNTIMES:
        return _RUNTIMES[key]
    if archive is not None:
        for m in archive.models():
            if bytes(m.sha256)[:16] == key:
                from .runtime.embedded import EmbeddedDecoder

                _RUNTIMES[key] = EmbeddedDecoder(m)
                return _RUNTIMES[key]
    rt = NPRuntime()
    if bytes(rt.sha256)[:16] != key:
        raise ModelError(
            f"entry {entry.name!r} was encoded with model {entry.model_name} "
            f"({key.hex()[:16]}); the shipped model is {rt.name} ({rt.sha256.hex()[:16]}) and the "
            f"archive embeds no matching decoder")
    _RUNTIMES[key] = rt
    return rt
