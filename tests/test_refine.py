"""Latent refinement (brdfz.runtime.refine) with the shipped model through ONNX Runtime."""

import json

import numpy as np
import pytest

from brdfz.features import RENDER_WEIGHT_FLOOR, angle_features, render_weight
from brdfz.geometry import cos_terms
from brdfz.runtime.model import NPRuntime, observation_arrays
from brdfz.runtime.refine import RefineSettings, refine_latent

from conftest import cached_analytic_table


def test_render_weight_matches_cos_terms(rng):
    th, td, pd = rng.random(500) * np.pi / 2, rng.random(500) * np.pi / 2, rng.random(500) * np.pi
    ci, co = cos_terms(th, td, pd)
    w = render_weight(angle_features(th, td, pd))
    np.testing.assert_allclose(w, RENDER_WEIGHT_FLOOR + np.clip(ci * co, 0, 1), atol=1e-5)


@pytest.fixture(scope="module")
def runtime():
    return NPRuntime()


@pytest.fixture(scope="module")
def problem(runtime):
    """Observations of a glossy analytic material and the encoder's posterior for them."""
    x, y = observation_arrays(cached_analytic_table("ggx-red-plastic").to_observations())
    keep = np.random.default_rng(0).choice(x.shape[0], 50_000, replace=False)
    x, y = x[keep], y[keep]
    mu, logvar = runtime.encode_points(x, y)
    return x, y, mu, logvar


def _errors(runtime, x, y, z):
    """(uniform, render-weighted) mean squared mapped-domain error of latent z on all observations."""
    se = np.sum((runtime.decode_mapped(x, z).astype(np.float64) - y) ** 2, axis=1)
    w = render_weight(x).astype(np.float64)
    return se.mean(), np.sum(w * se) / w.sum()


@pytest.mark.parametrize("weighting", ["render", "uniform"])
def test_refinement_lowers_its_energy_and_its_error(runtime, problem, weighting):
    x, y, mu, logvar = problem
    z, hist = refine_latent(runtime.decode_mapped, x, y, mu, logvar, RefineSettings(weighting=weighting))
    assert len(hist) >= 2 and all(b < a for a, b in zip(hist, hist[1:]))
    assert hist[-1] < 0.9 * hist[0]
    before, after = _errors(runtime, x, y, mu), _errors(runtime, x, y, z)
    k = 1 if weighting == "render" else 0
    # measured on all 50k observations, not only the 4,096 it fitted
    assert after[k] < 0.9 * before[k]


def test_each_weighting_wins_on_its_own_measure(runtime, problem):
    x, y, mu, logvar = problem
    z_r, _ = refine_latent(runtime.decode_mapped, x, y, mu, logvar, RefineSettings(weighting="render"))
    z_u, _ = refine_latent(runtime.decode_mapped, x, y, mu, logvar, RefineSettings(weighting="uniform"))
    assert not np.allclose(z_r, z_u, atol=1e-3)
    err_r, err_u = _errors(runtime, x, y, z_r), _errors(runtime, x, y, z_u)
    assert err_r[1] < err_u[1]  # render-weighted error: the render-weighted fit is better
    assert err_u[0] < err_r[0]  # plain error: the uniform fit is better


def test_refinement_is_deterministic(runtime, problem):
    x, y, mu, logvar = problem
    a, _ = refine_latent(runtime.decode_mapped, x, y, mu, logvar, RefineSettings(seed=3))
    b, _ = refine_latent(runtime.decode_mapped, x, y, mu, logvar, RefineSettings(seed=3))
    assert a.tobytes() == b.tobytes()


def test_unknown_weighting_is_rejected(runtime, problem):
    x, y, mu, logvar = problem
    with pytest.raises(ValueError, match="weighting"):
        refine_latent(runtime.decode_mapped, x, y, mu, logvar, RefineSettings(weighting="linear"))


def test_cli_records_the_weighting_and_rejects_unknown_ones(tmp_path):
    from click.testing import CliRunner

    from brdfz.archive import read_archive
    from brdfz.cli.main import cli
    from brdfz.formats.merl import write_merl

    src = tmp_path / "red.binary"
    write_merl(cached_analytic_table("ggx-red-plastic"), str(src))
    runner = CliRunner()
    zs = {}
    for w in ("render", "uniform"):
        out = tmp_path / f"{w}.brdfz"
        r = runner.invoke(cli, ["encode", str(src), "-o", str(out), "--refine-weighting", w, "-q"])
        assert r.exit_code == 0, r.output
        entry = read_archive(str(out)).entries[0]
        assert entry.metadata["encoder"]["refine_weighting"] == w
        zs[w] = entry.z
    assert not np.array_equal(zs["render"], zs["uniform"])
    r = runner.invoke(cli, ["encode", str(src), "-o", str(tmp_path / "x.brdfz"), "--refine-weighting", "linear"])
    assert r.exit_code == 2 and "linear" in r.output
    assert not (tmp_path / "x.brdfz").exists()
    assert json.dumps(entry.metadata)  # metadata stays plain JSON


def test_default_weighting_depends_on_the_mode():
    from brdfz.codec import EncodeSettings

    assert EncodeSettings().weighting == "render"
    assert EncodeSettings().to_dict()["refine_weighting"] == "render"
    # mainnet: z only starts a fine-tuning on the plain mapped-domain error
    assert EncodeSettings(mode="mainnet").weighting == "uniform"
    assert EncodeSettings(mode="mainnet", refine_weighting="render").weighting == "render"
    assert "refine_weighting" not in EncodeSettings(refine=False).to_dict()


def test_library_rejects_an_unknown_weighting_with_a_typed_error(runtime):
    from brdfz.codec import EncodeSettings, encode_observations
    from brdfz.errors import BrdfzError

    obs = cached_analytic_table("lambert-white").to_observations()
    with pytest.raises(BrdfzError, match="weighting 'linear'"):
        encode_observations(obs, runtime, EncodeSettings(refine_weighting="linear"))
