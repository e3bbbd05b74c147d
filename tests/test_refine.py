"""Latent refinement and latent+ corrections (brdfz.runtime.refine), judged by renders (brdfz.runtime.guard).

The fast tier checks the solver, the correction and the settings (the default encode of
test_codec_cli.py refines too); the refinements at full settings run with --full."""

import numpy as np
import pytest

from brdfz.codec import EncodeSettings, choose_latent, encode_observations
from brdfz.errors import BrdfzError
from brdfz.runtime.guard import CHECK, FIT, GenericRenders, reference_at_bins
from brdfz.runtime.model import NPRuntime
from brdfz.runtime.refine import PointDecoder, RefineSettings, fit_correction, lm, refine_mapped, refine_render

from helpers import cached_analytic_table


@pytest.fixture(scope="module")
def runtime():
    return NPRuntime()


@pytest.fixture(scope="module")
def problem(runtime):
    """A glossy analytic material (far from the training data: the encoder alone is off)."""
    obs = cached_analytic_table("ggx-red-plastic").to_observations()
    mu, logvar = runtime.encode(obs)
    fit = GenericRenders(obs, FIT)
    return obs, mu, logvar, fit, PointDecoder(runtime, *fit.angles)


def test_lm_solves_a_small_least_squares_problem():
    a = np.array([[1.0, 2.0], [3.0, 1.0], [0.5, -1.0]])
    b = np.array([1.0, 2.0, 0.0])
    x, hist = lm(lambda x: a @ x - b, np.zeros(2), np.zeros(2), np.full(2, 1e6), 1.0, 20, 1e-6)
    np.testing.assert_allclose(x, np.linalg.lstsq(a, b, rcond=None)[0], atol=1e-4)
    assert all(h2 < h1 for h1, h2 in zip(hist, hist[1:]))


@pytest.mark.slow
def test_render_refinement_lowers_the_fit_render_error(runtime, problem):
    obs, mu, logvar, fit, dec = problem
    z, hist = refine_render(fit, dec, mu, logvar)
    assert len(hist) >= 2 and hist[-1] < hist[0]
    before, after = fit.score(dec.fr(dec.mapped(mu))), fit.score(dec.fr(dec.mapped(z)))
    assert after > before + 0.1  # dB, on the FIT environments it minimized


def test_correction_lowers_the_fit_render_error_without_decoder_calls(runtime, problem):
    obs, mu, logvar, fit, dec = problem
    y = dec.mapped(mu)
    calls = []
    dec_spy = PointDecoder(runtime, *fit.angles)
    dec_spy.mapped = lambda z: calls.append(1)
    v, hist = fit_correction(fit, dec_spy, y)
    assert not calls and v.shape == (6,) and v.dtype == np.float32
    assert np.array_equal(v, v.astype(np.float16).astype(np.float32))  # what is stored is what was judged
    assert fit.score(dec.fr(y, v)) > fit.score(dec.fr(y))


@pytest.mark.slow
def test_the_stored_candidate_is_never_worse_than_the_encoder_under_check(runtime, problem):
    obs, mu, logvar, _, _ = problem
    secs = {}
    choice = choose_latent(runtime, obs, mu, logvar, EncodeSettings(correction=True), False, secs)
    assert set(choice.scores) == {"encoder", "encoder+correction", "refined", "refined+correction"}
    assert choice.scores[choice.name] == max(choice.scores.values()) >= choice.scores["encoder"]
    check = GenericRenders(obs, CHECK)
    dc = PointDecoder(runtime, *check.angles)
    assert check.score(dc.fr(dc.mapped(choice.z), choice.correction)) == pytest.approx(choice.scores[choice.name], abs=0.01)
    assert {"refine", "check"} <= set(secs)


@pytest.mark.slow
def test_encoding_is_deterministic_and_records_its_choice(runtime):
    obs = cached_analytic_table("lambert-white").to_observations()
    a = encode_observations(obs, runtime, EncodeSettings(correction=True))
    b = encode_observations(obs, runtime, EncodeSettings(correction=True))
    assert a.entry.z.tobytes() == b.entry.z.tobytes() and a.choice == b.choice
    assert a.entry.metadata["errors"]["check_psnr"] == a.candidates[a.choice]
    assert (a.entry.correction is not None) == a.choice.endswith("+correction")


@pytest.mark.slow
def test_no_refine_no_correction_stores_the_encoders_latent(runtime):
    obs = cached_analytic_table("lambert-white").to_observations()
    res = encode_observations(obs, runtime, EncodeSettings(refine=False, correction=False))
    mu, _ = runtime.encode(obs)
    np.testing.assert_allclose(res.entry.z, mu, atol=2e-3)  # float16 storage
    assert res.entry.correction is None and res.choice == "encoder"
    # nothing to choose, yet the entry keeps its CHECK-render PSNR: the estimate users trust it by
    assert res.entry.metadata["errors"]["check_psnr"] == res.candidates["encoder"] and np.isfinite(res.candidates["encoder"])
    # the correction alone is a candidate too (latent+ without refinement)
    res = encode_observations(obs, runtime, EncodeSettings(refine=False))
    assert set(res.candidates) == {"encoder", "encoder+correction"}


@pytest.mark.slow
def test_mapped_refinement_lowers_the_mapped_error(runtime):
    obs = cached_analytic_table("ggx-red-plastic").to_observations()
    x, y = runtime.encoder_inputs(obs)
    mu, logvar = runtime.encode_points(x, y)
    z, hist = refine_mapped(runtime, x, y, mu, logvar, RefineSettings(points=4096))
    sub = np.random.default_rng(5).choice(x.shape[0], 20000, replace=False)

    def err(zz):
        return float(np.mean((runtime.decode_mapped(x[sub], zz) - y[sub]) ** 2))

    assert hist[-1] < hist[0] and err(z) < err(mu)


def test_reference_at_bins_reads_a_tables_own_entries(rng):
    table = cached_analytic_table("ggx-red-plastic")
    obs = table.to_observations()
    bins = np.sort(rng.choice(np.flatnonzero(table.valid.reshape(-1)), 300, replace=False))
    f, known = reference_at_bins(obs, bins)
    assert known.all()
    np.testing.assert_allclose(f, table.rgb.reshape(-1, 3)[bins])
    sparse = obs.subset(np.arange(0, len(obs), 2))
    f2, known2 = reference_at_bins(sparse, bins)
    assert 0 < known2.sum() < bins.size and np.all(f2[~known2] == 0)


def test_unknown_objective_is_a_typed_error(runtime):
    obs = cached_analytic_table("lambert-white").to_observations()
    with pytest.raises(BrdfzError, match="objective 'linear'"):
        encode_observations(obs, runtime, EncodeSettings(refine_objective="linear"))


def test_default_objective_depends_on_the_mode():
    assert EncodeSettings().objective == "render"
    assert EncodeSettings(mode="mainnet").objective == "mapped"
    assert EncodeSettings().to_dict()["refine_objective"] == "render"
    assert "refine_objective" not in EncodeSettings(refine=False).to_dict()
