"""Nearest entries of a library by latent distance, with the rendering PSNR that shows it means something.

Distances are Euclidean in the latent space of one model; entries of other models and mainnet
entries have no place in that space and are left out (``skipped`` says which). The rendering PSNR
compares the query's sphere with each neighbour's under the same lights (64 x 64, 16 median-cut
lights of the environment; peak = the query's maximum): close latents should render alike.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import BrdfzError
from .render import COMPARE_LIGHTS, COMPARE_RESOLUTION, PointSphere, rendering_psnr


@dataclass
class Neighbour:
    name: str
    distance: float
    psnr_db: float | None = None


@dataclass
class NearResult:
    query: str
    neighbours: list
    skipped: list = field(default_factory=list)  # (name, why)

    def to_dict(self) -> dict:
        return {"query": self.query,
                "neighbours": [_neighbour_dict(n) for n in self.neighbours],
                "skipped": [{"name": n, "why": w} for n, w in self.skipped]}


def _neighbour_dict(n: Neighbour) -> dict:
    d = {"name": n.name, "latent_distance": round(n.distance, 6), "render_psnr_db": None}
    if n.psnr_db is not None:
        if np.isfinite(n.psnr_db):
            d["render_psnr_db"] = round(n.psnr_db, 2)
        else:  # identical images: PSNR is infinite (not a JSON number)
            d["identical_rendering"] = True
    return d


def candidates(query, library_entries):
    """Latent entries of the query's model; the others with the reason they are skipped."""
    from ..archive import LatentEntry, ModelEntry
    from .space import model_key, model_label

    keep, skipped = [], []
    for e in library_entries:
        if isinstance(e, ModelEntry):
            continue
        if not isinstance(e, LatentEntry):
            skipped.append((e.name, f"{e.kind} entry (no latent)"))
        elif model_key(e) != model_key(query):
            skipped.append((e.name, f"latent of another model ({model_label(e)})"))
        else:
            keep.append(e)
    return keep, skipped


def nearest(query_z, latents, k: int, exclude: int | None = None):
    """Indices and distances of the k nearest rows of ``latents`` (ties by index)."""
    Z = np.asarray(latents, np.float64)
    d = np.linalg.norm(Z - np.asarray(query_z, np.float64)[None, :], axis=1)
    if exclude is not None:
        d[exclude] = np.inf
    order = np.lexsort((np.arange(d.size), d))
    order = [int(i) for i in order if np.isfinite(d[i])][:k]
    return order, d[order]


def near(query, library_entries, space, k: int = 5, psnr: bool = True, envmap=None) -> NearResult:
    """The k latent entries of the library nearest the query's latent (itself excluded if present)."""
    from .mix import require_latent
    from .space import model_label

    require_latent(query, "near")
    if k < 1:
        raise BrdfzError(f"-k must be at least 1, got {k}")
    keep, skipped = candidates(query, library_entries)
    keep = [e for e in keep if not (e.name == query.name and np.array_equal(e.z, query.z))]
    if not keep:
        raise BrdfzError(f"no latent entry of {model_label(query)} to compare with")
    idx, dist = nearest(query.z, [e.z for e in keep], k)
    result = NearResult(query.name, [Neighbour(keep[i].name, float(d)) for i, d in zip(idx, dist)], skipped)
    if psnr:
        scene = PointSphere(envmap, COMPARE_RESOLUTION, COMPARE_LIGHTS)
        ref = scene.render(space.entry_brdf(query))
        for n, i in zip(result.neighbours, idx):
            n.psnr_db = rendering_psnr(ref, scene.render(space.entry_brdf(keep[i])), scene.mask)
    return result
