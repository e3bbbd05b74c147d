"""Bagher-style non-parametric factor microfacet model (NPF; Bagher, Snyder, Nowrouzezahrai 2016).

Model, per RGB channel, at a MERL bin with half/difference angles (theta_h, theta_d) and polar
angles (theta_i, theta_o) of its centre:

    pi f = rho_d + rho_s * D[i] * F[j] * G[g(theta_i)] * G[g(theta_o)] / (cos theta_i cos theta_o)

D is tabulated on the 90 MERL theta_h bins (square-root index ``i``), F on the 90 uniform theta_d
bins (``j``), G1 on 90 uniform bins of theta in [0, pi/2] (``g(theta) = floor(theta / (pi/2) * 90)``),
piecewise constant, except that in the last bin (theta > 89 degrees) G1 tapers linearly in cos theta
to 0 at the horizon (the Smith asymptote G1 ~ cos theta), so that G1 / cos stays finite for bins whose
centre grazes the horizon. Per BRDF: 3 channels x (1 + 1 + 90 + 90 + 90) float32 = 3,264 bytes.

Fit: our own scheme (the paper's exact weights are not public), per channel, deterministic.
Every valid table entry e (bin centre above the horizon) gives a datum y_e = pi f_e. The target is
the compressive, cosine-weighted log-space error

    E = sum_e cos(theta_i,e) [log(eps + yhat_e) - log(eps + y_e)]^2,        eps = EPS = 0.02,

robust to the highlight's dynamic range (a relative error where y >> eps, an absolute one in the
dark). It is minimized by iteratively reweighted, alternating weighted least squares:

* Linearization (IRLS): log(eps + yhat) - log(eps + y) ~ (yhat - y) / sqrt((eps + y)(eps + yhat)),
  so E ~ sum_e w_e (yhat_e - y_e)^2 with w_e = cos(theta_i) / ((eps + y_e)(eps + yhat_e)),
  the symmetric secant of the log. Round 1 linearizes at the data (yhat = y); each later round
  re-linearizes around the current model. ``ROUNDS = 3`` rounds.
* With the weights of a round fixed, the problem is linear in each block of unknowns when the others
  are held, and each block has a closed-form weighted LS solution (clipped at 0, the exact
  constrained minimizer of a one-variable quadratic). ``SWEEPS = 10`` sweeps per round, in order:
    1. D[i], all 90 bins at once: D[i] = sum_{e in i} w K (y - rho_d) / sum_{e in i} w K^2 with
       K = F G G / (cos_i cos_o);
    2. F[j] likewise;
    3. G[g]: an entry holds two G factors; the update pools both roles with the other factor at its
       previous value (a Jacobi step), damped by the geometric mean G <- sqrt(G_old G_new);
    4. rho_d >= 0 given the specular part;
    5. gauge: max G = 1 and max F = 1, D absorbing the scale (rho_s is 1 during the sweeps).
  At the end D is normalized so that sum_i D[i] cos(theta_h,i) dOmega_i = 1 (projected-area
  normalization) and rho_s takes the scale.
* Speed: entries sharing (i, j, g_i, g_o) share every factor and differ only by c = cos_i cos_o, so
  per round the sweeps only need five sufficient statistics per group (sum w, w/c, w/c^2, w y, w y/c)
  and run on ~290k groups instead of ~1.1M entries.

Initialization: rho_d = the 25th percentile of y over entries far from the specular peak
(theta_h > 45 degrees, cos theta_i and cos theta_o > 0.5); D[i] = the weighted LS fit with F = G = 1;
F = G = 1. The payload is rounded to float32 and decoding evaluates the model from the rounded values
at every MERL bin centre above the horizon.
"""

from __future__ import annotations

import numpy as np

from ..brdf import MERL_SCALE, MERL_SHAPE, MerlTable, merl_bin_centres, merl_geometric_mask, merl_grid_angles
from ..geometry import cos_terms
from .methods import Encoded, Method, register_method

N_BINS = 90
N_PARAMS = 2 + 3 * N_BINS  # 272 per channel
NBYTES = 3 * N_PARAMS * 4  # 3,264
EPS = 0.02
ROUNDS = 3
SWEEPS = 10

_GEOM: dict = {}


def _geometry():
    """Per geometrically valid bin: (flat index, i, j, g_i, g_o, cos_i, cos_o), cached."""
    if not _GEOM:
        mask = merl_geometric_mask()
        th, td, pd = merl_grid_angles()
        ci, co = cos_terms(th, td, pd)
        ii, jj, _ = np.meshgrid(np.arange(90), np.arange(90), np.arange(180), indexing="ij")
        flat = np.flatnonzero(mask.ravel())
        ci, co = ci[mask], co[mask]
        gi = np.clip(np.floor(np.arccos(np.clip(ci, -1, 1)) / (np.pi / 2) * N_BINS), 0, N_BINS - 1).astype(np.int64)
        go = np.clip(np.floor(np.arccos(np.clip(co, -1, 1)) / (np.pi / 2) * N_BINS), 0, N_BINS - 1).astype(np.int64)
        # Last G bin: G1 tapers linearly in cos(theta) to 0 at the horizon (the Smith asymptote
        # G1 ~ cos(theta)), so that G1 / cos stays finite for bins whose centre grazes the horizon.
        c_last = np.cos((N_BINS - 0.5) / N_BINS * np.pi / 2)
        tau = np.where(gi == N_BINS - 1, np.clip(ci, 0, None) / c_last, 1.0) * \
            np.where(go == N_BINS - 1, np.clip(co, 0, None) / c_last, 1.0)
        edges = (np.arange(N_BINS + 1) / N_BINS) ** 2 * (np.pi / 2)
        th_c, _, _ = merl_bin_centres()
        d_omega = 2 * np.pi * (np.cos(edges[:-1]) - np.cos(edges[1:]))
        _GEOM.update(flat=flat, i=ii[mask], j=jj[mask], gi=gi, go=go, ci=ci, co=co, c_eff=ci * co / tau,
                     d_norm=np.cos(th_c) * d_omega)
    return _GEOM


def unpack(params: np.ndarray):
    """(3, 272) -> rho_d (3,), rho_s (3,), D (3, 90), F (3, 90), G (3, 90)."""
    p = np.asarray(params, dtype=np.float64).reshape(3, N_PARAMS)
    return p[:, 0], p[:, 1], p[:, 2:92], p[:, 92:182], p[:, 182:272]


def pack(rho_d, rho_s, d, f, g) -> np.ndarray:
    return np.concatenate([np.asarray(rho_d)[:, None], np.asarray(rho_s)[:, None], d, f, g], axis=1)


def evaluate(params: np.ndarray, sel=None) -> np.ndarray:
    """pi f (N, 3) of the model at the geometrically valid bins (or the subset ``sel``)."""
    geo = _geometry()
    rho_d, rho_s, d, f, g = unpack(params)
    s = slice(None) if sel is None else sel
    i, j, gi, go = geo["i"][s], geo["j"][s], geo["gi"][s], geo["go"][s]
    c = geo["c_eff"][s]
    out = np.empty((i.size, 3))
    for ch in range(3):
        out[:, ch] = rho_d[ch] + rho_s[ch] * d[ch][i] * f[ch][j] * g[ch][gi] * g[ch][go] / c
    return out


def _grouping():
    """Entries that share (i, j, g_i, g_o) share every factor; only 1/(cos_i cos_o) differs.

    Returns (inverse index entry -> group, per-group i, j, g_i, g_o), cached.
    """
    geo = _geometry()
    if "inverse" not in geo:
        key = ((geo["i"] * N_BINS + geo["j"]) * N_BINS + geo["gi"]) * N_BINS + geo["go"]
        uniq, inverse = np.unique(key, return_inverse=True)
        geo["inverse"] = inverse
        geo["groups"] = (uniq // N_BINS ** 3, (uniq // N_BINS ** 2) % N_BINS, (uniq // N_BINS) % N_BINS, uniq % N_BINS)
    return geo["inverse"], geo["groups"]


def _fit_channel(y, w0, c, inv, n_groups, groups, d_norm, far, rounds, sweeps):
    """Weighted ALS for one channel on grouped sufficient statistics (see the module docstring).

    With weights held fixed, sum_e w_e (y_e - rho_d - P_k / c_e)^2 over the entries e of group k only
    needs S0 = sum w, S1 = sum w/c, S2 = sum w/c^2, T0 = sum w y, T1 = sum w y/c per group, so the
    sweeps run on ~290k groups instead of ~1.1M entries; the statistics are recomputed when the
    weights are re-linearized (once per round).
    """
    n = N_BINS
    gi_, gj_, ga_, gb_ = groups
    rho_d = float(np.percentile(y[far], 25)) if np.any(far) else float(np.percentile(y, 5))
    rho_d = max(rho_d, 0.0)
    rho_s = 1.0
    F = np.ones(n)
    G = np.ones(n)
    D = None
    yhat = None
    inv_c = 1.0 / c
    for rnd in range(rounds):
        w = w0 / (EPS + y) ** 2 if yhat is None else w0 / ((EPS + y) * (EPS + np.clip(yhat, 0, None)))
        s0 = np.bincount(inv, weights=w, minlength=n_groups)
        s1 = np.bincount(inv, weights=w * inv_c, minlength=n_groups)
        s2 = np.bincount(inv, weights=w * inv_c * inv_c, minlength=n_groups)
        t0 = np.bincount(inv, weights=w * y, minlength=n_groups)
        t1 = np.bincount(inv, weights=w * y * inv_c, minlength=n_groups)
        S0, T0 = s0.sum(), t0.sum()
        if D is None:
            # D[i] ~ weighted mean of (y - rho_d) c over the bin, i.e. (T1 - rho_d S1) / S2 with F = G = 1
            num = np.bincount(gi_, weights=t1 - rho_d * s1, minlength=n)
            den = np.bincount(gi_, weights=s2, minlength=n)
            D = np.clip(num / np.where(den > 0, den, 1), 1e-12, None)

        def block(index, q, rd):
            num = np.bincount(index, weights=q * (t1 - rd * s1), minlength=n)
            den = np.bincount(index, weights=q * q * s2, minlength=n)
            ok = den > 0
            return np.clip(num / np.where(ok, den, 1), 0, None), ok

        for _ in range(sweeps):
            gg = G[ga_] * G[gb_]
            Dn, ok = block(gi_, rho_s * F[gj_] * gg, rho_d)
            D = np.where(ok, Dn, D)
            Fn, ok = block(gj_, rho_s * D[gi_] * gg, rho_d)
            F = np.where(ok, Fn, F)
            base = rho_s * D[gi_] * F[gj_]
            qa, qb = base * G[gb_], base * G[ga_]
            r = t1 - rho_d * s1
            num = np.bincount(ga_, weights=qa * r, minlength=n) + np.bincount(gb_, weights=qb * r, minlength=n)
            den = np.bincount(ga_, weights=qa * qa * s2, minlength=n) + np.bincount(gb_, weights=qb * qb * s2, minlength=n)
            ok = den > 0
            Gn = np.where(ok, np.clip(num / np.where(ok, den, 1), 0, None), G)
            G = np.sqrt(G * Gn)
            # rho_d given the specular part P_k = D F G G (rho_s is 1 until the final gauge)
            pk = D[gi_] * F[gj_] * G[ga_] * G[gb_]
            rho_d = max((T0 - float((pk * s1).sum())) / S0, 0.0) if S0 > 0 else 0.0
            # gauge: max G = 1, max F = 1 (D absorbs the scale; keeps the blocks well scaled)
            g0 = G.max() if G.max() > 0 else 1.0
            G, D = G / g0, D * g0 * g0
            f0 = F.max() if F.max() > 0 else 1.0
            F, D = F / f0, D * f0
        if rnd + 1 < rounds:
            pk = D[gi_] * F[gj_] * G[ga_] * G[gb_]
            yhat = rho_d + pk[inv] * inv_c
    nd = float((D * d_norm).sum())  # projected-area normalization of D; rho_s takes the scale
    if nd > 0:
        D, rho_s = D / nd, nd
    else:
        rho_s = 0.0
    return rho_d, rho_s, D, F, G


def fit_npf(table: MerlTable, rounds: int = ROUNDS, sweeps: int = SWEEPS) -> np.ndarray:
    """Fit the NPF model to a MERL table; returns the (3, 272) float64 parameters."""
    geo = _geometry()
    inv_all, groups = _grouping()
    flat = geo["flat"]
    stored = table.stored.reshape(-1, 3)[flat]
    valid = np.all(stored >= 0, axis=1) & np.all(np.isfinite(stored), axis=1)
    y_all = np.pi * stored * MERL_SCALE
    th_h = (geo["i"] + 0.5) / 90.0  # sqrt-index position; theta_h > 45 deg <=> index > 90 / sqrt(2)
    far_all = (th_h > np.sqrt(0.5)) & (geo["ci"] > 0.5) & (geo["co"] > 0.5)
    if valid.all():
        sel = slice(None)
    else:
        sel = np.flatnonzero(valid)
    c = geo["c_eff"][sel]
    w0 = geo["ci"][sel]
    inv = inv_all[sel]
    n_groups = groups[0].size
    out = []
    for ch in range(3):
        out.append(_fit_channel(y_all[sel, ch], w0, c, inv, n_groups, groups, geo["d_norm"], far_all[sel],
                                rounds, sweeps))
    return pack(*(np.array([o[k] for o in out]) for k in range(5)))


def table_from_params(params: np.ndarray, name: str = "") -> MerlTable:
    geo = _geometry()
    rgb = np.full((int(np.prod(MERL_SHAPE)), 3), np.nan)
    rgb[geo["flat"]] = np.clip(evaluate(params), 0, None) / np.pi
    return MerlTable.from_rgb(rgb.reshape(MERL_SHAPE + (3,)), name=name)


class NpfMethod(Method):
    name = "npf"
    description = "Bagher-style NPF: rho_d, rho_s, tabulated D, F, G1 per channel (272 RGB float32)"
    shared_bytes = 0

    def __init__(self, rounds: int = ROUNDS, sweeps: int = SWEEPS):
        self.rounds, self.sweeps = rounds, sweeps

    def prepare(self, table: MerlTable) -> None:
        _grouping()  # one-time geometry tables

    def encode(self, table: MerlTable) -> Encoded:
        params = fit_npf(table, self.rounds, self.sweeps).astype("<f4")
        return Encoded(payload=params, nbytes=int(params.nbytes), meta={"name": table.name})

    def decode(self, encoded: Encoded) -> MerlTable:
        return table_from_params(np.asarray(encoded.payload, dtype=np.float64), encoded.meta.get("name", ""))


register_method("npf", lambda ctx: NpfMethod(),
                description=NpfMethod.description)
