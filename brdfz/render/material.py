"""Renderer-neutral evaluation: f_r (RGB, 1/sr) of a brdfz entry for batches of directions.

    from brdfz.render import open_brdf
    brdf = open_brdf("library.brdfz", "gold-paint")   # an entry (or a MERL .binary file)
    wi = np.array([[0.0, 0.6, 0.8]]); wo = np.array([[0.0, -0.6, 0.8]])
    f = brdf.eval(wi, wo)                               # (N, 3) f_r, 0 below the horizon

Directions are unit vectors in the local shading frame (normal = +z), numpy arrays (..., 3);
no torch, no renderer. How each kind evaluates:

* **mainnet** entries: the entry's own network, directly (spec/FORMAT.md section 10; float32),
  a few thousand multiply-adds per pair.
* **latent** entries: through their decoded MERL table (``runtime.entry_table.decode_entry``, a few seconds
  once, then kept in the cache of ``brdfz.render.cache``), interpolated trilinearly
  (``brdfz.render.table``). The shared decoder costs ~1 MFLOP per
  pair with the paper's 400x6 network, far too much per shading sample; ``latent="direct"``
  evaluates the decoder itself (for measurements: ``benchmarks/mitsuba_latent_table_error.py``
  measures the difference).
* MERL ``.binary`` tables: interpolated the same way (or with MERL's floor lookup,
  ``interpolation="nearest"``).
"""

from __future__ import annotations

import os

import numpy as np

from ..brdf import MerlTable
from ..errors import BrdfzError, FormatError
from ..geometry import dirs_to_rusinkiewicz
from .table import lookup, padded_table

INTERPOLATIONS = ("linear", "nearest")
LATENT_MODES = ("table", "direct")


def _horizon_and_angles(wi, wo):
    wi = np.asarray(wi, np.float64).reshape(-1, 3)
    wo = np.asarray(wo, np.float64).reshape(-1, 3)
    if wi.shape != wo.shape:
        raise ValueError(f"wi and wo must have the same shape, got {wi.shape} and {wo.shape}")
    above = (wi[:, 2] > 0) & (wo[:, 2] > 0)
    return above, wi, wo


class Brdf:
    """An isotropic BRDF evaluated at direction pairs. Subclasses define :meth:`eval_angles`."""

    kind = ""  # "mainnet" | "table" | "latent-direct"

    def __init__(self, name: str, source: str):
        self.name = name
        self.source = source  # "mainnet" | "latent" | "merl"

    def eval_angles(self, theta_h, theta_d, phi_d) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def eval(self, wi, wo) -> np.ndarray:
        """f_r (N, 3) float64 for unit vectors wi, wo (N, 3); 0 where either is at or below the horizon."""
        above, wi, wo = _horizon_and_angles(wi, wo)
        out = np.zeros((wi.shape[0], 3))
        if above.any():
            th, td, pd = dirs_to_rusinkiewicz(wi[above], wo[above])
            out[above] = self.eval_angles(th, td, pd)
        return out

    def __repr__(self):
        return f"{type(self).__name__}({self.name!r}, source={self.source})"


class MainnetBrdf(Brdf):
    kind = "mainnet"

    def __init__(self, entry):
        super().__init__(entry.name, "mainnet")
        self.layers = [(np.asarray(W, np.float32), np.asarray(b, np.float32)) for W, b in entry.layers]

    def eval_angles(self, theta_h, theta_d, phi_d):
        from ..mainnet import mainnet_eval, mainnet_features, unmap_output

        with np.errstate(over="ignore"):
            return unmap_output(mainnet_eval(self.layers, mainnet_features(theta_h, theta_d, phi_d)))


class TableBrdf(Brdf):
    kind = "table"

    def __init__(self, table: MerlTable | None, source: str = "merl", interpolation: str = "linear", *,
                 name: str | None = None, padded: np.ndarray | None = None):
        if interpolation not in INTERPOLATIONS:
            raise BrdfzError(f"unknown interpolation {interpolation!r} (one of {', '.join(INTERPOLATIONS)})")
        super().__init__(name if name is not None else table.name, source)
        self.interpolation = interpolation
        self.padded = padded if padded is not None else padded_table(table)

    def eval_angles(self, theta_h, theta_d, phi_d):
        return lookup(self.padded, theta_h, theta_d, phi_d, nearest=self.interpolation == "nearest")


class LatentDirectBrdf(Brdf):
    """A latent entry through its decoder at every pair (slow: for measurements, not rendering).

    Evaluates what decoding the entry gives, point by point: the model's own features and value
    mapping, the entry's correction and mean-cosine convention where it has them
    (``brdfz.edit.space.LatentSpace.entry_brdf``, the library's point evaluation of latent entries),
    or, with a runtime that predates those, the spec's features and mapping (section 10).
    """

    kind = "latent-direct"

    def __init__(self, entry, runtime):
        super().__init__(entry.name, "latent")
        self.z = np.asarray(entry.z, np.float32)
        self.runtime = runtime
        self._fn = None
        try:
            from ..edit.space import space_of_runtime
        except ImportError:
            space_of_runtime = None
        if space_of_runtime is not None:
            self._fn = space_of_runtime(runtime).entry_brdf(entry)

    def eval_angles(self, theta_h, theta_d, phi_d):
        if self._fn is not None:
            return np.asarray(self._fn(theta_h, theta_d, phi_d), np.float64)
        from ..mainnet import mainnet_features, unmap_output

        x = mainnet_features(theta_h, theta_d, phi_d)
        with np.errstate(over="ignore"):
            return unmap_output(self.runtime.decode_mapped(x, self.z.reshape(1, -1)))


def brdf_entries(archive) -> list:
    """The BRDF entries (latent and mainnet) of an archive, in file order."""
    from ..archive import LatentEntry, MainnetEntry

    return [e for e in archive.entries if isinstance(e, (LatentEntry, MainnetEntry))]


def brdf_from_entry(entry, archive=None, latent: str = "table", interpolation: str = "linear",
                    runtime=None, progress=None) -> Brdf:
    """A :class:`Brdf` for one archive entry (``archive``: where an embedded decoder may be)."""
    from ..archive import LatentEntry, MainnetEntry
    from ..runtime.entry_table import decode_entry, runtime_for

    if latent not in LATENT_MODES:
        raise BrdfzError(f"unknown latent evaluation {latent!r} (one of {', '.join(LATENT_MODES)})")
    if isinstance(entry, MainnetEntry):
        return MainnetBrdf(entry)
    if isinstance(entry, LatentEntry):
        if latent == "direct":
            return LatentDirectBrdf(entry, runtime or runtime_for(entry, archive))
        from . import cache

        key = cache.entry_key(entry)
        padded = cache.load(key)
        if padded is None:
            padded = padded_table(decode_entry(entry, archive, runtime=runtime, progress=progress))
            cache.store(key, padded)
        return TableBrdf(None, "latent", interpolation, name=entry.name, padded=padded)
    raise BrdfzError(f"entry {getattr(entry, 'name', '?')!r} is not a BRDF entry (latent or mainnet)")


def _is_archive(path: str) -> bool:
    from ..archive import MAGIC

    try:
        with open(path, "rb") as f:
            return f.read(len(MAGIC)) == MAGIC
    except OSError as e:
        raise FormatError(f"cannot read: {e.strerror}", path) from None


def open_brdfs(path: str, entries=None, **kw) -> list[Brdf]:
    """Every BRDF of a file (or the named ``entries``): a .brdfz archive or a MERL .binary table."""
    if not os.path.isfile(path):
        raise FormatError("no such file", path)
    if not _is_archive(path):
        if entries:
            raise BrdfzError("entry names apply to .brdfz archives only", path)
        from ..formats.merl import read_merl

        table = read_merl(path)
        table.name = table.name or os.path.splitext(os.path.basename(path))[0]
        return [TableBrdf(table, "merl", kw.get("interpolation", "linear"))]
    from ..archive import read_archive

    archive = read_archive(path)
    found = brdf_entries(archive)
    if entries:
        by_name = {e.name: e for e in found}
        missing = [n for n in entries if n not in by_name]
        if missing:
            raise BrdfzError(f"no BRDF entry named {', '.join(map(repr, missing))} "
                             f"(entries: {', '.join(by_name) or 'none'})", path)
        found = [by_name[n] for n in entries]
    if not found:
        raise BrdfzError("archive holds no BRDF entry", path)
    return [brdf_from_entry(e, archive, **kw) for e in found]


def open_brdf(path: str, entry: str | None = None, **kw) -> Brdf:
    """One BRDF: ``entry`` names it in a library; it may be left out when the file holds one."""
    brdfs_kw = dict(kw)
    if entry is None:
        if _is_archive(path):
            from ..archive import read_archive

            names = [e.name for e in brdf_entries(read_archive(path))]
            if len(names) > 1:
                raise BrdfzError(f"archive holds {len(names)} BRDF entries; name one "
                                 f"({', '.join(names[:8])}{', ...' if len(names) > 8 else ''})", path)
        return open_brdfs(path, None, **brdfs_kw)[0]
    return open_brdfs(path, [entry], **brdfs_kw)[0]
