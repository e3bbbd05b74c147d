"""Blends along a geodesic of the latent space: a curved latent path, the alternative to the line.

``brdfz mix`` blends on the straight line (1 - t) z_A + t z_B, as the paper does (its section
7.2). A straight line in the latent space is not a straight path through the materials: the decoder
is nonlinear, and on the benchmark's pairs the line passes through materials darker (or with a
sharper peak) than both ends (README, "Editing and exploring materials"). The usual remedy for
deep generative models is to interpolate along a geodesic of the metric the decoder pulls back onto
the latent space (Arvanitidis, Hansen and Hauberg, "Latent space oddity: on the curvature of deep
generative models", ICLR 2018; Shao, Kumar and Fletcher, "The Riemannian geometry of deep
generative models", CVPR workshops 2018): the shortest latent path as measured in the decoder's
output. It is still a path in the latent space between the two latents, never a blend of tables.

Discretely (Shao et al.'s formulation): ``nodes`` latents z_0 = z_A, ..., z_{n-1} = z_B minimizing
the path energy

    E = (n - 1) sum_k mean |F(z_{k+1}) - F(z_k)|^2

where F(z) is the decoder's raw (mapped: the space it was trained in) output at fixed probe
directions: the valid nodes of an 8 x 8 half-vector quadrature at 9 outgoing angles
(``brdfz.edit.albedo.quadrature``, 396 directions: the directions that make up the albedo). The
minimizer moves at constant speed in that output space, so node k is the blend at t = k / (n - 1);
between nodes the path is piecewise linear. Solved by Levenberg-Marquardt (Gauss-Newton on the
residuals F(z_{k+1}) - F(z_k), forward-difference Jacobians: the ONNX decoder gives no gradients),
starting from the straight line; deterministic. Per-entry decoder corrections blend linearly in t,
as on the line.
"""

from __future__ import annotations

import numpy as np

from ..errors import BrdfzError
from .blend import blend

NODES = 11
ITERATIONS = 20
STEP = 1e-3  # forward-difference step in the latent (latents spread ~0.1-0.4 per dimension)


def probe_directions():
    from .albedo import quadrature

    q = quadrature(n_u=8, n_phi=8)
    ok = q.weight > 0
    return q.theta_h[ok], q.theta_d[ok], q.phi_d[ok]


def _solve(F, za, zb, nodes: int, iterations: int, progress=None):
    """Discrete geodesic of the outputs ``F(k, z)`` (path node k = 0 ... nodes - 1): (Z, info).

    Levenberg-Marquardt on the residuals F(k + 1, z_{k+1}) - F(k, z_k) from the straight line, with
    forward-difference Jacobians; a node's output may depend on its index (the correction of the
    entries blends linearly in t, so node k decodes with the correction at t = k / (nodes - 1)).
    ``progress(n)``, if given, hears of each finished iteration (n = 1) and, when the solver stops
    early, of the unused rest.
    """
    D, m = za.size, nodes - 2
    ts = np.linspace(0.0, 1.0, nodes)[1:-1, None]
    X = (1 - ts) * za + ts * zb
    FA, FB = F(0, za), F(nodes - 1, zb)

    def energy_of(Fs):
        full = [FA, *Fs, FB]
        return (nodes - 1) * sum(float(np.sum((full[k + 1] - full[k]) ** 2)) for k in range(nodes - 1))

    Fs = [F(i + 1, x) for i, x in enumerate(X)]
    e_line = e = energy_of(Fs)
    lam, used = 1e-3, 0
    for used in range(1, iterations + 1):
        J = []
        for i in range(m):
            cols = []
            for d in range(D):
                zp = X[i].copy()
                zp[d] += STEP
                cols.append((F(i + 1, zp) - Fs[i]) / STEP)
            J.append(np.stack(cols, 1))
        full = [FA, *Fs, FB]
        r = [full[k + 1] - full[k] for k in range(nodes - 1)]  # r_k depends on +node k+1, -node k
        H = np.zeros((m * D, m * D))
        g = np.zeros(m * D)
        for i in range(m):  # interior node i is path node i + 1: in r_i (+) and r_{i+1} (-)
            s = slice(i * D, (i + 1) * D)
            JtJ = J[i].T @ J[i]
            H[s, s] = 2 * JtJ
            g[s] = J[i].T @ (r[i] - r[i + 1])
            if i + 1 < m:
                s2 = slice((i + 1) * D, (i + 2) * D)
                H[s, s2] = -J[i].T @ J[i + 1]
                H[s2, s] = H[s, s2].T
        improved = False
        for _ in range(8):
            A = H + lam * np.diag(np.diag(H) + 1e-12)
            step = np.linalg.solve(A, -g).reshape(m, D)
            Xn = X + step
            Fn = [F(i + 1, x) for i, x in enumerate(Xn)]
            en = energy_of(Fn)
            if en < e:
                improved = True
                break
            lam *= 10
        if progress is not None:
            progress(1)
        if not improved:
            break
        done = (e - en) < 1e-5 * e
        X, Fs, e, lam = Xn, Fn, en, max(lam / 10, 1e-7)
        if done:
            break
    if progress is not None and used < iterations:
        progress(iterations - used)
    Z = np.vstack([za, X, zb])
    return Z, {"energy_line": round(e_line, 6), "energy": round(e, 6), "iterations": used}


def geodesic_path(space, za, zb, nodes: int = NODES, iterations: int = ITERATIONS, progress=None):
    """(Z, info): ``nodes`` latents from za to zb (rows) along a discrete geodesic of ``space``'s
    mapped output (the decoder's raw values at ``probe_directions``).

    ``info``: the path energy of the straight line and of the result, and the iterations used.
    """
    za, zb = np.asarray(za, np.float64).ravel(), np.asarray(zb, np.float64).ravel()
    if nodes < 3:
        raise BrdfzError("a geodesic needs at least 3 nodes")
    th, td, pd = probe_directions()
    scale = 1.0 / np.sqrt(th.size * 3)

    def F(k, z):
        return np.asarray(space._mapped(np.asarray(z, np.float32), th, td, pd), np.float64).ravel() * scale

    return _solve(F, za, zb, nodes, iterations, progress)


def check_path_t(t: float) -> float:
    """t as a float, or BrdfzError unless it is in [0, 1] (a curved path does not extrapolate)."""
    t = float(t)
    if not 0.0 <= t <= 1.0:
        raise BrdfzError(f"a geodesic blend needs t in [0, 1], got {t}")
    return t


def path_point(Z, t: float) -> np.ndarray:
    """The latent at parameter t in [0, 1] of a path of equally spaced (in t) nodes ``Z``."""
    t = check_path_t(t)
    n = len(Z) - 1
    k = min(int(np.floor(t * n)), n - 1)
    s = t * n - k
    return ((1 - s) * Z[k] + s * Z[k + 1]).astype(np.float32)


def geodesic_blends(entries, ts, space, nodes: int = NODES):
    """[(z, correction, mean_cos), ...] at each t of ``ts`` along the geodesic between two latent
    entries (the form of ``brdfz.edit.blend.blend``), and the path's info."""
    if len(entries) != 2:
        raise BrdfzError("a geodesic blend takes two inputs")
    Z, info = geodesic_path(space, entries[0].z, entries[1].z, nodes)
    return blends_along(Z, entries, ts), info


def blends_along(Z, entries, ts):
    """[(z, correction, mean_cos), ...] at each t of ``ts`` along path ``Z`` between two latent
    entries: the latent from the path, the corrections and mean-cos form as on the line."""
    out = []
    for t in ts:
        _, corr, mc = blend(entries, [1 - t, t])
        out.append((path_point(Z, t), corr, mc))
    return out
