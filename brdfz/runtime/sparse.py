"""The latent of a BRDF measured at few directions (20 to a few thousand): a MAP fit under the
model's prior.

A full table lets the released encoder average over every bin; a sample list of a few hundred
directions does not (its full-grid mean is a poor estimate: 15-33 dB on four NBRDF tables at
20-1,000 random directions, where this fit gives 30-58 dB), and the render-space refinement of
``brdfz.runtime.refine`` compares renders only at the bins the input has, which sparse samples
leave almost empty (measured: 31.4 dB with refinement against 36.8 without at 1,000 samples).
So a sparse input gets its own latent fit:

    E(u) = 0.5 * sum_i |T(f(x_i; z(u))) - T(f_i)|^2 / sigma^2  +  0.5 * |u|^2,    z(u) = m + L u

- the prior N(m, L L^T) is the distribution of the model's training latents (mean and full
  covariance of the 151 released latents, ``sparse.json`` beside the model; without one, the
  model's per-dimension ``latent_stats``). With 20 samples it is what keeps the unmeasured part
  of the BRDF plausible: the fit stays a material of the training distribution;
- T(f) = log(EPS + f) compares the decoded f_r with the measured one relatively, down to EPS
  (1/sr): a render error is dominated by the bright part of a BRDF, which the model's own value
  mapping (four log1p) compresses a hundredfold;
- the decoded value is compared as it is (the MERL form) and divided by the mean cosine (the
  form the released model learned EPFL materials in); the form of lower energy is kept and
  recorded in the entry (``correction`` kind 2), as for an RGL file;
- the energy has many local minima (the decoder is a deep ReLU network): starts are the prior
  mean, the encoder's own latent for the samples and a fixed quasi-random (Halton) set of prior
  draws; the best few after a screening on up to SCREEN_POINTS samples are refined by
  Levenberg-Marquardt (``refine.lm``) and the lowest energy wins. Deterministic: no random draw.

The latent+ correction and the render refinement are left out for such inputs: their CHECK renders
see only the sampled bins.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from functools import lru_cache
from statistics import NormalDist

import numpy as np

from ..errors import ModelError

# An input without its own interpolation and with at most this many observations is sparse: the
# encoder's full-grid mean and the CHECK renders need a table's worth of bins (docs/samples.md).
SPARSE_MAX_OBSERVATIONS = 4096
EPS = 0.01  # 1/sr: T(f) = log(EPS + f)
SIGMA = 0.1  # one standard deviation of a sample's T error (about 10% relative)
N_STARTS = 512  # quasi-random prior draws screened
SCREEN_POINTS = 128  # samples the starts are screened on
SCREEN_TOP = 16  # starts per form fitted on the screening samples (SCREEN_ITERATIONS each)
SCREEN_ITERATIONS = 8
FIT_POINTS = 1024  # samples the first Levenberg-Marquardt rounds use
FINAL_POINTS = 2048  # samples the final rounds use (spread evenly over the list; all when fewer)
TOP = 8  # starts refined briefly (FIRST_ITERATIONS each)
FIRST_ITERATIONS = 6
FINAL = 3  # of those, refined to convergence (FINAL_ITERATIONS)
FINAL_ITERATIONS = 25
STEP = 1e-3  # finite-difference step in whitened latent units

SPARSE_FILE = "sparse.json"


def is_sparse(obs) -> bool:
    """Whether ``obs`` is a sparse sample list (no interpolation of its own, few observations)."""
    return obs.interpolant is None and 0 < len(obs) <= SPARSE_MAX_OBSERVATIONS


@dataclass(frozen=True)
class LatentPrior:
    mean: np.ndarray  # (d,)
    chol: np.ndarray  # (d, d) lower triangular: covariance = chol @ chol.T
    source: str

    def z(self, u) -> np.ndarray:
        return self.mean + self.chol @ np.asarray(u, np.float64)

    def u(self, z) -> np.ndarray:
        return np.linalg.solve(self.chol, np.asarray(z, np.float64) - self.mean)


def sparse_data(runtime) -> dict:
    """The model folder's ``sparse.json`` (prior, plan), or {} when it has none or it was made
    for another decoder."""
    return _sparse_data(runtime.folder, runtime.sha256.hex())


@lru_cache(maxsize=4)
def _sparse_data(folder: str, sha: str) -> dict:
    path = os.path.join(folder, SPARSE_FILE)
    if not os.path.isfile(path):
        return {}
    try:
        with open(path) as f:
            data = json.load(f)
    except (OSError, ValueError) as e:
        raise ModelError(f"cannot read {SPARSE_FILE}: {e}", folder) from None
    if data.get("decoder_sha256") != sha:
        return {}
    return data


def latent_prior(runtime) -> LatentPrior:
    data = sparse_data(runtime).get("prior")
    if data:
        mean = np.asarray(data["mean"], np.float64)
        cov = np.asarray(data["covariance"], np.float64)
        return LatentPrior(mean, np.linalg.cholesky(cov), data.get("source", SPARSE_FILE))
    st = runtime.manifest.get("latent_stats")
    if st:
        return LatentPrior(np.asarray(st["mean"], np.float64), np.diag(np.asarray(st["std"], np.float64)),
                           "model.json latent_stats (diagonal)")
    d = runtime.latent_dim
    return LatentPrior(np.zeros(d), np.eye(d), "standard normal (the model records no latent statistics)")


def value_transform(f) -> np.ndarray:
    return np.log(EPS + np.clip(np.asarray(f, np.float64), 0, None))


PRIMES = (2, 3, 5, 7, 11, 13, 17, 19, 23, 29, 31, 37, 41, 43, 47, 53)


def halton(n: int, d: int) -> np.ndarray:
    """(n, d) points of the Halton sequence in [0, 1)^d (bases 2, 3, 5, ...; from index 1)."""
    if d > len(PRIMES):
        raise ModelError(f"the Halton sequence here has up to {len(PRIMES)} dimensions")
    out = np.empty((n, d))
    for j, p in enumerate(PRIMES[:d]):
        for i in range(n):
            f, r, k = 1.0, 0.0, i + 1
            while k:
                f /= p
                r += f * (k % p)
                k //= p
            out[i, j] = r
    return out


@lru_cache(maxsize=2)
def halton_normal(n: int, d: int) -> np.ndarray:
    """(n, d) standard normal quasi-random points: the Halton sequence through the normal inverse CDF."""
    nd = NormalDist()
    out = np.vectorize(nd.inv_cdf)(halton(n, d))
    out.setflags(write=False)
    return out


def _spread(n: int, k: int) -> np.ndarray:
    """k indices spread evenly over range(n) (all of them when n <= k)."""
    if n <= k:
        return np.arange(n)
    return np.unique(np.linspace(0, n - 1, k).round().astype(np.int64))


@dataclass
class SparseFit:
    z: np.ndarray
    mean_cos: bool  # the latent decodes f_r times the mean cosine (the model's EPFL form)
    energy: float
    rmse: float  # RMS of T(decoded) - T(measured) over the samples and channels
    start: str
    prior: str
    method: str = "map"


def fit_sparse_latent(runtime, obs, mu=None, prior: LatentPrior | None = None, seconds: dict | None = None) -> SparseFit:
    """The MAP latent of sparse observations (see the module docstring). ``mu``: the encoder's
    latent for them, one more start (computed when left out). ``seconds["sparse_fit"]``: its time.

    A model that learned EPFL materials as f_r times the mean cosine (``rgl_input: mean-cos``, the
    released one) has two forms in which a latent can stand for measured f_r: its decoded value
    as it is (the MERL form) or divided by the mean cosine (the EPFL form). Both are fitted to the
    same measured f_r under the same prior, and the form of lower energy is kept: on RGL
    materials the EPFL form fits 20 samples with a 27-90x lower energy and renders 17-20 dB
    closer; a MERL material keeps the MERL form."""
    import time

    from .refine import lm

    t0 = time.perf_counter()
    prior = prior or latent_prior(runtime)
    th, td, pd = obs.theta_h, obs.theta_d, obs.phi_d
    f = np.clip(np.asarray(obs.rgb, np.float64), 0, None)
    forms = [False, True] if runtime.conventions.rgl_input == "mean-cos" else [False]
    if runtime.uses_mean_cos(obs):
        forms = [True, False]  # an RGL file's samples: its own form first (ties keep it)
    from ..geometry import cos_terms

    ci, co = cos_terms(th, td, pd)
    mc = np.clip(0.5 * (ci + co), 1e-3, None)[:, None]
    x = runtime.features(th, td, pd)
    target = value_transform(f)
    unmap = runtime.conventions.unmap_values
    n = x.shape[0]
    d = prior.mean.size

    def residual_at(idx, mean_cos):
        xs, ts = x[idx], target[idx]
        dv = mc[idx] if mean_cos else 1.0

        def fn(u):
            y = runtime.decode_mapped(xs, prior.z(u).astype(np.float32))
            with np.errstate(over="ignore"):
                r = value_transform(unmap(y) / dv) - ts
            return np.where(np.isfinite(r), r, 1e3)
        return fn

    def energy_of(r, u, scale=1.0):
        return 0.5 * float(np.sum(r * r)) * scale / SIGMA ** 2 + 0.5 * float(u @ u)

    if mu is None:
        mu, _ = runtime.encode(obs)
    starts = {"prior-mean": np.zeros(d), "encoder": prior.u(mu)}
    if True in forms:  # the encoder fed the samples in the EPFL form, as it learned RGL files
        mu_mc, _ = runtime.encode_points(x, runtime.conventions.map_values(f * mc))
        starts["encoder-mean-cos"] = prior.u(mu_mc)
    for i, u in enumerate(halton_normal(N_STARTS, d)):
        starts[f"halton-{i}"] = u
    # (form, start) pairs, screened on up to SCREEN_POINTS samples
    pairs = [(form, k) for form in forms for k in starts]
    sel = _spread(n, SCREEN_POINTS)
    screen = {form: residual_at(sel, form) for form in forms}
    scale = n / sel.size
    energies = [energy_of(screen[form](starts[k]), starts[k], scale) for form, k in pairs]
    fit_idx = _spread(n, FIT_POINTS)
    first = {form: residual_at(fit_idx, form) for form in forms}
    # Continuation: the best starts of each form are first fitted to the screening samples alone,
    # whose energy is smoother than that of hundreds of samples; a start in the right basin on all
    # samples is often not among the best unfitted ones (measured on the development tables).
    sigma_screen = SIGMA * np.sqrt(sel.size / n)
    ranked = np.argsort(np.asarray(energies), kind="stable")
    screened = []
    for form in forms:
        mine = [int(i) for i in ranked if pairs[i][0] == form][:SCREEN_TOP]
        for i in mine:
            u, _ = lm(screen[form], starts[pairs[i][1]], np.zeros(d), np.ones(d), sigma_screen,
                      SCREEN_ITERATIONS, STEP)
            screened.append((energy_of(first[form](u), u, n / fit_idx.size), i, u))
    screened.sort(key=lambda s: (s[0], s[1]))
    # The fit subset stands for all n samples: its likelihood term is scaled up to theirs.
    sigma_first = SIGMA * np.sqrt(fit_idx.size / n)
    stage = []
    for _, i, u0 in screened[:TOP]:
        form, k = pairs[i]
        u, _ = lm(first[form], u0, np.zeros(d), np.ones(d), sigma_first, FIRST_ITERATIONS, STEP)
        stage.append((energy_of(first[form](u), u, n / fit_idx.size), int(i), u))
    stage.sort(key=lambda s: (s[0], s[1]))
    final_idx = _spread(n, FINAL_POINTS)
    full = {form: residual_at(final_idx, form) for form in forms}
    sigma_final = SIGMA * np.sqrt(final_idx.size / n)
    best = None
    for _, i, u0 in stage[:FINAL]:
        form, k = pairs[i]
        u, _ = lm(full[form], u0, np.zeros(d), np.ones(d), sigma_final, FINAL_ITERATIONS, STEP)
        e = energy_of(full[form](u), u, n / final_idx.size)
        if best is None or e < best[0]:
            best = (e, form, k, u)
    energy, form, start, u = best
    r = full[form](u)
    z = prior.z(u).astype(np.float32)
    if seconds is not None:
        seconds["sparse_fit"] = time.perf_counter() - t0
    return SparseFit(z, form, float(energy), float(np.sqrt(np.mean(r * r))), start, prior.source)
