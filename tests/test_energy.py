"""The physical guard: the energy check down to grazing angles and the firefly check, on real
entries, and the encoder's choice never storing a candidate that fails them."""

import numpy as np
import pytest

from brdfz.render import energy
from brdfz.render.sampler import SamplerSettings, TabulatedSampler
from brdfz.runtime import plausible
from brdfz.mainnet import init_layers

from conftest import need_shared


def _lambertian(rho):
    return lambda th, td, pd: np.full((np.size(th), 3), rho / np.pi)


def test_albedo_of_a_lambertian_is_exact_down_to_grazing():
    a = energy.grazing_albedo(_lambertian(0.8))
    # the half-vector rule integrates cos theta_i over the hemisphere for every wo, 89.9 deg included
    assert np.allclose(a.rgb, 0.8, rtol=0.01), a.rgb[:, 0]


def _ggx(alpha):
    def f(th, td, pd):
        from brdfz.geometry import cos_terms

        ci, co = cos_terms(th, td, pd)
        a2 = alpha * alpha
        d = a2 / (np.pi * (np.cos(th) ** 2 * (a2 - 1) + 1) ** 2)

        def g1(c):
            c = np.clip(c, 1e-9, 1)
            return 2 * c / (c + np.sqrt(a2 + (1 - a2) * c * c))

        v = d * g1(ci) * g1(co) / (4 * np.clip(ci, 1e-9, None) * np.clip(co, 1e-9, None))
        return np.repeat(v[:, None], 3, axis=1)
    return f


def test_a_sharp_energy_conserving_lobe_passes_and_its_estimate_is_stable():
    f = _ggx(0.05)  # a mirror-like GGX with F = 1: it loses energy at grazing angles, never gains
    coarse = energy.directional_albedo(f, energy.GRAZING_THETA_O_DEG, 48, 48).rgb[:, 0]
    fine = energy.directional_albedo(f, energy.GRAZING_THETA_O_DEG, 128, 128).rgb[:, 0]
    assert np.all(np.abs(coarse - fine) <= 0.02), (coarse, fine)
    assert energy.check(f).ok


def test_energy_limit_is_one_or_the_inputs_own_albedo():
    ref = energy.grazing_albedo(_lambertian(0.5))
    assert np.allclose(energy.energy_limit(ref), 1 + energy.ENERGY_TOLERANCE)
    bright = energy.Albedo(ref.theta_o_deg, np.full_like(ref.rgb, 3.0))
    assert np.allclose(energy.energy_limit(bright), 3.0 * (1 + energy.ENERGY_TOLERANCE))


def test_sampler_built_on_some_slices_matches_the_full_build_there():
    from types import SimpleNamespace

    from brdfz.render.material import MainnetBrdf

    brdf = MainnetBrdf(SimpleNamespace(name="x", layers=init_layers(seed=3, y_mean=np.full(3, 2.0))))
    settings = SamplerSettings(n_theta_i=8, n_u=16, n_v=16)
    full = TabulatedSampler(brdf, settings)
    part = TabulatedSampler(brdf, settings, slices={6, 7})
    assert np.array_equal(full.cell_mass[6:], part.cell_mass[6:])


@pytest.fixture(scope="module")
def firefly_layers():
    import brdfz

    path = need_shared("data", "regress", "firefly-mainnet.brdfz")
    return brdfz.open(path)["firefly"].raw.layers


def test_the_firefly_entry_fails_the_energy_check(firefly_layers):
    verdict = plausible.mainnet_check(firefly_layers, None)
    assert not verdict.ok and not verdict.energy_ok
    assert verdict.albedo.argmax_theta_o >= 88.0  # its energy is invented at grazing angles
    assert "albedo" in verdict.reason()


def test_the_firefly_entrys_samples_carry_huge_weights(firefly_layers):
    from brdfz.render.material import MainnetBrdf
    from types import SimpleNamespace

    brdf = MainnetBrdf(SimpleNamespace(name="firefly", layers=firefly_layers))
    sampler = TabulatedSampler(brdf, slices=energy.firefly_slices())
    weights = energy.sample_weights(brdf.eval, sampler)
    assert weights.max() > 1e6  # what Mitsuba showed as pixels 1e7 times the measurement's peak


def test_candidate_choice_skips_an_implausible_best_score(firefly_layers):
    from brdfz.formats import load_observations
    from brdfz.runtime.mainnet.input_fit import best_plausible
    import os

    demo = os.path.join(os.path.dirname(plausible.__file__), "..", "demo", "irid_flake_paint2_rgb.bsdf")
    obs = load_observations(demo)
    tame = init_layers(seed=0, y_mean=np.full(3, 1.0))  # a smooth, dim network
    candidates = [(60.0, 0, "highlight", firefly_layers, {}), (40.0, -1, "start", tame, {})]
    score, objective, layers, _ = best_plausible(obs, candidates, "mainNet")
    assert objective == "start" and layers is tame
    with pytest.raises(plausible.ImplausibleError, match="physical checks"):
        best_plausible(obs, candidates[:1], "mainNet")
