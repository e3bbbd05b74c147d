"""Latent refinement and latent+ corrections: Levenberg-Marquardt on what a rendering shows.

The encoder's mean is an amortized guess; per material, brdfz looks for the maximum a posteriori
    E(z) = 0.5 * |r(z)|^2 / sigma_err^2  +  0.5 * sum_k (z_k - mu_k)^2 / var_k
with the encoder's posterior as prior, by Levenberg-Marquardt with forward-difference Jacobians
(the decoder is piecewise linear in z, so a small step gives the local slope). ONNX Runtime and
numpy only. Two residuals r:
  - ``render`` (latent mode): the image errors of small sphere renders under brdfz's generated
    FIT environments (``brdfz.runtime.guard``), relative to each reference image's peak: the
    quantity a rendering PSNR measures, under lighting that is neither one of the bench's nor
    only sharp or only broad. Only the few thousand bins those spheres read are decoded.
  - ``mapped`` (mainnet mode's starting latent): the plain mapped-domain error the decoder was
    trained on, on a random subset of the observations (the mainNet then fine-tunes on it).
A fit in table space is not a better rendering (``brdfz.runtime.guard``). The encoder then
keeps a refined latent only if it renders better under the CHECK environments.

A *latent+ correction* v (6 values, spec correction kind 1) adjusts the decoded values per channel
c: the mapped value y_c gets an offset v[3+c] and the resulting f_r a gain exp(v[c]). It is
fitted to the same FIT renders with the latent held fixed: no decoder call at all.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

OBJECTIVES = ("render", "mapped")
CORRECTION_KIND = 1
CORRECTION_SIZE = 6
# Prior widths of a correction: a gain of e^0.5 and an offset of 0.3 mapped units are large.
CORRECTION_PRIOR_SD = np.array([0.5, 0.5, 0.5, 0.3, 0.3, 0.3])


@dataclass
class RefineSettings:
    iterations: int = 4
    points: int = 2048  # observations per residual evaluation (mapped objective)
    sigma_err: float = 0.2  # mapped objective; the render objective's residual is relative to the peak
    render_sigma: float = 0.01  # render objective: 1% of the peak is one standard deviation (40 dB)
    # The released encoder's posterior is very narrow (sd ~0.01 against a spread of 0.1-0.45 between
    # materials): as a prior it would pin z. The render fit uses a trust region of this fraction of
    # the spread between materials instead (the posterior when the model records no spread).
    prior_spread: float = 0.2
    step: float = 1e-3  # finite-difference step in latent units
    seed: int = 0
    objective: str = "render"  # one of OBJECTIVES


class PointDecoder:
    """The model's f_r at a fixed set of Rusinkiewicz angles, for any latent (and correction)."""

    def __init__(self, runtime, theta_h, theta_d, phi_d, mean_cos_input: bool = False):
        self.runtime = runtime
        self.x = runtime.features(theta_h, theta_d, phi_d)
        self.div = 1.0
        if mean_cos_input:
            from ..geometry import mean_cos

            self.div = mean_cos(theta_h, theta_d, phi_d)[:, None]

    def mapped(self, z) -> np.ndarray:
        return self.runtime.decode_mapped(self.x, np.asarray(z, np.float32)).astype(np.float64)

    def fr(self, y: np.ndarray, correction=None) -> np.ndarray:
        if correction is not None:
            y = apply_correction_mapped(y, correction)
        with np.errstate(over="ignore", invalid="ignore"):
            f = self.runtime.conventions.unmap_values(y) / self.div
            if correction is not None:
                f = apply_correction_fr(f, correction)
        return f


def lm(residual_fn, x0, prior_mu, prior_var, sigma: float, iterations: int, step: float):
    """Levenberg-Marquardt on 0.5 |r(x)|^2 / sigma^2 + 0.5 |x - mu|^2 / var; returns (x, energies)."""
    d = x0.size
    prior_mu = np.asarray(prior_mu, np.float64)
    prior_var = np.asarray(prior_var, np.float64)
    s2 = sigma * sigma

    def energy(x, r):
        return 0.5 * np.sum(r * r) / s2 + 0.5 * np.sum((x - prior_mu) ** 2 / prior_var)

    x = np.asarray(x0, np.float64).copy()
    r = residual_fn(x)
    e = energy(x, r)
    history = [e]
    lam = 1e-3
    for _ in range(iterations):
        J = np.empty((r.size, d))
        for k in range(d):
            dx = np.zeros(d)
            dx[k] = step
            J[:, k] = ((residual_fn(x + dx) - r) / step).ravel()
        A = (J.T @ J) / s2 + np.diag(1.0 / prior_var)
        g = (J.T @ r.ravel()) / s2 + (x - prior_mu) / prior_var
        improved = False
        for _try in range(6):
            delta = np.linalg.solve(A + lam * np.diag(np.diag(A)), -g)
            x_new = x + delta
            r_new = residual_fn(x_new)
            e_new = energy(x_new, r_new)
            if e_new < e:
                x, r, e = x_new, r_new, e_new
                lam = max(lam / 3, 1e-7)
                improved = True
                history.append(e)
                break
            lam *= 10
        if not improved or history[-2] - history[-1] < 1e-6 * history[-1]:
            break
    return x, history


def refine_render(renders, decoder: PointDecoder, mu, logvar, settings: RefineSettings = RefineSettings()):
    """z minimizing the FIT render error (``renders``: a GenericRenders at ``decoder``'s angles)."""

    def residual(z):
        return renders.residual(decoder.fr(decoder.mapped(z)))

    var = np.exp(np.asarray(logvar, np.float64))
    spread = decoder.runtime.latent_spread
    if spread is not None:
        var = np.maximum(var, (settings.prior_spread * spread) ** 2)
    z, hist = lm(residual, mu, mu, var, settings.render_sigma, settings.iterations, settings.step)
    return z.astype(np.float32), hist


def refine_mapped(runtime, x: np.ndarray, y: np.ndarray, mu, logvar, settings: RefineSettings = RefineSettings()):
    """z minimizing the mapped-domain error on a random subset of (x, y) (model features/values)."""
    n = x.shape[0]
    rng = np.random.default_rng(settings.seed)
    idx = np.sort(rng.choice(n, size=min(settings.points, n), replace=False))
    xs, ys = x[idx], y[idx].astype(np.float64)
    # The NP likelihood 0.5 |r|^2 / sigma_err over all n observations, estimated from the subset.
    sigma = np.sqrt(settings.sigma_err * idx.size / n)

    def residual(z):
        return runtime.decode_mapped(xs, np.asarray(z, np.float32)).astype(np.float64) - ys

    z, hist = lm(residual, mu, mu, np.exp(np.asarray(logvar, np.float64)), sigma, settings.iterations, settings.step)
    return z.astype(np.float32), hist


def fit_correction(renders, decoder: PointDecoder, y_at_bins: np.ndarray, settings: RefineSettings = RefineSettings(),
                   iterations: int = 8) -> tuple[np.ndarray, list]:
    """The latent+ correction minimizing the FIT render error for fixed decoded values (float16-rounded)."""

    def residual(v):
        return renders.residual(decoder.fr(y_at_bins, v))

    v, hist = lm(residual, np.zeros(CORRECTION_SIZE), np.zeros(CORRECTION_SIZE), CORRECTION_PRIOR_SD ** 2,
                 settings.render_sigma, iterations, 1e-4)
    # What is stored is float16: round first, so the stored correction is the one judged.
    return v.astype(np.float16).astype(np.float32), hist


def apply_correction_mapped(y: np.ndarray, correction) -> np.ndarray:
    return y + np.asarray(correction, np.float64)[3:]


def apply_correction_fr(f: np.ndarray, correction) -> np.ndarray:
    return f * np.exp(np.asarray(correction, np.float64)[:3])
