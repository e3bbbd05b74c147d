"""Renderer-neutral rendering support: evaluate brdfz entries at direction pairs, sample them.

    from brdfz.render import open_brdf, TabulatedSampler
    brdf = open_brdf("library.brdfz", "gold-paint")
    f = brdf.eval(wi, wo)                                  # (N, 3) f_r, numpy, 0 below the horizon
    sampler = TabulatedSampler(brdf)
    wo, pdf = sampler.sample(wi, u1, u2)                   # importance sampling of f_r cos theta_o

The Mitsuba 3 plugin built on these is ``brdfz.mitsuba``.
"""

from .material import (
    Brdf, LatentDirectBrdf, MainnetBrdf, TableBrdf, brdf_entries, brdf_from_entry, open_brdf, open_brdfs,
)
from .sampler import CosineSampler, SamplerSettings, TabulatedSampler

__all__ = ["Brdf", "MainnetBrdf", "TableBrdf", "LatentDirectBrdf", "open_brdf", "open_brdfs", "brdf_from_entry",
           "brdf_entries", "TabulatedSampler", "CosineSampler", "SamplerSettings"]
