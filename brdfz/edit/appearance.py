"""Blends along the geodesic of what a viewer sees: the appearance path (``brdfz mix --path appearance``).

The geodesic of ``brdfz.edit.geodesic`` measures path length in the decoder's mapped (log-like)
values: a step from f_r = 0.01 to 0.02 counts as much as one from 10 to 20, so a path that is
short there may still darken and brighten again (on the benchmark's pairs it does). This path
measures length in linear, cosine-weighted reflectance, i.e. in renders, the way image-driven
BRDF navigation does (Ngan, Durand and Matusik, "Image-driven navigation of analytical BRDF
models", EGSR 2006: distances between materials from images of them; the pulled-back metric of
Arvanitidis et al., ICLR 2018, with the renderer as part of the decoder). At path node k the
material is "seen" through two kinds of output, both linear in f_r cos theta_i:

- c_j = f_r(wi_j, wo) cos theta_i dwi_j: at each of the 9 outgoing angles of the albedo quadrature
  (``brdfz.edit.albedo``, 16 x 16 half-vector nodes, the valid ones: 1,578 directions), the
  radiance seen from wo when a small patch of sky around wi_j (its solid angle dwi_j) shines with
  unit radiance; RGB. Where a highlight is, how sharp and how coloured.
- a(wo) = sum_j c_j: the same view under a uniform white sky, i.e. the directional albedo per
  outgoing angle and channel (27 values), weighted by sqrt(ALBEDO_WEIGHT).
- b = the luminance of a(wo) averaged over the outgoing angles: how bright the material looks
  overall, weighted by sqrt(BRIGHTNESS_WEIGHT). This is exactly the benchmark's brightness measure
  (``brdfz.edit.measure.albedo``): the metric includes the property measured, on purpose (equal
  steps in it are what "changes evenly in brightness" means); the lobe width is not in it.

a and b are linear functions of the c_j (sums), so adding them changes the metric, not what is
evaluated: G = I + mu S^T S + nu s s^T on the c_j (S sums them per outgoing angle, s is the
luminance-weighted mean of the sums), which charges a change of brightness more than a
redistribution of the same light. The discrete path energy (n - 1) sum_k |y_{k+1} - y_k|^2 is
smallest for equal steps in y, and a path going darker (or brighter) than both ends spends length
in b that a monotone one does not, so the minimizer tends to a brightness that changes evenly and
monotonically. Without b (nu = 0) the 27 albedo values alone did not keep the overall brightness
monotone on blue-fabric -> specular-violet-phenolic, two materials of nearly equal brightness whose
albedo differs per angle and channel (``benchmarks/latent_editing.py --brightness-weight 0``):
nu = 300 (b then outweighs the 27 albedo values of a uniform change about 11 times) was the one
value tried after that, chosen on that pair (README, "Editing and exploring materials").

Each node decodes with the entries' corrections blended at its t (as the line blends them), so
the path is measured in the materials ``brdfz mix`` writes. Solved as the mapped geodesic is
(``brdfz.edit.geodesic._solve``: Levenberg-Marquardt from the straight line, forward-difference
Jacobians, 11 nodes, at most 20 iterations); the blend at t is the latent at t along the nodes.
"""

from __future__ import annotations

import numpy as np

from ..errors import BrdfzError
from .blend import blend
from .geodesic import ITERATIONS, NODES, _solve, blends_along

ALBEDO_WEIGHT = 1.0  # mu in G = I + mu S^T S (the albedo coordinates scaled by sqrt(mu))
BRIGHTNESS_WEIGHT = 300.0  # nu: weight of the luminance of a(wo) averaged over wo (one coordinate)


def view_quadrature():
    """(theta_h, theta_d, phi_d, weight, wo_index) of the valid nodes of the albedo quadrature."""
    from .albedo import quadrature

    q = quadrature()
    ok = q.weight > 0
    wo = np.repeat(np.arange(q.n_wo), q.size // q.n_wo)
    return q.theta_h[ok], q.theta_d[ok], q.phi_d[ok], q.weight[ok], wo[ok], q.n_wo


def appearance_outputs(space, mean_cos: bool = False, albedo_weight: float = ALBEDO_WEIGHT,
                       brightness_weight: float = BRIGHTNESS_WEIGHT):
    """y(z, correction): the outputs the appearance metric measures (c_j, then sqrt(mu) a(wo), then
    sqrt(nu) times the luminance of a(wo) averaged over wo)."""
    from .albedo import LUMA

    th, td, pd, w, wo, n_wo = view_quadrature()
    S = np.zeros((n_wo, th.size))
    S[wo, np.arange(th.size)] = 1.0
    root, root_b = np.sqrt(float(albedo_weight)), np.sqrt(float(brightness_weight))

    def y(z, correction=None):
        f = space.fr(np.asarray(z, np.float32), th, td, pd, mean_cos, correction)
        c = np.nan_to_num(f, nan=0.0, posinf=1e30) * w[:, None]
        a = S @ c
        return np.concatenate([c.ravel(), root * a.ravel(), [root_b * float(np.mean(a @ LUMA))]])

    return y


def appearance_path(space, za, zb, corrections=None, mean_cos: bool = False, nodes: int = NODES,
                    iterations: int = ITERATIONS, albedo_weight: float = ALBEDO_WEIGHT,
                    brightness_weight: float = BRIGHTNESS_WEIGHT, progress=None):
    """(Z, info): ``nodes`` latents from za to zb along the discrete geodesic of the appearance
    metric. ``corrections``: per-node correction values (or None), as the blend at t = k / (nodes - 1)
    decodes."""
    za, zb = np.asarray(za, np.float64).ravel(), np.asarray(zb, np.float64).ravel()
    if nodes < 3:
        raise BrdfzError("a geodesic needs at least 3 nodes")
    corrections = list(corrections) if corrections is not None else [None] * nodes
    if len(corrections) != nodes:
        raise BrdfzError(f"{len(corrections)} corrections for {nodes} nodes")
    y = appearance_outputs(space, mean_cos, albedo_weight, brightness_weight)
    Z, info = _solve(lambda k, z: y(z, corrections[k]), za, zb, nodes, iterations, progress)
    info["metric"] = "appearance"
    info["albedo_weight"] = float(albedo_weight)
    info["brightness_weight"] = float(brightness_weight)
    return Z, info


def node_corrections(entries, nodes: int = NODES):
    """(per-node corrections, mean_cos) of the line's blends of two latent entries at t = k / (nodes - 1)."""
    out, mc = [], False
    for t in np.linspace(0.0, 1.0, nodes):
        _, corr, mc = blend(entries, [1 - t, t])
        out.append(corr)
    return out, mc


def entries_path(entries, space, nodes: int = NODES, **kw):
    """(Z, info) of the appearance path between two latent entries (their corrections included)."""
    if len(entries) != 2:
        raise BrdfzError(f"an appearance blend takes two inputs, got {len(entries)}")
    corrs, mc = node_corrections(entries, nodes)
    return appearance_path(space, entries[0].z, entries[1].z, corrs, mc, nodes, **kw)


def appearance_blends(entries, ts, space, nodes: int = NODES, **kw):
    """[(z, correction, mean_cos), ...] at each t of ``ts`` along the appearance path between two
    latent entries (the form of ``brdfz.edit.blend.blend``), and the path's info."""
    Z, info = entries_path(entries, space, nodes, **kw)
    return blends_along(Z, entries, ts), info
