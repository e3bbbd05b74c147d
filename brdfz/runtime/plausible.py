"""The encoder's physical guard: no stored entry invents energy or renders fireflies.

The CHECK renders (``runtime.guard``) look up MERL bins at sphere pixel centres lit by point
lights: they never reach the grazing half of the last theta_d bin, nor a silhouette, where a
fitted network with no data to hold it may grow without bound (its output goes through
``expm1`` four times). A path tracer reaches both on every sphere. So every candidate the encoder
may store, at every level, is also put through ``brdfz.render.energy``:

* the energy check: directional albedo <= 1 for every ``wo`` down to 89.9 degrees, or at most the
  input's own albedo there (an RGL file's interpolation grows as 1 / cos theta at grazing angles:
  that much is the measurement's, not the encoder's), plus the quadrature's tolerance;
* for networks evaluated per shading sample (mainNet entries), the firefly check: the largest
  weight of the tabulated sampler the renderers build for the entry, at grazing incidence.

A candidate that fails is never stored; a level none of whose candidates passes gives way to the
level below (``brdfz.levels``).
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from ..errors import BrdfzError
from ..render import energy


class ImplausibleError(BrdfzError):
    """No candidate of a level passes the physical checks (the level below is used instead)."""


def input_albedo(obs) -> energy.Albedo:
    """The input's own albedo down to grazing: its interpolation clipped at its largest sample (as
    the fits see it, ``input_fit.observations_table``), or its measured bins."""
    if obs.interpolant is not None:
        top = np.max(obs.rgb, axis=0) if len(obs) else np.full(3, np.inf)
        return energy.grazing_albedo(
            lambda th, td, pd: np.minimum(np.asarray(obs.interpolant(th, td, pd), np.float64), top))
    from .mainnet.sampling import observations_table

    return table_albedo(observations_table(obs))


def table_albedo(table) -> energy.Albedo:
    """The albedo of a dense MERL table as renderers look it up (missing bins count as 0)."""
    from ..render.material import TableBrdf

    brdf = TableBrdf(table, "merl", "nearest")
    return energy.grazing_albedo(lambda th, td, pd: np.nan_to_num(brdf.eval_angles(th, td, pd), nan=0.0))


def _mainnet_brdf(layers):
    from ..render.material import MainnetBrdf

    return MainnetBrdf(SimpleNamespace(name="candidate", layers=layers))


def mainnet_check(layers, reference: energy.Albedo | None) -> energy.Plausibility:
    """Both checks on a mainNet (float32 layers as stored)."""
    from ..render.sampler import TabulatedSampler

    brdf = _mainnet_brdf(layers)
    verdict = energy.check(brdf.eval_angles, reference)
    if not verdict.energy_ok:
        return verdict
    sampler = TabulatedSampler(brdf, slices=energy.firefly_slices())
    return energy.check(brdf.eval_angles, reference, brdf.eval, sampler)


def latent_check(runtime, entry, reference: energy.Albedo | None) -> energy.Plausibility:
    """The energy check of a latent entry (with its correction and residual) through its decoder."""
    from ..archive.correction import entry_decoding
    from ..mainnet import mainnet_features as angle_features, residual_eval as residual_eval_numpy
    from .refine import PointDecoder

    correction, mean_cos = entry_decoding(entry)
    residual = entry.residual_layers

    def fn(th, td, pd):
        dec = PointDecoder(runtime, th, td, pd, mean_cos)
        y = dec.mapped(entry.z)
        if residual is not None:
            y = y + residual_eval_numpy(residual, angle_features(th, td, pd))
        return dec.fr(y, correction)

    return energy.check(fn, reference)
