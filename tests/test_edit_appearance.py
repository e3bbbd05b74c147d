"""The appearance path (brdfz.edit.appearance): the geodesic of what a viewer sees (linear f_r cos
theta_i at the albedo quadrature, and the directional albedo), on a toy latent space and on a pair
of the released latents whose straight line goes darker than both ends."""

import numpy as np
import pytest

from brdfz.edit.albedo import directional_albedo
from brdfz.edit.appearance import appearance_outputs, appearance_path
from brdfz.edit.geodesic import path_point
from brdfz.edit.space import LatentSpace
from brdfz.errors import BrdfzError


def toy_space():
    # a diffuse material of albedo (z0^2, z1^2, 0): from (1, 0) (red, luminance 0.21) to (0, 1)
    # (green, 0.72) the straight line goes darker than both ends (0.16 at t = 0.23); in what a
    # viewer sees the shortest path is the straight one in (z0^2, z1^2), brightening steadily
    def mapped(z, th, td, pd):
        z = np.asarray(z, np.float64)
        return np.tile([z[0] ** 2, z[1] ** 2, 0.0], (np.size(th), 1)) / np.pi

    return LatentSpace("toy", None, mapped, lambda y: y, 2)


def brightness(space, z):
    return directional_albedo(space.brdf(z)).mean_luminance


def test_appearance_path_is_monotone_in_brightness_where_the_line_dips():
    space = toy_space()
    za, zb = np.array([1.0, 0.0]), np.array([0.0, 1.0])
    ts = np.linspace(0, 1, 11)
    line = [brightness(space, (1 - t) * za + t * zb) for t in ts]
    assert min(line) < min(line[0], line[-1]) - 0.03  # the line goes darker than both ends
    Z, info = appearance_path(space, za, zb, nodes=11)
    assert info["energy"] < info["energy_line"]
    path = [brightness(space, path_point(Z, t)) for t in ts]
    np.testing.assert_allclose([path[0], path[-1]], [line[0], line[-1]], rtol=1e-6)
    d = np.diff(path)
    assert np.all(d > 0), path  # monotone from red's brightness to green's
    assert d.max() < 1.5 * d.mean(), d  # and in nearly equal steps


def test_brightness_coordinate_is_the_measured_albedo():
    """The metric's last output is sqrt(nu) times the benchmark's brightness (it includes the
    property measured: README says so)."""
    space = toy_space()
    y = appearance_outputs(space, albedo_weight=1.0, brightness_weight=4.0)
    z = np.array([0.7, 0.4])
    assert y(z)[-1] == pytest.approx(2.0 * brightness(space, z), rel=1e-9)


def test_appearance_path_checks_its_corrections():
    with pytest.raises(BrdfzError, match="corrections"):
        appearance_path(toy_space(), [1.0, 0.0], [0.0, 1.0], corrections=[None] * 3, nodes=5)


@pytest.mark.slow
def test_released_pair_whose_line_dips_blends_monotonically_along_the_appearance_path(reference_npz):
    """green-plastic -> tungsten-carbide (released latents, the default model): on the line the
    albedo falls from 0.075 to 0.045 at t = 0.6 and rises to 0.068; on the appearance path (6 nodes
    here, for time) it falls monotonically."""
    from brdfz.corpus.reference import ReferenceModel
    from brdfz.edit.space import space_of_runtime
    from brdfz.runtime.model import NPRuntime

    ref = ReferenceModel(reference_npz)
    space = space_of_runtime(NPRuntime())
    za, zb = ref.latent("green-plastic"), ref.latent("tungsten-carbide")
    ts = np.linspace(0, 1, 6)
    line = [brightness(space, ((1 - t) * za + t * zb).astype(np.float32)) for t in ts]
    assert min(line) < min(line[0], line[-1]) - 0.01, line
    Z, _ = appearance_path(space, za, zb, nodes=6)
    path = [brightness(space, z.astype(np.float32)) for z in Z]
    d = np.diff(path)
    assert np.all(d <= 0), path
    assert d.min() > -3 * abs(path[-1] - path[0]) / 5, path  # no step over 3x the mean
