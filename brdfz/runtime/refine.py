"""Latent refinement: Levenberg-Marquardt on the decoder's error over the input's observations.

The encoder's mean is an amortized guess; the latent that best explains *this* material's data is
the maximum a posteriori z of
    E(z) = 0.5 * sum_i w_i ||g(x_i, z) - y_i||^2 / sigma_err  +  0.5 * sum_k (z_k - mu_k)^2 / var_k
(the NP's Gaussian likelihood with Sigma_err = sigma_err I, and the encoder's posterior as prior).
The residual is fitted on a fixed random subset of observations (scaled up to the full count) and
the Jacobian dg/dz comes from forward differences: the decoder is piecewise linear in z (ReLU), so
a small step gives the exact local slope. Only ONNX Runtime and numpy are needed.

Weights w_i (normalized to mean 1, so sigma_err keeps its meaning): ``"render"`` (the default)
is ``brdfz.features.render_weight``, floor + cos theta_i cos theta_o, what a rendering sees of
each entry; ``"uniform"`` is the plain mapped-domain error the decoder was trained on. A 7-D
latent cannot fit every entry, so the weighting decides which errors it gives up. Measured with
the shipped model (``python benchmarks/refine_weighting.py --held-out --rgl``, results in
``benchmarks/results/2026-12-15-refine-weighting.md``), render weighting raised the rendering PSNR
of the refined latent over uniform weighting by 1.9 / 1.6 / 1.4 dB (default / Grace / Uffizi) on
the 18 held-out tables and by 0.4 / 0.2 / 0.4 dB on the 19 RGL files.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..features import render_weight

WEIGHTINGS = ("render", "uniform")


@dataclass
class RefineSettings:
    iterations: int = 8
    points: int = 4096  # observations used per residual evaluation
    sigma_err: float = 0.2
    step: float = 1e-3  # finite-difference step in latent units
    seed: int = 0
    weighting: str = "render"  # one of WEIGHTINGS


def refine_latent(decode, x: np.ndarray, y: np.ndarray, mu: np.ndarray, logvar: np.ndarray,
                  settings: RefineSettings = RefineSettings()):
    """``decode(x, z) -> y_hat``; returns (z, history of E per accepted iteration)."""
    if settings.weighting not in WEIGHTINGS:
        raise ValueError(f"unknown refinement weighting {settings.weighting!r} (one of {', '.join(WEIGHTINGS)})")
    n = x.shape[0]
    rng = np.random.default_rng(settings.seed)
    idx = np.sort(rng.choice(n, size=min(settings.points, n), replace=False))
    xs, ys = x[idx], y[idx].astype(np.float64)
    sqrt_w = np.ones((idx.size, 1))
    if settings.weighting == "render":
        w = render_weight(xs).astype(np.float64)
        sqrt_w = np.sqrt(w / w.mean())[:, None]
    scale = n / idx.size  # the subset stands for all observations
    var = np.exp(np.asarray(logvar, np.float64))
    mu = np.asarray(mu, np.float64)
    d = mu.size

    def energy(z, r):
        return 0.5 * scale * np.sum(r * r) / settings.sigma_err + 0.5 * np.sum((z - mu) ** 2 / var)

    def residual(z):
        return sqrt_w * (decode(xs, z.astype(np.float32)).astype(np.float64) - ys)

    z = mu.copy()
    r = residual(z)
    e = energy(z, r)
    history = [e]
    lam = 1e-3
    for _ in range(settings.iterations):
        J = np.empty((r.size, d))
        for k in range(d):
            dz = np.zeros(d)
            dz[k] = settings.step
            J[:, k] = ((residual(z + dz) - r) / settings.step).ravel()
        A = scale / settings.sigma_err * (J.T @ J) + np.diag(1.0 / var)
        g = scale / settings.sigma_err * (J.T @ r.ravel()) + (z - mu) / var
        improved = False
        for _try in range(6):
            delta = np.linalg.solve(A + lam * np.diag(np.diag(A)), -g)
            z_new = z + delta
            r_new = residual(z_new)
            e_new = energy(z_new, r_new)
            if e_new < e:
                z, r, e = z_new, r_new, e_new
                lam = max(lam / 3, 1e-7)
                improved = True
                history.append(e)
                break
            lam *= 10
        if not improved or history[-2] - history[-1] < 1e-6 * history[-1]:
            break
    return z.astype(np.float32), history
