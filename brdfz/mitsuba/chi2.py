"""Mitsuba's chi-square test of a BSDF's sample() against its pdf(), at an integration resolution
that resolves a tabulated density.

``mitsuba.chi2.ChiSquareTest`` integrates pdf() over each of its 101 x 50 histogram cells with an
``ires`` x ``ires`` trapezoid rule (default 4) and compares the result with a histogram of 10^6
samples. The rule's error is what the docs' ``ires`` parameter is for: the tabulated sampler's
density is piecewise constant over half-vector cells as small as 4e-4 rad near the highlight,
squeezed further by cos theta_i in outgoing-direction space at grazing incidence, so there the
rule misjudges the expected counts (its PDF sum drifts from the histogram sum by 1-20% at
4 x 4 to 64 x 64 points) and the test rejects a sampler whose pdf is exact. Mitsuba's own
``roughconductor`` fails the same way at theta_i = 1.4 rad with 4 x 4 points (alpha 0.01, 0.03,
0.1) and 16 x 16 (alpha 0.01): ``benchmarks/mitsuba_chi2.py --control``.

``ChunkedChiSquareTest`` is the same test with pdf() integrated in chunks of cells, so that
256 x 256 points per cell (331 million pdf() calls) fit in memory; the histogram, pooling,
statistic and significance are Mitsuba's. ``pdf_adapter`` is ``mitsuba.chi2.BSDFAdapter`` with
a sample valid when its pdf is positive (see ``benchmarks/mitsuba_chi2.py``).
"""

from __future__ import annotations

import time

import numpy as np

from .variants import import_mitsuba

mi = import_mitsuba()
import drjit as dr  # noqa: E402
from mitsuba.chi2 import ChiSquareTest  # noqa: E402

CHUNK_POINTS = 1 << 23


class ChunkedChiSquareTest(ChiSquareTest):
    """``mitsuba.chi2.ChiSquareTest`` whose pdf tabulation (the same trapezoid rule, ``ires`` x
    ``ires`` points per cell) runs in chunks of cells, then again with ``ires_fine`` x ``ires_fine``
    points in every cell where the density varies so much across the first pass's points that the
    rule's error could reach ``refine_tol`` standard deviations of the cell's count (the cells
    around a sharp highlight; an adaptive rule)."""

    def __init__(self, *args, ires_fine: int | None = None, refine_tol: float = 0.1, **kw):
        super().__init__(*args, **kw)
        self.ires_fine = ires_fine
        self.refine_tol = refine_tol
        self.refined_cells = 0

    def _integrate(self, cells: np.ndarray, ires: int):
        """(sum, max, min) of the trapezoid rule over ``cells`` (flat indices) at ``ires`` points."""
        per_cell = ires * ires
        chunk = max(1, CHUNK_POINTS // per_cell)
        cell_size = self.bounds.extents() / self.res
        spacing = cell_size / (ires - 1)
        sums, maxs, mins = [], [], []
        for c0 in range(0, len(cells), chunk):
            part = cells[c0:c0 + chunk]
            index = dr.arange(mi.UInt32, len(part) * per_cell)
            local = index // per_cell
            sub = index - local * per_cell
            cell = dr.gather(mi.UInt32, mi.UInt32(part.astype(np.uint32)), local)
            cy = cell // self.res.x
            cell2 = mi.Vector2u(cell - cy * self.res.x, cy)
            sy = sub // ires
            sub2 = mi.Vector2u(sub - sy * ires, sy)
            p = self.bounds.min + cell2 * cell_size
            p += (sub2 + 1e-4) * (1 - 2e-4) * spacing
            w = dr.prod(dr.select((sub2 == 0) | (sub2 == ires - 1), 0.5, 1))
            w *= dr.prod(spacing) * self.sample_count
            pdf = self.pdf_func(self.domain.map_forward(p))
            sums.append(np.asarray(dr.block_sum(mi.Float64(pdf) * mi.Float64(w), per_cell), np.float64))
            maxs.append(np.asarray(dr.block_reduce(dr.ReduceOp.Max, pdf, per_cell), np.float64))
            mins.append(np.asarray(dr.block_reduce(dr.ReduceOp.Min, pdf, per_cell), np.float64))
        return np.concatenate(sums), np.concatenate(maxs), np.concatenate(mins)

    def tabulate_pdf(self):
        self.histogram_start = time.time()  # Mitsuba's own (swapped) timer names
        cells = int(self.res.x * self.res.y)
        table, hi, lo = self._integrate(np.arange(cells), self.ires)
        if self.ires_fine:
            # A jump of (hi - lo) across a cell moves the trapezoid rule by up to about
            # (hi - lo) area N / ires expected samples: refine where that bound exceeds
            # refine_tol standard deviations of the cell's count (then its share of the
            # statistic is below refine_tol^2).
            area = float(dr.prod(self.bounds.extents() / self.res))
            bound = (hi - lo) * area * self.sample_count / self.ires
            refine = np.flatnonzero(bound > self.refine_tol * np.sqrt(np.maximum(table, 1.0)))
            self.refined_cells = int(refine.size)
            if refine.size:
                table[refine] = self._integrate(refine, self.ires_fine)[0]
        self.pdf = mi.Float(table.astype(np.float32))
        if not table.min() >= 0:
            self._log("Failure: Encountered a cell with a negative PDF value: %f" % (table.min() / self.sample_count))
            self.fail = True
        self.pdf_sum = mi.Float(table.sum() / self.sample_count)
        if table.sum() / self.sample_count > 1.1:
            self._log("Failure: PDF integrates to a value greater than 1.0: %f" % (table.sum() / self.sample_count))
            self.fail = True
        self.histogram_end = time.time()


def pdf_adapter(props, wi):
    """mitsuba.chi2.BSDFAdapter with samples valid where their pdf is positive."""

    def context(n):
        si = dr.zeros(mi.SurfaceInteraction3f, n)
        si.wi = wi
        return si, mi.BSDFContext()

    def sample_func(sample, *args):
        bsdf = mi.load_dict(props)
        si, ctx = context(dr.width(sample))
        bs, _ = bsdf.sample(ctx, si, sample[0], mi.Vector2f([sample[1], sample[2]]))
        return bs.wo, dr.select(bs.pdf > 0, 1.0, 0.0)

    def pdf_func(wo, *args):
        bsdf = mi.load_dict(props)
        si, ctx = context(dr.width(wo))
        return bsdf.pdf(ctx, si, wo)

    return sample_func, pdf_func


def measured_adapter(props, wi):
    """``pdf_adapter`` for Mitsuba's ``measured`` BSDF: a sample also has to lie above the horizon.

    ``measured``'s sample() reports a positive pdf, and a zero weight, for the half vectors that
    reflect wi below the horizon (1-2% of them), where its pdf() is 0; Mitsuba's own BSDFAdapter
    instead drops every zero-weight sample, also those where f_r is 0 above the horizon."""

    def context(n):
        si = dr.zeros(mi.SurfaceInteraction3f, n)
        si.wi = wi
        return si, mi.BSDFContext()

    def sample_func(sample, *args):
        bsdf = mi.load_dict(props)
        si, ctx = context(dr.width(sample))
        bs, _ = bsdf.sample(ctx, si, sample[0], mi.Vector2f([sample[1], sample[2]]))
        return bs.wo, dr.select((bs.pdf > 0) & (bs.wo.z > 0), 1.0, 0.0)

    def pdf_func(wo, *args):
        bsdf = mi.load_dict(props)
        si, ctx = context(dr.width(wo))
        return bsdf.pdf(ctx, si, wo)

    return sample_func, pdf_func


def run_chi2(sample_func, pdf_func, ires: int = 64, ires_fine: int | None = None,
             seed: int = 0) -> ChunkedChiSquareTest:
    """Run the test (1,000,000 samples, significance 0.01) on the sphere; ``.passed`` is the result."""
    from mitsuba.chi2 import SphericalDomain

    test = ChunkedChiSquareTest(domain=SphericalDomain(), sample_func=sample_func, pdf_func=pdf_func,
                                sample_dim=3, ires=ires, seed=seed, ires_fine=ires_fine)
    test.passed = bool(test.run(quiet=True))
    return test
