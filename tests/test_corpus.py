import numpy as np
import pytest

from brdfz.brdf import merl_geometric_mask
from brdfz.corpus.analytic import ANALYTIC_MATERIALS, analytic_table
from brdfz.corpus.split import HELD_OUT, RGL_MEASURED, training_reference_names


def test_analytic_tables_are_valid_and_deterministic(analytic_tables):
    assert len(ANALYTIC_MATERIALS) >= 6
    for name, t in analytic_tables.items():
        assert np.array_equal(t.valid, merl_geometric_mask()), name
        rgb = t.rgb[t.valid]
        assert np.all(np.isfinite(rgb)) and np.all(rgb >= 0), name
    again = analytic_table("ggx-gold")
    assert np.array_equal(again.stored, analytic_tables["ggx-gold"].stored)


def test_lambert_is_albedo_over_pi(analytic_tables):
    rgb = analytic_tables["lambert-white"].rgb[merl_geometric_mask()]
    assert np.allclose(rgb, 0.8 / np.pi)


def test_specular_peaks_at_the_highlight(analytic_tables):
    t = analytic_tables["ggx-blue-gloss"].rgb
    # theta_h bin 0 (mirror direction) outshines theta_h bin 60 at the same theta_d
    assert np.all(t[0, 10, :, 2] > 10 * t[60, 10, :, 2])


def test_conductor_fresnel_rises_to_one_at_grazing():
    from brdfz.corpus.analytic import Microfacet

    gold = ANALYTIC_MATERIALS["ggx-gold"]
    f = gold.fresnel_term(np.array([1.0, 0.5, 1e-6]))
    assert np.all(f[0] < f[2]) and np.allclose(f[2], 1.0, atol=1e-3)
    assert np.all(f > 0) and np.all(f <= 1)
    schlick = Microfacet((0, 0, 0), (1, 1, 1), 0.1)
    assert np.allclose(schlick.fresnel_term(np.array([1.0]))[0], 0.04)


def test_split_is_a_spread():
    cats = set(HELD_OUT.values())
    assert len(HELD_OUT) >= 15
    assert {"diffuse", "glossy", "metallic", "fabric", "paint"} <= cats
    assert not set(HELD_OUT) & set(RGL_MEASURED)


def test_reference_names_and_split(reference_npz):
    from brdfz.corpus.reference import ReferenceModel

    m = ReferenceModel(reference_npz)
    assert len(m.names) == 151
    assert set(HELD_OUT) <= set(m.names) and set(RGL_MEASURED) <= set(m.names)
    train = training_reference_names(m.names)
    assert len(train) == 151 - len(HELD_OUT) - len(RGL_MEASURED)


def test_reference_eval_matches_the_released_convention(reference_npz):
    """f_r of a MERL material is positive, finite, zero below the horizon, and peaks at theta_h = 0."""
    from brdfz.corpus.reference import ReferenceModel

    m = ReferenceModel(reference_npz)
    th = np.array([0.01, 0.5, 0.3])
    td = np.array([0.3, 0.3, 1.5])
    pd = np.array([0.0, 0.0, 3.0])
    f = m.eval_fr("gold-paint", th, td, pd)
    assert np.all(np.isfinite(f)) and np.all(f[:2] > 0)
    assert np.all(f[0] > f[1])
    assert np.all(f[2] == 0)  # cos theta_i < 0 there


@pytest.mark.slow  # one full table through the reference model
def test_materialize_writes_merl_files(reference_npz, tmp_path):
    from brdfz.corpus.reference import ReferenceModel, materialize
    from brdfz.formats.merl import read_merl

    m = ReferenceModel(reference_npz)
    # One full float32 table (~16 s on 2 cores): the command users run, end to end.
    done = materialize(["white-paint"], str(tmp_path), m)
    t = read_merl(done[0][1])
    assert np.array_equal(t.valid, merl_geometric_mask())
    assert materialize(["white-paint"], str(tmp_path), m)[0][2] is None  # cached
    assert np.nanmax(t.rgb) > np.nanmin(t.rgb) > 0


def test_nbrdf_tables_follow_the_fits_recipe(tmp_path):
    """NBRDF MERL tables (brdfz.corpus.nbrdf): the data README's evaluation, written as MERL files."""
    from helpers import need_shared

    from brdfz.brdf import merl_geometric_mask
    from brdfz.corpus.nbrdf import NbrdfFits, materialize_nbrdf
    from brdfz.formats.merl import read_merl

    fits = NbrdfFits(need_shared("data", "nbrdf", "merl_nbrdf_shared.npz"))
    assert len(fits.names) == 40 and "aluminium" in fits.names
    k = fits.names.index("blue-fabric")
    a = fits.arrays
    th, td, pd = 0.4, 0.7, 1.2
    x = np.array([np.sin(th), 0, np.cos(th), np.sin(td) * np.cos(pd), np.sin(td) * np.sin(pd), np.cos(td)])
    h = np.maximum(x @ a["w0"][k] + a["b0"][k], 0)
    h = np.maximum(h @ a["w1"][k] + a["b1"][k], 0)
    want = np.maximum(np.expm1(h @ a["w2"][k] + a["b2"][k]), 0)
    np.testing.assert_allclose(fits.eval_fr("blue-fabric", [th], [td], [pd])[0], want, rtol=1e-5)
    (name, path, secs), = materialize_nbrdf(str(tmp_path), ["blue-fabric"], fits)
    table = read_merl(path)
    assert np.array_equal(table.valid, merl_geometric_mask()) and np.all(table.rgb[table.valid] >= 0)
    assert materialize_nbrdf(str(tmp_path), ["blue-fabric"], fits)[0][2] is None  # kept, not rewritten


def test_nbrdf_errors_name_the_problem(monkeypatch):
    import brdfz.corpus.nbrdf as nb
    from brdfz.errors import BrdfzError

    monkeypatch.setattr(nb, "DEFAULT_LOCATIONS", ())
    monkeypatch.delenv(nb.NBRDF_ENV, raising=False)
    with pytest.raises(BrdfzError, match="merl_nbrdf_shared.npz not found"):
        nb.NbrdfFits()
