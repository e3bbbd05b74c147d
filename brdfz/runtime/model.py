"""An NP model folder through ONNX Runtime: encode observations, decode points and tables.

A model folder holds ``model.json`` (name, config, conventions, file list, traits) and the ONNX
graphs written by ``brdfz export-model`` or ``brdfz import-model``. Its identity, which latent
entries of archives refer to, is the SHA-256 of ``decoder.onnx``: the decoder is what turns a
latent back into a BRDF. Everything model-specific around the graphs (angle features, value
mapping, what the encoder is fed, how RGL inputs enter) comes from ``brdfz.conventions``.
"""

from __future__ import annotations

import hashlib
import json
import os
from functools import cached_property

import numpy as np

from ..brdf import MerlTable, Observations, merl_geometric_mask, merl_grid_angles
from ..conventions import Conventions
from ..errors import ModelError
from ..geometry import cos_terms, mean_cos, mean_cosine
from .grid import grid_features
from .phi_stride import phi_stride_plan
from .session import make_session
from .table import grid_residual, table_from_mapped

PACKAGE_MODELS = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "models")
DEFAULT_MODEL = "npbrdf"  # latent mode: the paper's released model (benchmarks/latent_released.py)
# Mainnet mode starts from the same model: its encoder's latent through the hyperNet distilled from
# the released decoder (docs/results.md, "Mainnet mode: the start"). A mainNet needs no shared
# model, so which model started it is invisible to readers.
DEFAULT_MAINNET_MODEL = "npbrdf"
CHUNK = 1 << 16
# A full-grid encoder's mean is estimated from at most this many valid entries (a random,
# seeded subset): the mean of 2^18 encoder outputs is within rendering noise of the mean of
# all 1.1M, at a quarter of the encode time (benchmarks/results/2026-12-16-encoder-points.md).
FULL_GRID_ENCODER_POINTS = 1 << 18


def default_model(mode: str = "latent") -> str:
    return DEFAULT_MAINNET_MODEL if mode == "mainnet" else DEFAULT_MODEL


def shipped_models() -> dict:
    """Folder name -> decoder SHA-256 (hex) of every model shipped in the package."""
    out = {}
    for name in sorted(os.listdir(PACKAGE_MODELS)):
        try:
            with open(os.path.join(PACKAGE_MODELS, name, "model.json")) as f:
                out[name] = json.load(f).get("decoder_sha256", "")
        except (OSError, ValueError):
            continue
    return out


def model_dir(name_or_path: str | None = None) -> str:
    if name_or_path and os.path.isdir(name_or_path):
        return name_or_path
    env = os.environ.get("BRDFZ_MODEL")
    if not name_or_path and env:
        return env
    path = os.path.join(PACKAGE_MODELS, name_or_path or DEFAULT_MODEL)
    if not os.path.isfile(os.path.join(path, "model.json")):
        raise ModelError(f"model {name_or_path or DEFAULT_MODEL!r} not found (looked in {path})")
    return path


class NPRuntime:
    """Encoder, aggregator and decoder sessions of one model folder (sessions created on first use)."""

    def __init__(self, folder: str | None = None, threads: int | None = None, precision: str | None = None):
        self.folder = model_dir(folder)
        try:
            with open(os.path.join(self.folder, "model.json")) as f:
                self.manifest = json.load(f)
            self.name = self.manifest["name"]
            self.latent_dim = int(self.manifest["config"]["latent_dim"])
        except (OSError, ValueError, KeyError, TypeError) as e:
            raise ModelError(f"cannot read model manifest: {e}", self.folder) from None
        self.conventions = Conventions.from_manifest(self.manifest, self.folder)
        self.threads = threads
        # Full-table decodes may use the int8 decoder graph when the model card says its error is
        # within budget; refinement and point queries always use the fp32 definition.
        self.precision = precision or self.manifest.get("table_precision", "fp32")
        if self.precision not in ("fp32", "int8"):
            raise ModelError(f"unknown decode precision {self.precision!r} (fp32 or int8)")
        if self.precision == "int8" and not self.has("decoder_int8"):
            self.precision = "fp32"

    def _bytes(self, key: str) -> bytes:
        try:
            path = os.path.join(self.folder, self.manifest["files"][key])
            with open(path, "rb") as f:
                return f.read()
        except (OSError, KeyError) as e:
            raise ModelError(f"model file {key!r} missing ({e})", self.folder) from None

    @cached_property
    def decoder_bytes(self) -> bytes:
        return self._bytes("decoder")

    @cached_property
    def sha256(self) -> bytes:
        return hashlib.sha256(self.decoder_bytes).digest()

    @cached_property
    def _decoder(self):
        return make_session(self.decoder_bytes, self.threads)

    @cached_property
    def _decoder_int8(self):
        return make_session(self._bytes("decoder_int8"), self.threads)

    @cached_property
    def _encoder(self):
        return make_session(self._bytes("encoder"), self.threads)

    @cached_property
    def _aggregator(self):
        return make_session(self._bytes("aggregator"), self.threads)

    def has(self, key: str) -> bool:
        return key in self.manifest.get("files", {})

    @cached_property
    def traits(self) -> dict:
        """Editing directions shipped with the model (name -> (d,) vector); empty if it has none."""
        t = self.manifest.get("traits") or {}
        names, vectors = t.get("names", []), t.get("vectors", [])
        if len(names) != len(vectors):
            raise ModelError("model.json: traits names and vectors differ in length", self.folder)
        return {str(n): np.asarray(v, np.float32) for n, v in zip(names, vectors)}

    @cached_property
    def latent_spread(self) -> np.ndarray | None:
        """Per-dimension standard deviation of the training materials' latents, if the model records it."""
        st = self.manifest.get("latent_stats")
        return np.asarray(st["std"], np.float64) if st else None

    # -- conventions ----------------------------------------------------------------------------
    def features(self, theta_h, theta_d, phi_d) -> np.ndarray:
        return self.conventions.angle_features(theta_h, theta_d, phi_d)

    @property
    def grid_features(self) -> np.ndarray:
        return grid_features(self.conventions)

    def uses_mean_cos(self, obs_or_format) -> bool:
        """Whether an input of this source format enters (and its latent decodes) times the mean cosine."""
        fmt = obs_or_format if isinstance(obs_or_format, str) else obs_or_format.source_format
        return self.conventions.rgl_input == "mean-cos" and fmt == "rgl"

    # -- encode ---------------------------------------------------------------------------------
    def encode_points(self, x: np.ndarray, y: np.ndarray):
        """Features (N, F) and mapped values (N, 3) -> latent mean and log-variance (d,).

        For a ``full-grid`` encoder the points stand for the grid entries above the horizon: their
        mean encoder output is weighted by the share of those entries, and the model's fixed sum
        over the entries below the horizon (where the encoder was fed y = 0) is added.
        """
        total = self._encoder_sum(x, y)
        if self.conventions.encoder_input == "full-grid":
            fg = self.manifest["full_grid"]
            above = fg["grid_entries"] - fg["below_horizon_entries"]
            total = total * (above / x.shape[0]) + np.asarray(fg["below_horizon_rsum"], np.float64)[None]
            r = (total / fg["grid_entries"]).astype(np.float32)
        else:
            r = (total / x.shape[0]).astype(np.float32)
        mu, logvar = self._aggregator.run(["mu", "logvar"], {"r": r})
        return mu[0], logvar[0]

    def _encoder_sum(self, x, y) -> np.ndarray:
        obs = np.concatenate([x, y], axis=1).astype(np.float32)
        total = None
        for s in range(0, obs.shape[0], CHUNK):
            part = self._encoder.run(["rsum"], {"obs": obs[s:s + CHUNK]})[0].astype(np.float64)
            total = part if total is None else total + part
        return total

    def encoder_inputs(self, obs: Observations, seed: int = 0):
        """The (x, y) the encoder is fed for these observations, in the model's conventions.

        A full-grid encoder wants the grid's entries: an input with its own interpolation (an RGL
        file) is evaluated at the valid bin centres; scattered or sparse observations are used as
        they are (the full-grid mean is then estimated from them). At most
        ``FULL_GRID_ENCODER_POINTS`` points, a seeded random subset, go through the encoder.
        """
        th, td, pd, rgb = obs.theta_h, obs.theta_d, obs.phi_d, obs.rgb
        if self.conventions.encoder_input == "full-grid" and obs.interpolant is not None:
            mask = merl_geometric_mask()
            th, td, pd = (g[mask] for g in merl_grid_angles())
            rgb = None
        if th.size > FULL_GRID_ENCODER_POINTS and self.conventions.encoder_input == "full-grid":
            rng = np.random.default_rng(seed)
            keep = np.sort(rng.choice(th.size, FULL_GRID_ENCODER_POINTS, replace=False))
            th, td, pd = th[keep], td[keep], pd[keep]
            rgb = rgb[keep] if rgb is not None else None
        if rgb is None:
            rgb = np.asarray(obs.interpolant(th, td, pd), np.float64)
        ok = np.all(np.isfinite(rgb), axis=1)
        th, td, pd, rgb = th[ok], td[ok], pd[ok], np.clip(rgb[ok], 0, None)
        if self.uses_mean_cos(obs):
            rgb = rgb * mean_cos(th, td, pd)[:, None]
        return self.features(th, td, pd), self.conventions.map_values(rgb)

    def encode(self, obs: Observations, seed: int = 0):
        return self.encode_points(*self.encoder_inputs(obs, seed))

    # -- decode ---------------------------------------------------------------------------------
    def decode_mapped(self, x: np.ndarray, z: np.ndarray, progress=None) -> np.ndarray:
        return run_decoder(self._decoder, x, z, progress)

    def decode_fr(self, z, theta_h, theta_d, phi_d, mean_cos_input: bool = False) -> np.ndarray:
        """f_r (N, 3) at any Rusinkiewicz angles (0 below the horizon), fp32 decoder.

        ``mean_cos_input``: the latent was encoded from values times the mean cosine (an RGL input
        of a ``mean-cos`` model), so the decoded values are divided by it.
        """
        th, td, pd = (np.asarray(v, np.float64).ravel() for v in (theta_h, theta_d, phi_d))
        f = self.conventions.unmap_values(self.decode_mapped(self.features(th, td, pd), z))
        ci, co = cos_terms(th, td, pd)
        f[(ci <= 0) | (co <= 0)] = 0.0
        if mean_cos_input:
            f /= mean_cosine(ci, co)[:, None]
        return f

    @property
    def phi_stride(self) -> int:
        """Full-table decodes evaluate every k-th phi_d bin and interpolate (model.json ``table_decode``)."""
        return int(self.manifest.get("table_decode", {}).get("phi_d_stride", 1))

    def decode_grid_mapped(self, z: np.ndarray, progress=None, phi_stride: int | None = None) -> np.ndarray:
        """Mapped values at the valid bin centres, in the table's C order."""
        stride = self.phi_stride if phi_stride is None else int(phi_stride)
        session = self._decoder_int8 if self.precision == "int8" else self._decoder
        if stride <= 1:
            return run_decoder(session, self.grid_features, z, progress)
        plan = phi_stride_plan(stride)
        report = None
        if progress:  # progress counts table entries, of which each sample stands for ~stride
            share = plan.n_valid / plan.n_samples
            report = lambda n: progress(int(round(n * share)))  # noqa: E731
        y = run_decoder(session, self.features(*plan.angles), z, report)
        return plan.interpolate(y)

    def decode_table(self, z: np.ndarray, name: str = "", progress=None, mean_cos_input: bool = False,
                     phi_stride: int | None = None, correction=None, residual=None) -> MerlTable:
        """The latent's MERL table; ``residual``: a residual network's layers (spec section 7.1),
        evaluated at every bin (it is cheap) and added to the decoder's mapped output."""
        y = self.decode_grid_mapped(z, progress, phi_stride)
        if residual is not None:
            y = np.asarray(y, np.float64) + grid_residual(residual)
        return table_from_mapped(y, name, self.conventions, mean_cos_input, correction)


def run_decoder(session, x: np.ndarray, z: np.ndarray, progress=None) -> np.ndarray:
    """Decoder graph over x in chunks (bounded memory), one latent z for all points."""
    z = np.asarray(z, np.float32).reshape(1, -1)
    out = np.empty((x.shape[0], 3), np.float32)
    for s in range(0, x.shape[0], CHUNK):
        out[s:s + CHUNK] = session.run(["y"], {"x": x[s:s + CHUNK], "z": z})[0]
        if progress:
            progress(min(CHUNK, x.shape[0] - s))
    return out


# The one cache of loaded models (brdfz.api, brdfz.codec, brdfz.levels): loading the ONNX graphs
# takes a while, and a pipeline encodes and decodes many entries with a few models.
_RUNTIMES: dict = {}


def cached_runtime(key, load) -> NPRuntime:
    """The runtime kept under ``key`` (a model's name or folder, or a model ID), made by ``load()``
    the first time; nothing is kept when ``load`` raises."""
    if key not in _RUNTIMES:
        _RUNTIMES[key] = load()
    return _RUNTIMES[key]


def load_model(name_or_path: str | None = None, mode: str = "latent") -> NPRuntime:
    """A shipped model's name or a model folder (None: ``mode``'s default), loaded once per process."""
    key = name_or_path or default_model(mode)
    return cached_runtime(key, lambda: NPRuntime(key))
