"""Where to measure: ``brdfz plan N``, the N direction pairs from which the sparse encoder
(``brdfz.runtime.sparse``) reconstructs a BRDF best.

A plan is a learned core and a space-filling tail, shipped beside the model (``sparse.json``) so
that ``brdfz plan`` needs no data and always prints the same directions; plans are nested (the
first N rows of the 1,000-row plan are the N-row plan):

- the core, its first CORE rows: a Bayesian I-optimal design learned from the model's training
  latents (the 151 released ones). The encoder fits u (the whitened latent, prior N(0, I)) to
  T(f) = log(EPS + f) of the samples with noise SIGMA; linearized at a material's latent, samples
  S leave it the posterior covariance
      Sigma_m(S) = (I + sum_{s in S} J_m(s)^T J_m(s) / SIGMA^2)^-1,   J_m(s) = dT(f(s; z(u)))/du,
  and the expected render error of the fit is tr(M_m Sigma_m) with M_m = G_m^T G_m, G_m the
  Jacobian of small sphere renders under brdfz's own generated environments (``runtime.guard``,
  never a bench environment) relative to their peaks. The core minimizes the mean over the
  training materials of log tr(M_m Sigma_m(S)), greedily, one direction at a time, among
  CANDIDATES with both polar angles at most CORE_MAX_THETA_DEG. (Nielsen et al. 2015 choose MERL
  bins by the conditioning of their PCA basis restricted to them: the same idea for a linear
  model, without the render weighting.) Designs that trusted the model up to 80 degrees picked
  mostly grazing directions, where neither the model nor a measurement is reliable, and lost to
  random directions on real tables (docs/samples.md);
- the tail: directions spread evenly (a Halton sequence) over both hemispheres up to
  MAX_THETA_DEG, uniform in solid angle. Beyond a few tens of samples what limits the fit is the
  model's own error on the material, not the latent's uncertainty, and a least-squares fit
  follows the error where the samples are: spreading them as renders see directions keeps that
  error where it costs least (a model-robust design, as Box & Draper's for bias).

Rows are written with phi_i = 0 (the BRDFs are isotropic: only phi_o - phi_i matters).
"""

from __future__ import annotations

import heapq
import time

import numpy as np

from .errors import BrdfzError, ModelError
from .geometry import cos_terms, rusinkiewicz_to_dirs

MAX_THETA_DEG = 80.0  # the tail (and random baselines): polar angles up to this
CORE_MAX_THETA_DEG = 60.0  # the learned core
CORE = 20  # rows of the learned core
SEPARATION_DEG = 5.0  # the core's direction pairs are at least this far apart
PLAN_MAX = 1000  # rows shipped (any N up to this is a prefix)
ANGLE_COLUMNS = ("theta_i", "phi_i", "theta_o", "phi_o")
VECTOR_COLUMNS = ("wi_x", "wi_y", "wi_z", "wo_x", "wo_y", "wo_z")
DECIMALS = 4  # degrees in the shipped plan (and 1e-6 for unit-vector components)
JACOBIAN_STEP = 1e-2  # whitened latent units


def candidate_angles(max_theta_deg: float = MAX_THETA_DEG):
    """(theta_h, theta_d, phi_d) of the candidate grid: 30 theta_h on MERL's square-root spacing
    (dense at the highlight), 30 theta_d and 18 phi_d in [0, pi) at cell centres, both polar
    angles at most ``max_theta_deg``."""
    i, j, k = np.meshgrid(np.arange(30), np.arange(30), np.arange(18), indexing="ij")
    th = ((i + 0.5) / 30) ** 2 * (np.pi / 2)
    td = (j + 0.5) / 30 * (np.pi / 2)
    pd = (k + 0.5) / 18 * np.pi
    ci, co = cos_terms(th, td, pd)
    cmin = np.cos(np.radians(max_theta_deg))
    keep = (ci >= cmin) & (co >= cmin)
    return th[keep], td[keep], pd[keep]


def tail_rows(n: int) -> np.ndarray:
    """(n, 4) degree rows spread evenly over both hemispheres up to MAX_THETA_DEG: the Halton
    sequence (bases 2, 3, 5) as cos theta_i, cos theta_o (uniform in solid angle) and phi_o."""
    from .runtime.sparse import halton

    h = halton(n, 3)
    cmin = np.cos(np.radians(MAX_THETA_DEG))
    rows = np.stack([np.degrees(np.arccos(1 - h[:, 0] * (1 - cmin))), np.zeros(n),
                     np.degrees(np.arccos(1 - h[:, 1] * (1 - cmin))), 360.0 * h[:, 2]], axis=1)
    return np.round(rows, DECIMALS) + 0.0


def angles_to_rows(theta_h, theta_d, phi_d) -> np.ndarray:
    """(N, 4) theta_i, phi_i, theta_o, phi_o in degrees (phi_i = 0, phi_o in [0, 360)), rounded."""
    wi, wo = rusinkiewicz_to_dirs(theta_h, theta_d, phi_d)
    phi_i = np.arctan2(wi[:, 1], wi[:, 0])
    phi_o = np.mod(np.arctan2(wo[:, 1], wo[:, 0]) - phi_i, 2 * np.pi)
    rows = np.degrees(np.stack([np.arccos(np.clip(wi[:, 2], -1, 1)), np.zeros_like(phi_i),
                                np.arccos(np.clip(wo[:, 2], -1, 1)), phi_o], axis=1))
    rows = np.round(rows, DECIMALS)
    rows[:, 3] = np.where(rows[:, 3] >= 360.0, rows[:, 3] - 360.0, rows[:, 3])
    return rows + 0.0  # no negative zeros


def rows_to_vectors(rows: np.ndarray) -> np.ndarray:
    """(N, 4) degree rows -> (N, 6) wi_x, wi_y, wi_z, wo_x, wo_y, wo_z."""
    from .formats.samples import angles_to_vectors

    wi, wo = angles_to_vectors(*np.radians(np.asarray(rows, np.float64)).T)
    return np.concatenate([wi, wo], axis=1)


# -- learning ------------------------------------------------------------------------------------

def latent_jacobians(runtime, latents, prior, theta_h, theta_d, phi_d, log=None) -> np.ndarray:
    """(M, C, 3, d) float32: dT(f)/du at every candidate for every latent (forward differences)."""
    from .runtime.sparse import value_transform

    x = runtime.features(theta_h, theta_d, phi_d)
    unmap = runtime.conventions.unmap_values
    d = prior.mean.size
    out = np.empty((len(latents), x.shape[0], 3, d), np.float32)

    def t_of(z):
        with np.errstate(over="ignore"):
            return value_transform(unmap(runtime.decode_mapped(x, np.asarray(z, np.float32))))

    t0 = time.perf_counter()
    for m, z in enumerate(latents):
        u = prior.u(z)
        base = t_of(prior.z(u))
        for k in range(d):
            du = np.zeros(d)
            du[k] = JACOBIAN_STEP
            out[m, :, :, k] = (t_of(prior.z(u + du)) - base) / JACOBIAN_STEP
        if log:
            log(f"jacobians {m + 1}/{len(latents)} ({time.perf_counter() - t0:.0f} s)")
    return out


def render_metrics(runtime, latents, prior, log=None) -> np.ndarray:
    """(M, d, d): G^T G of each latent, G = d(render errors)/du of small spheres under brdfz's own
    generated environments (``runtime.guard``'s FIT and CHECK sets, never a bench environment),
    each image relative to its peak as a rendering PSNR counts it."""
    from .runtime.guard import CHECK, FIT, _spheres, bin_angles

    sets = [_spheres(FIT), _spheres(CHECK)]
    d = prior.mean.size
    out = np.zeros((len(latents), d, d))
    unmap = runtime.conventions.unmap_values
    t0 = time.perf_counter()
    for spheres, bins, pos in sets:
        x = runtime.features(*bin_angles(bins))

        def images(z):
            with np.errstate(over="ignore"):
                f = unmap(runtime.decode_mapped(x, np.asarray(z, np.float32)))
            f = np.where(np.isfinite(f), f, 0.0)
            ims = []
            for s, p in zip(spheres, pos):
                img = np.zeros((s.n_pixels, 3))
                if s._starts.size:
                    img[s._lit_pixels] = np.add.reduceat(f[p] * s.coef, s._starts, axis=0)
                ims.append(img)
            return ims

        n_img = sum(len(sp) for sp, _, _ in sets)
        for m, z in enumerate(latents):
            u = prior.u(z)
            base = images(prior.z(u))
            scale = [1.0 / (max(float(im.max()), 1e-12) * np.sqrt(im.size * n_img)) for im in base]
            g = np.empty((sum(im.size for im in base), d))
            for k in range(d):
                du = np.zeros(d)
                du[k] = JACOBIAN_STEP
                ims = images(prior.z(u + du))
                g[:, k] = np.concatenate([(a - b).ravel() * sc for a, b, sc in zip(ims, base, scale)]) / JACOBIAN_STEP
            out[m] += g.T @ g
            if log and (m + 1) % 25 == 0:
                log(f"render metrics {m + 1}/{len(latents)} ({time.perf_counter() - t0:.0f} s)")
    return out


def _gains(jac: np.ndarray, ainv: np.ndarray, metric: np.ndarray, trace: np.ndarray, idx: np.ndarray,
           sigma: float) -> np.ndarray:
    """Decrease of mean_m log tr(M_m Sigma_m) when candidate c (of ``idx``) joins the plan, with
    Sigma_m = A_m^-1 and the rank-3 update of one sample's J (Woodbury)."""
    j = jac[:, idx].astype(np.float64)  # (M, B, 3, d)
    b = np.einsum("mbcd,mde->mbce", j, ainv)  # J Sigma
    s = np.einsum("mbce,mbfe->mbcf", b, j) + sigma ** 2 * np.eye(3)
    t = np.einsum("mbcd,mde,mbfe->mbcf", b, metric, b)  # J Sigma M Sigma J^T
    delta = np.einsum("mbcc->mb", np.linalg.solve(s, t))
    new = np.clip(trace[:, None] - delta, 1e-300, None)
    return (np.log(trace)[:, None] - np.log(new)).mean(axis=0)


def too_close(theta_h, theta_d, phi_d, c: int, radius_deg: float) -> np.ndarray:
    """Candidates whose direction pair is within ``radius_deg`` of candidate c's, up to a rotation
    about the normal and swapping the two directions (the same measurement of an isotropic,
    reciprocal BRDF): compared by theta_i, theta_o and the azimuth between them."""
    wi, wo = rusinkiewicz_to_dirs(theta_h, theta_d, phi_d)
    ti, to = np.arccos(np.clip(wi[:, 2], -1, 1)), np.arccos(np.clip(wo[:, 2], -1, 1))
    dphi = np.arctan2(wi[:, 1], wi[:, 0]) - np.arctan2(wo[:, 1], wo[:, 0])

    def dist(a_i, a_o, a_phi, b_i, b_o, b_phi):
        # chordal distance of the two pairs with phi_i = 0: |wi - wi'|^2 + |wo - wo'|^2
        ca = np.stack([np.sin(a_i), 0 * a_i, np.cos(a_i), np.sin(a_o) * np.cos(a_phi), np.sin(a_o) * np.sin(a_phi),
                       np.cos(a_o)], -1)
        cb = np.stack([np.sin(b_i), 0 * b_i, np.cos(b_i), np.sin(b_o) * np.cos(b_phi), np.sin(b_o) * np.sin(b_phi),
                       np.cos(b_o)], -1)
        return np.sqrt(np.sum((ca - cb) ** 2, axis=-1))

    r = 2 * np.sin(np.radians(radius_deg) / 2)
    d = np.minimum.reduce([dist(ti, to, s * dphi, ti[c], to[c], dphi[c]) for s in (1, -1)]
                          + [dist(to, ti, s * dphi, ti[c], to[c], dphi[c]) for s in (1, -1)])
    return d < r


def greedy_design(jac: np.ndarray, metric: np.ndarray, n: int, sigma: float, batch: int = 64, log=None,
                  exclude=None) -> list:
    """Indices of n candidates in the order a greedy selection picks them, each time the one that
    lowers the mean log expected render error most (linearized: tr(M_m Sigma_m), an I-optimal
    design). Lazy: candidates are re-scored ``batch`` at a time in the order of their last gain
    (gains shrink as the plan grows), and the best re-scored one is taken when it beats every
    stale gain. ``exclude(c)``: the candidates a chosen c rules out (boolean mask): the model
    tells apart direction pairs a measurement cannot (phi_d at theta_h = 0), which a design
    would otherwise measure twice."""
    m_count, c_count, _, d = jac.shape
    banned = np.zeros(c_count, bool)
    ainv = np.repeat(np.eye(d)[None], m_count, axis=0)
    trace = np.einsum("mdd->m", metric).astype(np.float64)
    all_idx = np.arange(c_count)
    bounds = np.concatenate([_gains(jac, ainv, metric, trace, all_idx[s:s + 256], sigma)
                             for s in range(0, c_count, 256)])
    heap = [(-float(g), int(c)) for c, g in zip(all_idx, bounds)]
    heapq.heapify(heap)
    chosen: list = []
    t0 = time.perf_counter()
    while len(chosen) < min(n, c_count) and heap:
        top = []
        while heap and len(top) < batch:
            item = heapq.heappop(heap)
            if not banned[item[1]]:
                top.append(item)
        if not top:
            break
        cands = np.array([c for _, c in top])
        g = _gains(jac, ainv, metric, trace, cands, sigma)
        best = int(np.lexsort((cands, -g))[0])
        while heap and banned[heap[0][1]]:
            heapq.heappop(heap)
        next_bound = -heap[0][0] if heap else -np.inf
        for k, (c, gk) in enumerate(zip(cands, g)):
            if k != best:
                heapq.heappush(heap, (-float(gk), int(c)))
        if g[best] >= next_bound:
            c = int(cands[best])
            chosen.append(c)
            banned[c] = True
            if exclude is not None:
                banned |= exclude(c)
            j = jac[:, c].astype(np.float64)  # (M, 3, d)
            b = np.einsum("mcd,mde->mce", j, ainv)
            s = np.einsum("mce,mfe->mcf", b, j) + sigma ** 2 * np.eye(3)
            ainv = ainv - np.einsum("mcd,mcf,mfe->mde", b, np.linalg.inv(s), b)
            ainv = 0.5 * (ainv + np.transpose(ainv, (0, 2, 1)))
            trace = np.einsum("mde,med->m", metric, ainv)
            if log and len(chosen) % 100 == 0:
                log(f"plan: {len(chosen)} directions ({time.perf_counter() - t0:.0f} s)")
        else:
            heapq.heappush(heap, (-float(g[best]), int(cands[best])))
    return chosen


# -- use -----------------------------------------------------------------------------------------

def shipped_plan(runtime) -> np.ndarray:
    """(PLAN_MAX, 4) degree rows of the model's shipped plan."""
    from .runtime.sparse import sparse_data

    plan = sparse_data(runtime).get("plan")
    if not plan:
        raise ModelError(f"model {runtime.name} ships no measurement plan (sparse.json)", runtime.folder)
    return np.asarray(plan["rows"], np.float64).reshape(-1, 4)


def plan_rows(n: int, runtime, vectors: bool = False) -> tuple[list, np.ndarray]:
    """(column names, (n, 4 or 6) values) of an n-direction plan."""
    rows = shipped_plan(runtime)
    if not 1 <= n <= rows.shape[0]:
        raise BrdfzError(f"a plan has 1 to {rows.shape[0]} directions, not {n}")
    rows = rows[:n]
    if vectors:
        return list(VECTOR_COLUMNS), np.round(rows_to_vectors(rows), 6) + 0.0
    return list(ANGLE_COLUMNS), rows
