"""The energy check (directional albedo, the paper's Eq. 17) and the measured properties of brdfz.edit."""

import numpy as np
import pytest

from brdfz.corpus.analytic import ANALYTIC_MATERIALS
from brdfz.edit.albedo import directional_albedo, energy_warning
from brdfz.edit.measure import diffuse_red, lobe_width, measure, specular_contrast, table_brdf


def lambert(rho):
    rho = np.asarray(rho, np.float64)
    return lambda th, td, pd: np.tile(rho / np.pi, (np.size(th), 1))


def test_lambertian_albedo_is_its_reflectance():
    a = directional_albedo(lambert([0.2, 0.5, 0.8]))
    assert a.rgb.shape == (9, 3)
    np.testing.assert_allclose(a.rgb, np.tile([0.2, 0.5, 0.8], (9, 1)), rtol=0.01)
    assert a.plausible and abs(a.max - 0.8) < 0.01
    assert energy_warning("x", a) is None


def test_energy_violation_is_flagged():
    a = directional_albedo(lambert([1.3, 1.3, 1.3]))  # reflects 130% of what it receives
    assert not a.plausible
    msg = energy_warning("hot", a)
    assert "hot" in msg and "more energy than it receives" in msg and "1.3" in msg


@pytest.mark.parametrize("name", ["ggx-blue-gloss", "ggx-gold", "beckmann-copper"])
def test_quadrature_matches_a_fine_one_on_specular_lobes(name):
    m = ANALYTIC_MATERIALS[name]
    fine = directional_albedo(m, n_u=192, n_phi=192).rgb
    np.testing.assert_allclose(directional_albedo(m).rgb, fine, rtol=0.01)


def test_measures_rank_analytic_materials_as_expected():
    gloss, rough = ANALYTIC_MATERIALS["ggx-blue-gloss"], ANALYTIC_MATERIALS["beckmann-gray-rough"]
    assert lobe_width(gloss) < lobe_width(rough)
    assert specular_contrast(gloss) > specular_contrast(rough)
    assert lobe_width(lambert([0.5, 0.5, 0.5])) == 90.0  # no peak at all
    assert diffuse_red(ANALYTIC_MATERIALS["ggx-red-plastic"]) > 0.5
    assert abs(diffuse_red(lambert([0.5, 0.5, 0.5])) - 1 / 3) < 1e-9
    assert measure(ANALYTIC_MATERIALS["lambert-white"])["albedo"] > measure(
        ANALYTIC_MATERIALS["lambert-terracotta"])["albedo"]


def test_measures_on_a_decoded_table_agree_with_the_function(memoized_analytic_tables):
    from brdfz.corpus.analytic import analytic_table

    name = "ggx-red-plastic"
    direct, tab = measure(ANALYTIC_MATERIALS[name]), measure(table_brdf(analytic_table(name)))
    assert abs(tab["albedo"] / direct["albedo"] - 1) < 0.03
    assert abs(tab["diffuse_red"] - direct["diffuse_red"]) < 0.01
    assert abs(tab["lobe_width"] - direct["lobe_width"]) < 1.0  # degrees; the table's bins are coarser
