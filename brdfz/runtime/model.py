"""The shipped NP model through ONNX Runtime: encode observations, refine, decode tables.

A model folder holds ``model.json`` (name, config, file list) and the ONNX graphs written by
``brdfz.model.export``. Its identity, which latent entries of archives refer to, is the SHA-256
of ``decoder.onnx``: the decoder is what turns a latent back into a BRDF.
"""

from __future__ import annotations

import hashlib
import json
import os
from functools import cached_property

import numpy as np

from ..brdf import MerlTable, Observations, merl_geometric_mask, merl_grid_angles
from ..errors import ModelError
from ..features import angle_features, map_values, unmap_values
from .session import make_session

PACKAGE_MODELS = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "models")
DEFAULT_MODEL = "np7"
CHUNK = 1 << 16

_GRID_FEATURES: np.ndarray | None = None


def merl_grid_features() -> np.ndarray:
    """Features of the MERL bin centres above the horizon, in the table's C order (cached)."""
    global _GRID_FEATURES
    if _GRID_FEATURES is None:
        mask = merl_geometric_mask()
        th, td, pd = (g[mask] for g in merl_grid_angles())
        _GRID_FEATURES = angle_features(th, td, pd)
        _GRID_FEATURES.setflags(write=False)
    return _GRID_FEATURES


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
        except (OSError, ValueError) as e:
            raise ModelError(f"cannot read model manifest: {e}", self.folder) from None
        self.name = self.manifest["name"]
        self.latent_dim = int(self.manifest["config"]["latent_dim"])
        self.threads = threads
        # Full-table decodes may use the int8 decoder graph when the model card says its error is
        # within budget; refinement and point queries always use the fp32 definition.
        self.precision = precision or self.manifest.get("table_precision", "fp32")
        if self.precision not in ("fp32", "int8"):
            raise ModelError(f"unknown decode precision {self.precision!r} (fp32 or int8)")
        if self.precision == "int8" and not self.has("decoder_int8"):
            self.precision = "fp32"

    def _bytes(self, key: str) -> bytes:
        path = os.path.join(self.folder, self.manifest["files"][key])
        with open(path, "rb") as f:
            return f.read()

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

    # -- encode ---------------------------------------------------------------------------------
    def encode_points(self, x: np.ndarray, y: np.ndarray):
        """Features (N, 4) and mapped values (N, 3) -> latent mean and log-variance (d,)."""
        obs = np.concatenate([x, y], axis=1).astype(np.float32)
        total = None
        for s in range(0, obs.shape[0], CHUNK):
            part = self._encoder.run(["rsum"], {"obs": obs[s:s + CHUNK]})[0].astype(np.float64)
            total = part if total is None else total + part
        r = (total / obs.shape[0]).astype(np.float32)
        mu, logvar = self._aggregator.run(["mu", "logvar"], {"r": r})
        return mu[0], logvar[0]

    def encode(self, obs: Observations):
        x, y = observation_arrays(obs)
        return self.encode_points(x, y)

    # -- decode ---------------------------------------------------------------------------------
    def decode_mapped(self, x: np.ndarray, z: np.ndarray, progress=None) -> np.ndarray:
        return run_decoder(self._decoder, x, z, progress)

    def decode_table(self, z: np.ndarray, name: str = "", progress=None) -> MerlTable:
        session = self._decoder_int8 if self.precision == "int8" else self._decoder
        return table_from_mapped(run_decoder(session, merl_grid_features(), z, progress), name)


def run_decoder(session, x: np.ndarray, z: np.ndarray, progress=None) -> np.ndarray:
    """Decoder graph over x in chunks (bounded memory), one latent z for all points."""
    z = np.asarray(z, np.float32).reshape(1, -1)
    out = np.empty((x.shape[0], 3), np.float32)
    for s in range(0, x.shape[0], CHUNK):
        out[s:s + CHUNK] = session.run(["y"], {"x": x[s:s + CHUNK], "z": z})[0]
        if progress:
            progress(min(CHUNK, x.shape[0] - s))
    return out


def observation_arrays(obs: Observations):
    ok = np.all(np.isfinite(obs.rgb), axis=1)
    if not ok.all():
        obs = obs.subset(ok)
    return angle_features(obs.theta_h, obs.theta_d, obs.phi_d), map_values(obs.rgb)


def table_from_mapped(y: np.ndarray, name: str = "") -> MerlTable:
    """Mapped values at the valid bin centres -> MerlTable (below-horizon entries missing)."""
    rgb = np.full((90, 90, 180, 3), np.nan)
    rgb[merl_geometric_mask()] = unmap_values(y)
    return MerlTable.from_rgb(rgb, name=name)
