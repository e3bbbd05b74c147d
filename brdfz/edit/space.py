"""A latent model as a function of the latent: f_r(z, theta_h, theta_d, phi_d), plus its traits.

Editing needs only point evaluations of the decoder (never a full 90x90x180 table) and the trait
directions that ship with the model (``traits`` in its model.json). ``space_for_entry`` finds the
model of a latent entry the way decoding does (embedded in the archive, or shipped);
``ReferenceSpace`` wraps the paper's released weights (``npbrdf_reference.npz``) directly, for
benchmarks on that model's own latents.
"""

from __future__ import annotations

import numpy as np

from ..archive.correction import entry_decoding
from ..errors import BrdfzError, ModelError
from ..geometry import cos_terms, mean_cosine

CHUNK = 1 << 13  # 8,192 points: the fastest batch of the 400-wide decoder here (cache)


class NoTraitsError(ModelError):
    """The model of an entry ships no trait directions."""


def model_key(entry) -> bytes:
    """The identity of a latent entry's model: the first 16 bytes of its decoder's SHA-256 (what
    every archive version stores; a 1.0 archive holds all 32)."""
    return bytes(entry.model_hash)[:16]


def model_label(entry) -> str:
    """The entry's model for messages: its recorded name, or its model ID (hex)."""
    return entry.model_name or f"model {model_key(entry).hex()}"


def residual_at(layers, theta_h, theta_d, phi_d) -> np.ndarray:
    """A residual network's output (N, 3) at Rusinkiewicz angles (spec section 10's features)."""
    from ..mainnet import mainnet_features, residual_eval

    return residual_eval(layers, mainnet_features(theta_h, theta_d, phi_d)).astype(np.float64)


class LatentSpace:
    """One model's latent space: ``fr(z, th, td, pd)`` -> (N, 3) f_r (1/sr), 0 below the horizon.

    ``mapped(z, th, td, pd)`` is the decoder's raw output and ``unmap`` its inverse value mapping;
    ``fr`` is unmap(mapped + offset) * gain, with the optional per-entry ``correction`` (6 values:
    per-channel log-gain, then mapped offset) that a latent entry may carry.
    """

    def __init__(self, name: str, sha256: bytes | None, mapped, unmap, latent_dim: int,
                 traits: dict | None = None, trait_source: str = ""):
        self.name = name
        self.sha256 = sha256
        self._mapped = mapped
        self._unmap = unmap
        self.latent_dim = int(latent_dim)
        self.traits = {k: np.asarray(v, np.float64) for k, v in (traits or {}).items()}
        self.trait_source = trait_source

    def fr(self, z, theta_h, theta_d, phi_d, mean_cos: bool = False, correction=None, residual=None) -> np.ndarray:
        """f_r (N, 3) of latent z; ``mean_cos``: the latent decodes to f_r times the mean cosine
        (an RGL input of a model that learned RGL materials that way), so divide by it;
        ``residual``: a residual network's layers, added to the mapped output."""
        z = np.asarray(z, np.float32).reshape(-1)
        if z.size != self.latent_dim:
            raise BrdfzError(f"latent of {z.size} values for model {self.name} ({self.latent_dim}-D)")
        th, td, pd = (np.asarray(a, np.float64).ravel() for a in np.broadcast_arrays(theta_h, theta_d, phi_d))
        y = self.mapped(z, th, td, pd)
        if residual is not None:
            y += residual_at(residual, th, td, pd)
        if correction is not None:
            y += np.asarray(correction, np.float64)[3:]
        with np.errstate(over="ignore"):
            out = np.asarray(self._unmap(y), np.float64)
        ci, co = cos_terms(th, td, pd)
        if mean_cos:
            out /= mean_cosine(ci, co)[:, None]
        if correction is not None:
            out *= np.exp(np.asarray(correction, np.float64)[:3])
        out[(ci <= 0) | (co <= 0)] = 0.0
        return out

    def mapped(self, z, theta_h, theta_d, phi_d) -> np.ndarray:
        """(N, 3) the decoder's raw (mapped) output for latent z, before any correction."""
        z = np.asarray(z, np.float32).reshape(-1)
        if z.size != self.latent_dim:
            raise BrdfzError(f"latent of {z.size} values for model {self.name} ({self.latent_dim}-D)")
        th, td, pd = (np.asarray(a, np.float64).ravel() for a in np.broadcast_arrays(theta_h, theta_d, phi_d))
        y = np.empty((th.size, 3))
        for s in range(0, th.size, CHUNK):
            sl = slice(s, s + CHUNK)
            y[sl] = self._mapped(z, th[sl], td[sl], pd[sl])
        return y

    def unmap(self, y) -> np.ndarray:
        """Mapped values -> f_r (1/sr), the model's own value mapping (as decoding applies it)."""
        with np.errstate(over="ignore"):
            return np.asarray(self._unmap(y), np.float64)

    def brdf(self, z, mean_cos: bool = False, correction=None):
        """The material of latent ``z`` as a function (theta_h, theta_d, phi_d) -> (N, 3) f_r."""
        z = np.asarray(z, np.float32).copy()
        return lambda th, td, pd: self.fr(z, th, td, pd, mean_cos, correction)

    def entry_brdf(self, entry):
        """The material of a latent entry of this model, as decoding it gives (its residual too)."""
        correction, mean_cos = entry_decoding(entry)
        residual = entry.residual_layers
        z = np.asarray(entry.z, np.float32).copy()
        return lambda th, td, pd: self.fr(z, th, td, pd, mean_cos, correction, residual)

    def trait(self, name: str) -> np.ndarray:
        """The unit direction of trait ``name`` (NoTraitsError / BrdfzError when unavailable)."""
        if not self.traits:
            raise NoTraitsError(
                f"model {self.name} has no trait directions (traits belong to the model they were "
                f"made for; the paper's released model, brdfz/models/npbrdf, ships 21)")
        if name not in self.traits:
            raise BrdfzError(f"model {self.name} has no trait {name!r} (it has: {', '.join(sorted(self.traits))})")
        return self.traits[name]


def space_of_runtime(runtime) -> LatentSpace:
    """The latent space of an NPRuntime (or an archive's embedded decoder)."""
    conv = getattr(runtime, "conventions", None)
    if conv is not None and hasattr(runtime, "features"):
        def mapped(z, th, td, pd):
            return runtime.decode_mapped(runtime.features(th, td, pd), z)
        unmap = conv.unmap_values
    else:  # the brdfz-np7 conventions (a decoder without a manifest, e.g. embedded in an archive)
        from ..mainnet import mainnet_features, unmap_values

        def mapped(z, th, td, pd):
            return runtime.decode_mapped(mainnet_features(th, td, pd), z)
        unmap = unmap_values
    traits = dict(getattr(runtime, "traits", None) or {})
    manifest = getattr(runtime, "manifest", None) or {}
    source = ""
    if isinstance(manifest.get("traits"), dict):
        source = str(manifest["traits"].get("source", ""))
    dim = getattr(runtime, "latent_dim", None)
    if dim is None:
        dim = len(next(iter(traits.values()))) if traits else 7
    return LatentSpace(runtime.name, bytes(runtime.sha256), mapped, unmap, dim, traits, source)


_SPACES: dict = {}


def space_for_entry(entry, archive=None) -> LatentSpace:
    """The latent space that decodes ``entry``: the runtime decoding uses, or else any model
    shipped with brdfz whose decoder matches the entry's model identity (so that an entry of an
    model shipped with brdfz is still found, and one without traits says so)."""
    from ..runtime.entry_table import runtime_for

    key = model_key(entry)
    if key not in _SPACES:
        try:
            rt = runtime_for(entry, archive)
        except ModelError as err:
            rt = _shipped_runtime(key)
            if rt is None:
                raise err from None
        space = space_of_runtime(rt)
        if not space.traits:  # e.g. a decoder embedded in the archive: the traits of the same model
            shipped = _shipped_runtime(key)
            if shipped is not None and shipped.traits:
                donor = space_of_runtime(shipped)
                space.traits, space.trait_source = donor.traits, donor.trait_source
        _SPACES[key] = space
    return _SPACES[key]


def _shipped_runtime(key: bytes):
    import hashlib
    import os

    from ..runtime.model import PACKAGE_MODELS, NPRuntime

    for name in sorted(os.listdir(PACKAGE_MODELS)):
        folder = os.path.join(PACKAGE_MODELS, name)
        try:
            with open(os.path.join(folder, "decoder.onnx"), "rb") as f:
                digest = hashlib.sha256(f.read()).digest()
        except OSError:
            continue
        if digest[:len(key)] == key:
            return NPRuntime(folder)
    return None


class ReferenceSpace(LatentSpace):
    """The paper's released model from ``npbrdf_reference.npz`` (numpy), with its 21 traits.

    Decodes as the released decoder does for MERL materials (EPFL ones carry its mean-cosine
    factor). Its latents are those of ``names``: ``latent(name)``.
    """

    def __init__(self, path: str | None = None):
        from ..corpus.reference import ReferenceModel, paper_features, paper_unmap

        self.model = ReferenceModel(path)
        a = self.model.arrays
        traits = {str(n): v for n, v in zip(a["trait_names"], a["traits"])} if "traits" in a else {}

        def mapped(z, th, td, pd):
            return self.model.decode_mapped(paper_features(th, td, pd), z)

        super().__init__("npbrdf-reference", None, mapped, paper_unmap, self.model.latents.shape[-1], traits,
                         f"npbrdf_reference.npz ({self.model.path})")
        self.names = list(self.model.names)

    def latent(self, name: str) -> np.ndarray:
        return self.model.latent(name)
