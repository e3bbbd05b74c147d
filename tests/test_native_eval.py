"""The C evaluation against brdfz's Python reference on real mainNets: networks fitted by
``brdfz encode --mode mainnet`` to 2 RGL files and 2 NBRDF MERL tables, each re-quantized into
every dtype, at random directions (brdfz_mainnet_eval) and at every MERL bin
(brdfz_mainnet_merl_table, brdfz_mainnet_eval_bins).

Tolerance: |f_C - f_ref| <= 1e-4 |f_ref| + ATOL. The Python reference evaluates the features in
float64 (rounded once to float32), the network in float32 and the output mapping in float64; the
C library runs everything in float32. Measured on these 20 networks: at most 6.4e-5 relative
where f_r > 1e-3 /sr, and absolute errors of at most ~4e-8 /sr at the small values where 1e-4
relative is below float32's own rounding of four chained expm1f; ATOL = 1e-7 /sr covers that.
"""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

from helpers import need_shared
from native_support import build_native

RTOL = 1e-4
ATOL = 1e-7  # 1/sr
DTYPES = ("float32", "float16", "int8", "mixed", "mixed8")
RGL_FILES = ("acrylic_felt_green_rgb.bsdf", "aurora_white_rgb.bsdf")
NBRDF_TABLES = ("blue-fabric", "aluminium")


@pytest.fixture(scope="module")
def native(tmp_path_factory):
    return build_native(tmp_path_factory)


@pytest.fixture(scope="module")
def requantized(tmp_path_factory):
    """(archive bytes, entries as a reader sees them): 4 fitted networks x 5 dtypes."""
    from brdfz.archive import Archive, MainnetEntry, read_archive
    from brdfz.corpus.nbrdf import NbrdfFits, materialize_nbrdf

    rgl = [need_shared("data", "rgl", f) for f in RGL_FILES]
    fits = NbrdfFits(need_shared("data", "nbrdf", "merl_nbrdf_shared.npz"))
    tmp = str(tmp_path_factory.mktemp("native-eval"))
    merl = [path for _, path, _ in materialize_nbrdf(tmp, list(NBRDF_TABLES), fits)]
    out = os.path.join(tmp, "fitted.brdfz")
    # a short fit: the point is real weights of real materials, not the best fit
    cmd = [sys.executable, "-m", "brdfz.cli.main", "encode", "--mode", "mainnet", "--dtype", "float32",
           "--no-refine", "--finetune-steps", "50", "-o", out, *rgl, *merl]
    r = subprocess.run(cmd, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    fitted = read_archive(out).mainnets()
    assert len(fitted) == 4
    entries = [MainnetEntry(f"{e.name}/{dtype}", e.layers, dtype) for e in fitted for dtype in DTYPES]
    data = Archive(entries).to_bytes()
    return data, Archive.from_bytes(data).entries


def _reference(layers, theta_h, theta_d, phi_d) -> np.ndarray:
    from brdfz.mainnet import mainnet_eval, mainnet_features, unmap_output

    return unmap_output(mainnet_eval(layers, mainnet_features(theta_h, theta_d, phi_d)))


def _assert_close(got, ref, what):
    got = np.asarray(got, np.float64)
    big = np.abs(ref) > 1e-3
    if big.any():  # shown with -s: the figure docs/native.md quotes
        print(f"{what}: worst {np.max(np.abs(got - ref)[big] / np.abs(ref)[big]):.2g} relative where f_r > 1e-3")
    bad = np.abs(got - ref) > RTOL * np.abs(ref) + ATOL
    assert not bad.any(), (f"{what}: {bad.sum()} values off, worst "
                           f"{np.max(np.abs(got - ref) / (np.abs(ref) + ATOL)):.3g} relative")


def _hemisphere(rng, n):
    v = rng.normal(size=(n, 3))
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    v[:, 2] = np.abs(v[:, 2])
    return v


@pytest.mark.slow
def test_random_directions_match_the_python_reference(native, requantized):
    from brdfz.geometry import dirs_to_rusinkiewicz

    data, entries = requantized
    rng = np.random.default_rng(7)
    n = 20000
    wi, wo = (_hemisphere(rng, n).astype(np.float32) for _ in range(2))
    wi[:200, 2] *= -1  # below the horizon on one side
    wo[200:300, 2] = 0.0  # exactly grazing: f_r = 0 too
    wi[300:400] = wo[300:400]  # theta_d = 0
    wi[400:500] = np.array([0, 0, 1], np.float32)
    wo[400:500] = np.array([0, 0, 1], np.float32)  # theta_h = theta_d = 0
    below = (wi[:, 2] <= 0) | (wo[:, 2] <= 0)
    th, td, pd = dirs_to_rusinkiewicz(wi.astype(np.float64), wo.astype(np.float64))
    with native.lib.open(data) as arc:
        assert len(arc) == len(entries) == 20
        for i, e in enumerate(entries):
            got = arc.eval(i, wi, wo)
            ref = _reference(e.layers, th, td, pd)
            ref[below] = 0.0
            assert np.all(got[below] == 0)
            _assert_close(got, ref, e.name)


@pytest.fixture(scope="module")
def merl_grid():
    from brdfz.mainnet import mainnet_features
    from brdfz.brdf import merl_geometric_mask, merl_grid_angles

    th, td, pd = (a.ravel() for a in merl_grid_angles())
    valid = merl_geometric_mask().ravel()
    return mainnet_features(th[valid], td[valid], pd[valid]), valid


@pytest.mark.slow
def test_every_merl_bin_matches_the_python_reference(native, requantized, merl_grid):
    from brdfz.mainnet import mainnet_eval, unmap_output

    data, entries = requantized
    x, valid = merl_grid
    rng = np.random.default_rng(3)
    some = rng.choice(valid.size, 5000, replace=False).astype(np.uint32)
    with native.lib.open(data) as arc:
        for i, e in enumerate(entries):
            table = arc.merl_table(i)
            assert np.all(table[~valid] == -1.0)  # missing bins, MERL's -1
            _assert_close(table[valid], unmap_output(mainnet_eval(e.layers, x)), e.name)
            at_bins = arc.eval_bins(i, some)  # one bin at a time: the same values, 0 below the horizon
            np.testing.assert_array_equal(at_bins[valid[some]], table[some][valid[some]])
            assert np.all(at_bins[~valid[some]] == 0)
