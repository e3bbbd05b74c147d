"""Geodesic blends (brdfz.edit.geodesic) on a toy latent space where the straight line is not the
shortest path through the outputs."""

import numpy as np
import pytest

from brdfz.edit.geodesic import geodesic_path, path_point, probe_directions
from brdfz.edit.space import LatentSpace
from brdfz.errors import BrdfzError


def toy_space():
    # output (z0, z1, 4 z0 z1) at every direction: a saddle surface, on which the straight line
    # from (1, 0.5) to (-0.5, -1) is a detour (its third output falls from 2 to -0.25 and back)
    def mapped(z, th, td, pd):
        z = np.asarray(z, np.float64)
        return np.tile([z[0], z[1], 4 * z[0] * z[1]], (np.size(th), 1))

    return LatentSpace("toy", None, mapped, lambda y: y, 2)


def test_geodesic_is_shorter_and_moves_at_constant_speed():
    space = toy_space()
    za, zb = np.array([1.0, 0.5]), np.array([-0.5, -1.0])
    Z, info = geodesic_path(space, za, zb, nodes=11)
    assert Z.shape == (11, 2)
    np.testing.assert_allclose(Z[0], za)
    np.testing.assert_allclose(Z[-1], zb)
    assert info["energy"] < 0.8 * info["energy_line"]  # 10.41 -> 7.37 here
    th, td, pd = probe_directions()
    F = np.array([space._mapped(z, th[:1], td[:1], pd[:1])[0] for z in Z])
    steps = np.linalg.norm(np.diff(F, axis=0), axis=1)
    assert steps.max() < 1.1 * steps.min()  # equal steps in the output: t is the output's arc length


def test_path_point_interpolates_nodes_and_refuses_extrapolation():
    Z = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]])
    np.testing.assert_allclose(path_point(Z, 0.0), Z[0])
    np.testing.assert_allclose(path_point(Z, 1.0), Z[2])
    np.testing.assert_allclose(path_point(Z, 0.25), [0.5, 0.0])
    np.testing.assert_allclose(path_point(Z, 0.75), [1.0, 0.5])
    with pytest.raises(BrdfzError):
        path_point(Z, 1.5)


@pytest.mark.parametrize("iterations", [1, 3, 20])
def test_progress_counts_every_iteration_to_the_cap_even_when_the_solver_stops_early(iterations):
    # The CLI's bar runs to ITERATIONS: the solver reports each iteration it ran and, when it
    # converges first (this saddle converges in fewer than 20), the ones it did not need.
    seen = []
    _, info = geodesic_path(toy_space(), np.array([1.0, 0.5]), np.array([-0.5, -1.0]), nodes=5,
                            iterations=iterations, progress=seen.append)
    assert sum(seen) == iterations
    assert seen[:info["iterations"]] == [1] * info["iterations"]
