"""A latent model as a function of the latent: f_r(z, theta_h, theta_d, phi_d), plus its traits.

Editing needs only point evaluations of the decoder (never a full 90x90x180 table) and the trait
directions that ship with the model (``traits`` in its model.json). ``space_for_entry`` finds the
model of a latent entry the way decoding does (embedded in the archive, or shipped);
``ReferenceSpace`` wraps the paper's released weights (``npbrdf_reference.npz``) directly, for
benchmarks on that model's own latents.
"""

from __future__ import annotations

import numpy as np

from ..errors import BrdfzError, ModelError
from ..geometry import cos_terms

CHUNK = 1 << 13  # 8,192 points: the fastest batch of the 400-wide decoder here (cache)


class NoTraitsError(ModelError):
    """The model of an entry ships no trait directions."""


class LatentSpace:
    """One model's latent space: ``fr(z, th, td, pd)`` -> (N, 3) f_r (1/sr), 0 below the horizon."""

    def __init__(self, name: str, sha256: bytes | None, fr, latent_dim: int, traits: dict | None = None,
                 trait_source: str = ""):
        self.name = name
        self.sha256 = sha256
        self._fr = fr
        self.latent_dim = int(latent_dim)
        self.traits = {k: np.asarray(v, np.float64) for k, v in (traits or {}).items()}
        self.trait_source = trait_source
        self._mean_cos_formats: tuple = ()

    def fr(self, z, theta_h, theta_d, phi_d, mean_cos: bool = False) -> np.ndarray:
        """f_r (N, 3) of latent z; ``mean_cos``: the latent decodes to f_r times the mean cosine
        (an RGL input of a model that learned RGL materials that way), so divide by it."""
        z = np.asarray(z, np.float32).reshape(-1)
        if z.size != self.latent_dim:
            raise BrdfzError(f"latent of {z.size} values for model {self.name} ({self.latent_dim}-D)")
        th, td, pd = (np.asarray(a, np.float64).ravel() for a in np.broadcast_arrays(theta_h, theta_d, phi_d))
        out = np.empty((th.size, 3))
        for s in range(0, th.size, CHUNK):
            sl = slice(s, s + CHUNK)
            out[sl] = self._fr(z, th[sl], td[sl], pd[sl])
        ci, co = cos_terms(th, td, pd)
        out[(ci <= 0) | (co <= 0)] = 0.0
        if mean_cos:
            out /= np.clip(0.5 * (ci + co), 1e-3, None)[:, None]
        return out

    def brdf(self, z, mean_cos: bool = False):
        """The material of latent ``z`` as a function (theta_h, theta_d, phi_d) -> (N, 3) f_r."""
        z = np.asarray(z, np.float32).copy()
        return lambda th, td, pd: self.fr(z, th, td, pd, mean_cos)

    def uses_mean_cos(self, entry) -> bool:
        """Whether ``entry`` decodes as f_r times the mean cosine (its source format says so)."""
        return bool(self._mean_cos_formats) and entry.metadata.get("source_format", "") in self._mean_cos_formats

    def entry_brdf(self, entry):
        """The material of a latent entry of this model, as decoding it would give."""
        return self.brdf(entry.z, self.uses_mean_cos(entry))

    def trait(self, name: str) -> np.ndarray:
        """The unit direction of trait ``name`` (NoTraitsError / BrdfzError when unavailable)."""
        if not self.traits:
            raise NoTraitsError(
                f"model {self.name} has no trait directions (traits belong to the model they were "
                f"made for; the paper's released model, brdfz/models/npbrdf, ships 21)")
        if name not in self.traits:
            raise BrdfzError(f"model {self.name} has no trait {name!r} (it has: {', '.join(sorted(self.traits))})")
        return self.traits[name]


def _np7_fr(runtime):
    """Point evaluation through ``decode_mapped`` with the brdfz-np7 conventions (older models)."""
    from ..features import angle_features, unmap_values

    def fr(z, th, td, pd):
        return unmap_values(runtime.decode_mapped(angle_features(th, td, pd), z))

    return fr


def space_of_runtime(runtime) -> LatentSpace:
    """The latent space of an NPRuntime (or an archive's embedded decoder)."""
    if hasattr(runtime, "decode_fr"):
        def fr(z, th, td, pd):
            return runtime.decode_fr(z, th, td, pd)
    else:
        fr = _np7_fr(runtime)
    traits = dict(getattr(runtime, "traits", None) or {})
    manifest = getattr(runtime, "manifest", None) or {}
    source = ""
    if isinstance(manifest.get("traits"), dict):
        source = str(manifest["traits"].get("source", ""))
    dim = getattr(runtime, "latent_dim", None)
    if dim is None:
        dim = len(next(iter(traits.values()))) if traits else 7
    space = LatentSpace(runtime.name, bytes(runtime.sha256), fr, dim, traits, source)
    if hasattr(runtime, "uses_mean_cos") and runtime.uses_mean_cos("rgl"):
        space._mean_cos_formats = ("rgl",)
    return space


_SPACES: dict = {}


def space_for_entry(entry, archive=None) -> LatentSpace:
    """The latent space that decodes ``entry`` (matched by the decoder's SHA-256, as decoding does)."""
    from ..codec import runtime_for

    key = bytes(entry.model_hash)
    if key not in _SPACES:
        _SPACES[key] = space_of_runtime(runtime_for(entry, archive))
    return _SPACES[key]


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

        def fr(z, th, td, pd):
            return paper_unmap(self.model.decode_mapped(paper_features(th, td, pd), z))

        super().__init__("npbrdf-reference", None, fr, self.model.latents.shape[-1], traits,
                         f"npbrdf_reference.npz ({self.model.path})")
        self.names = list(self.model.names)

    def latent(self, name: str) -> np.ndarray:
        return self.model.latent(name)
