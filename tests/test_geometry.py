import numpy as np

from brdfz.geometry import cos_terms, dirs_to_rusinkiewicz, rusinkiewicz_to_dirs


def random_hemisphere(rng, n):
    v = rng.normal(size=(n, 3))
    v[:, 2] = np.abs(v[:, 2])
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def test_directions_round_trip(rng):
    wi, wo = random_hemisphere(rng, 2000), random_hemisphere(rng, 2000)
    th, td, pd = dirs_to_rusinkiewicz(wi, wo)
    h = (wi + wo) / np.linalg.norm(wi + wo, axis=1, keepdims=True)
    wi2, wo2 = rusinkiewicz_to_dirs(th, td, pd, np.arctan2(h[:, 1], h[:, 0]))
    assert np.allclose(wi2, wi, atol=1e-9) and np.allclose(wo2, wo, atol=1e-9)


def test_angles_round_trip(rng):
    th, td = rng.uniform(0, np.pi / 2, 1000), rng.uniform(0, np.pi / 2, 1000)
    pd = rng.uniform(0, 2 * np.pi, 1000)
    back = dirs_to_rusinkiewicz(*rusinkiewicz_to_dirs(th, td, pd))
    assert np.allclose(back[0], th, atol=1e-9) and np.allclose(back[1], td, atol=1e-9)
    assert np.allclose(np.cos(back[2] - pd), 1.0, atol=1e-9)


def test_reciprocity_shifts_phi_d_by_pi(rng):
    wi, wo = random_hemisphere(rng, 1000), random_hemisphere(rng, 1000)
    a = dirs_to_rusinkiewicz(wi, wo)
    b = dirs_to_rusinkiewicz(wo, wi)
    assert np.allclose(a[0], b[0], atol=1e-9) and np.allclose(a[1], b[1], atol=1e-9)
    assert np.allclose(np.cos(b[2] - a[2]), -1.0, atol=1e-9)


def test_cos_terms_match_vectors(rng):
    th, td, pd = rng.uniform(0, 1.5, 500), rng.uniform(0, 1.5, 500), rng.uniform(0, 6.2, 500)
    wi, wo = rusinkiewicz_to_dirs(th, td, pd)
    ci, co = cos_terms(th, td, pd)
    assert np.allclose(ci, wi[:, 2]) and np.allclose(co, wo[:, 2])


def test_normal_incidence_mirror():
    wi, wo = rusinkiewicz_to_dirs(0.0, 0.3, 1.0)
    assert np.allclose(wi[..., :2], -wo[..., :2]) and np.isclose(wi[..., 2], wo[..., 2])
