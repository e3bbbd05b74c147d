"""brdfz.render: renderer-neutral evaluation of tables and entries, and the tabulated sampler (numpy)."""

import numpy as np
import pytest

from brdfz.brdf import MerlTable, merl_grid_angles, merl_index
from brdfz.errors import BrdfzError
from brdfz.geometry import rusinkiewicz_to_dirs
from brdfz.render import CosineSampler, TableBrdf, TabulatedSampler, open_brdf
from brdfz.render.sampler import LUMINANCE, SamplerSettings

from helpers import cached_analytic_table


def _hemisphere(rng, n):
    v = rng.normal(size=(n, 3))
    v[:, 2] = np.abs(v[:, 2])
    return v / np.linalg.norm(v, axis=1, keepdims=True)


@pytest.fixture(scope="module")
def glossy():
    return TableBrdf(cached_analytic_table("ggx-red-plastic"))


def test_linear_lookup_returns_bin_values_at_bin_centres(glossy):
    table = cached_analytic_table("ggx-red-plastic")
    th, td, pd = merl_grid_angles()
    rng = np.random.default_rng(0)
    idx = rng.integers(0, th.size, 2000)
    got = glossy.eval_angles(th.flat[idx], td.flat[idx], pd.flat[idx])
    ref = table.rgb.reshape(-1, 3)[idx]
    ok = np.all(np.isfinite(ref), axis=1)
    assert ok.sum() > 1000
    np.testing.assert_allclose(got[ok], ref[ok], rtol=1e-5, atol=1e-7)


def test_nearest_is_merl_floor_lookup():
    table = cached_analytic_table("beckmann-gray-rough")
    brdf = TableBrdf(table, interpolation="nearest")
    rng = np.random.default_rng(1)
    th, td, pd = rng.uniform(0, np.pi / 2, 3000), rng.uniform(0, np.pi / 2, 3000), rng.uniform(0, 2 * np.pi, 3000)
    i, j, k = merl_index(th, td, pd)
    ref = table.rgb[i, j, k]
    ok = np.all(np.isfinite(ref), axis=1)
    np.testing.assert_allclose(brdf.eval_angles(th, td, pd)[ok], ref[ok], rtol=1e-5, atol=1e-7)


def test_below_horizon_is_zero_and_reciprocity_holds(glossy, rng):
    wi, wo = _hemisphere(rng, 500), _hemisphere(rng, 500)
    f = glossy.eval(wi, wo)
    assert np.all(f > 0)
    np.testing.assert_allclose(glossy.eval(wo, wi), f, rtol=1e-4)
    below = wo * np.array([1, 1, -1])
    assert np.all(glossy.eval(wi, below) == 0)
    assert np.all(glossy.eval(below, wi) == 0)


def test_missing_bins_drop_out_of_the_interpolation():
    rgb = np.full((90, 90, 180, 3), 0.5)
    rgb[:, :, ::2] = np.nan  # every other phi_d bin missing
    brdf = TableBrdf(MerlTable.from_rgb(rgb, "holes"))
    rng = np.random.default_rng(2)
    f = brdf.eval_angles(rng.uniform(0, 1.5, 100), rng.uniform(0, 1.5, 100), rng.uniform(0, np.pi, 100))
    np.testing.assert_allclose(f, 0.5, rtol=1e-6)


def test_open_brdf_reads_merl_files_and_names_bad_input(tmp_path):
    from brdfz.formats.merl import write_merl

    p = tmp_path / "gold.binary"
    write_merl(cached_analytic_table("ggx-gold"), str(p))
    brdf = open_brdf(str(p))
    assert brdf.kind == "table" and brdf.name == "gold"
    wi, wo = rusinkiewicz_to_dirs(0.01, 0.5, 1.0)
    assert brdf.eval(wi, wo)[0, 0] > 1
    with pytest.raises(BrdfzError, match="(?i)no such file"):
        open_brdf(str(tmp_path / "missing.brdfz"))
    with pytest.raises(BrdfzError, match="archives only"):
        open_brdf(str(p), "gold")
    bad = tmp_path / "bad.binary"
    bad.write_bytes(b"\x00" * 40)
    with pytest.raises(BrdfzError):
        open_brdf(str(bad))


# ---- the sampler ------------------------------------------------------------------------------

def _pdf_integral(sampler, theta_i, n=800):
    """Integral of pdf(wo) over the hemisphere of wo, in h coordinates (exact change of variables)."""
    wi = np.array([[np.sin(theta_i), 0.0, np.cos(theta_i)]])
    u = (np.arange(n) + 0.5) / n
    v = (np.arange(2 * n) + 0.5) / (2 * n)
    uu, vv = np.meshgrid(u, v, indexing="ij")
    th, ph = uu.ravel() ** 2 * np.pi / 2, vv.ravel() * 2 * np.pi - np.pi
    h = np.stack([np.sin(th) * np.cos(ph), np.sin(th) * np.sin(ph), np.cos(th)], 1)
    dot = h @ wi[0]
    wo = 2 * dot[:, None] * h - wi
    d_omega_h = 2 * np.pi ** 2 * uu.ravel() * np.sin(th) / (n * 2 * n)
    p = sampler.pdf(np.broadcast_to(wi, wo.shape), wo)
    return float(np.sum(np.where(dot > 0, p * 4 * dot * d_omega_h, 0.0)))


@pytest.mark.parametrize("name", [pytest.param("lambert-white", marks=pytest.mark.slow), "ggx-blue-gloss",
                                  pytest.param("ggx-gold", marks=pytest.mark.slow)])
def test_tabulated_pdf_integrates_to_one_and_matches_sample(name):
    brdf = TableBrdf(cached_analytic_table(name))
    s = TabulatedSampler(brdf, SamplerSettings(n_theta_i=8))
    for theta_i in (0.1, 0.8, 1.35):
        # A direction lost below the horizon (a cell straddling it) is mass the pdf does not count.
        assert 0.97 < _pdf_integral(s, theta_i) < 1.003
    rng = np.random.default_rng(3)
    wi = _hemisphere(rng, 4000)
    wo, pdf = s.sample(wi, rng.random(4000), rng.random((4000, 2)))
    ok = pdf > 0
    assert ok.mean() > 0.95
    np.testing.assert_allclose(pdf[ok], s.pdf(wi[ok], wo[ok]), rtol=1e-9)
    assert np.all(wo[ok, 2] > 0)


@pytest.mark.slow
def test_tabulated_sampling_is_unbiased_and_beats_cosine_on_a_glossy_table():
    brdf = TableBrdf(cached_analytic_table("ggx-blue-gloss"))
    tab, cos = TabulatedSampler(brdf), CosineSampler()
    rng = np.random.default_rng(4)
    n = 200_000
    wi = np.tile([np.sin(0.6), 0.0, np.cos(0.6)], (n, 1))
    est = {}
    for s in (tab, cos):
        wo, pdf = s.sample(wi, rng.random(n), rng.random((n, 2)))
        f = brdf.eval(wi, wo) @ LUMINANCE * np.clip(wo[:, 2], 0, None)
        w = np.where(pdf > 0, f / np.where(pdf > 0, pdf, 1), 0.0)
        est[s.name] = (w.mean(), w.std() / np.sqrt(n))
    (m_t, e_t), (m_c, e_c) = est["tabulated"], est["cosine"]
    assert abs(m_t - m_c) < 4 * np.hypot(e_t, e_c)  # same integral (directional albedo, luminance)
    assert e_t < e_c / 4  # much lower variance


def _weight_relative_variance(brdf, sampler, theta_i, n=100_000, seed=5):
    rng = np.random.default_rng(seed)
    wi = np.tile([np.sin(theta_i), 0.0, np.cos(theta_i)], (n, 1))
    wo, pdf = sampler.sample(wi, rng.random(n), rng.random((n, 2)))
    ok = pdf > 0
    w = np.zeros(n)
    w[ok] = brdf.eval(wi[ok], wo[ok]) @ LUMINANCE * wo[ok, 2] / pdf[ok]
    return w.var() / w.mean() ** 2


def test_tabulated_sampling_follows_the_lobe_at_grazing_incidence():
    """Each slice's table averages its edges: at 80 deg, inside a wide slice whose centre reflects
    fewer half vectors above the horizon, the furnace weight stays nearly constant (a table made
    at the slice centre only leaves those directions to the cosine share: relative variance 6)."""
    brdf = TableBrdf(cached_analytic_table("ggx-red-plastic"))
    edges = TabulatedSampler(brdf, SamplerSettings(n_theta_i=8))
    centre = TabulatedSampler(brdf, SamplerSettings(n_theta_i=8, theta_supersample=1))
    assert _weight_relative_variance(brdf, edges, 1.4) < 0.5
    assert _weight_relative_variance(brdf, centre, 1.4) > 2.0
