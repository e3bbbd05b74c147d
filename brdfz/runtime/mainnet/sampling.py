"""What mainNets are fitted to: points as (features, mapped values) at uniform random angles over
the MERL grid's (warped) domain above the horizon, of a source's own continuous BRDF there and of an
input's own observations; and an input as a dense MERL table."""

from __future__ import annotations

import numpy as np

from ...brdf import MerlTable, merl_index
from ...geometry import cos_terms
from ...mainnet import mainnet_features, map_values


def uniform_angles(rng: np.random.Generator, n: int):
    """n (theta_h, theta_d, phi_d) uniform in (sqrt-warped theta_h, theta_d, phi_d), as the MERL
    grid's bins are, restricted to above the horizon."""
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
    return mainnet_features(*uniform_angles(rng, n))


def interpolant_points(fn, n: int, seed: int = 0):
    """(x, y): a source's own continuous BRDF ``fn`` at n uniform random angles, mapped.

    Non-finite values (none expected) are dropped."""
    th, td, pd = uniform_angles(np.random.default_rng([seed, 4]), n)
    f = np.asarray(fn(th, td, pd), np.float64).reshape(-1, 3)
    ok = np.all(np.isfinite(f), axis=1)
    return mainnet_features(th[ok], td[ok], pd[ok]), map_values(f[ok])


def observation_arrays(obs):
    """(x, y): the finite observations of ``obs`` (a ``brdfz.brdf.Observations``), mapped."""
    ok = np.all(np.isfinite(obs.rgb), axis=1)
    if not ok.all():
        obs = obs.subset(ok)
    return mainnet_features(obs.theta_h, obs.theta_d, obs.phi_d), map_values(obs.rgb)


def observations_table(obs):
    """A dense MERL table of the input: its own interpolation at the bin centres when it has one
    (an RGL file: what renderers use, defined at grazing angles its samples leave empty), else its
    observations put into their bins (a MERL table's measured entries)."""
    if obs.interpolant is not None:
        # Clipped at the largest measured value per channel: an RGL file's interpolation can reach
        # hundreds of times its largest sample at grazing theta_d, and fitted to such spikes a mainNet
        # overshoots far from them (docs/research.md, "Fitting mainNets to an input").
        top = np.max(obs.rgb, axis=0) if len(obs) else np.full(3, np.inf)

        def fn(th, td, pd):
            return np.minimum(np.asarray(obs.interpolant(th, td, pd), np.float64), top)

        return MerlTable.from_function(fn, name=obs.name, chunk=1 << 17)
    rgb = np.full((90, 90, 180, 3), np.nan)
    i, j, k = merl_index(obs.theta_h, obs.theta_d, obs.phi_d)
    rgb[i, j, k] = obs.rgb
    return MerlTable.from_rgb(rgb, name=obs.name)
