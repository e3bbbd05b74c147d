"""Random angles and feature points for mainNet fitting: uniform over the MERL grid's (warped)
domain above the horizon, and a source's own continuous BRDF sampled there."""

from __future__ import annotations

import numpy as np


def uniform_angles(rng: np.random.Generator, n: int):
    """n (theta_h, theta_d, phi_d) uniform in (sqrt-warped theta_h, theta_d, phi_d), as the MERL
    grid's bins are, restricted to above the horizon."""
    from ...geometry import cos_terms

    out, have = [], 0
    while have < n:
        u = rng.random((2 * (n - have) + 16, 3))
        th, td, pd = u[:, 0] ** 2 * (np.pi / 2), u[:, 1] * (np.pi / 2), u[:, 2] * np.pi
        ci, co = cos_terms(th, td, pd)
        ok = (ci > 0) & (co > 0)
        out.append(np.stack([th[ok], td[ok], pd[ok]]))
        have += out[-1].shape[1]
    a = np.concatenate(out, axis=1)[:, :n]
    return a[0], a[1], a[2]


def uniform_features(rng: np.random.Generator, n: int) -> np.ndarray:
    """Features at :func:`uniform_angles`."""
    from ...features import angle_features

    return angle_features(*uniform_angles(rng, n))


def interpolant_points(fn, n: int, seed: int = 0):
    """(x, y): a source's own continuous BRDF ``fn`` at n uniform random angles, mapped.

    Non-finite values (none expected) are dropped."""
    from ...features import angle_features, map_values

    th, td, pd = uniform_angles(np.random.default_rng([seed, 4]), n)
    f = np.asarray(fn(th, td, pd), np.float64).reshape(-1, 3)
    ok = np.all(np.isfinite(f), axis=1)
    return angle_features(th[ok], td[ok], pd[ok]), map_values(f[ok])

