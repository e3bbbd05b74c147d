#!/usr/bin/env python
"""Learn the sparse encoder's prior and ``brdfz plan``'s directions from the released latents.

    python benchmarks/learn_plan.py                      # -> brdfz/models/npbrdf/sparse.json
    python benchmarks/learn_plan.py --exclude a,b -o x.json   # a plan that has never seen a, b

Needs ``../shared/data/npbrdf/npbrdf_reference.npz`` (the 151 released latents: the shared
training data) and nothing else. The decoder's Jacobians at the 10,106 candidate directions for
every latent (the slow part: 151 x 8 decodes of 10k points, minutes on 2 cores) are cached in
``.cache/brdfz/sparse/`` and reused by ``--exclude`` runs (benchmarks/sparse_acquisition.py).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

from brdfz.corpus.cache import cache_dir  # noqa: E402
from brdfz.corpus.reference import find_reference  # noqa: E402
from brdfz.geometry import cos_terms  # noqa: E402
from brdfz.plan import (ANGLE_COLUMNS, CORE, CORE_MAX_THETA_DEG, MAX_THETA_DEG, PLAN_MAX,  # noqa: E402
                        SEPARATION_DEG, angles_to_rows, candidate_angles, greedy_design, latent_jacobians,
                        render_metrics, tail_rows, too_close)
from brdfz.runtime.model import NPRuntime  # noqa: E402
from brdfz.runtime.sparse import SIGMA, LatentPrior  # noqa: E402


def log(msg):
    print(msg, file=sys.stderr, flush=True)


def reference_latents(path=None):
    path = find_reference(path)
    if path is None:
        sys.exit("needs ../shared/data/npbrdf/npbrdf_reference.npz")
    with np.load(path) as z:
        return [str(v) for v in z["names"]], z["latents"][:, 0].astype(np.float64)


def prior_of(latents) -> LatentPrior:
    return LatentPrior(latents.mean(axis=0), np.linalg.cholesky(np.cov(latents.T)), "training latents")


def cached_jacobians(runtime, names, latents):
    """(J (M, C, 3, d) and render metrics (M, d, d), both w.r.t. u of the all-latents prior, and
    that prior), cached."""
    th, td, pd = candidate_angles()
    full = prior_of(latents)
    key = f"{runtime.sha256.hex()[:12]}-{len(latents)}"
    path = os.path.join(cache_dir("sparse"), f"jacobians-{key}-{th.size}.npy")
    if os.path.isfile(path):
        jac = np.load(path)
    else:
        jac = latent_jacobians(runtime, latents, full, th, td, pd, log=log)
        np.save(path, jac)
    mpath = os.path.join(cache_dir("sparse"), f"render-metrics-{key}.npy")
    if os.path.isfile(mpath):
        metric = np.load(mpath)
    else:
        metric = render_metrics(runtime, latents, full, log=log)
        np.save(mpath, metric)
    return jac, metric, full


def learn(runtime, names, latents, exclude=(), n=PLAN_MAX, jac_cache=None):
    keep = [i for i, nm in enumerate(names) if nm not in set(exclude)]
    jac, metric, full = jac_cache if jac_cache is not None else cached_jacobians(runtime, names, latents)
    prior = prior_of(latents[keep])
    if len(keep) < len(names):  # w.r.t. this prior's whitened u: J_u' = J_u L_full^-1 L'
        conv = np.linalg.solve(full.chol, prior.chol)
        jac = np.einsum("mcrd,de->mcre", jac[keep], conv).astype(np.float32)
        metric = np.einsum("dk,mde,el->mkl", conv, metric[keep], conv)
    th, td, pd = candidate_angles()
    ci, co = cos_terms(th, td, pd)
    cmin = np.cos(np.radians(CORE_MAX_THETA_DEG))
    core = np.flatnonzero((ci >= cmin) & (co >= cmin))
    ct, cd, cp = th[core], td[core], pd[core]
    order = core[greedy_design(jac[:, core], metric, min(n, CORE), SIGMA, log=log,
                               exclude=lambda c: too_close(ct, cd, cp, c, SEPARATION_DEG))]
    rows = angles_to_rows(th[order], td[order], pd[order])
    if n > CORE:
        rows = np.concatenate([rows, tail_rows(n - CORE)])
    cov = prior.chol @ prior.chol.T
    return {
        "format": "brdfz-sparse/1",
        "decoder_sha256": runtime.sha256.hex(),
        "prior": {"mean": [float(v) for v in prior.mean], "covariance": [[float(v) for v in r] for r in cov],
                  "source": f"mean and covariance of {len(keep)} released training latents"},
        "plan": {"columns": list(ANGLE_COLUMNS), "units": "degrees",
                 "method": f"rows 1-{CORE}: greedy Bayesian I-optimal design (expected render error of the "
                           f"latent fit) among {core.size} grid directions with polar angles <= "
                           f"{CORE_MAX_THETA_DEG:g} deg, at least {SEPARATION_DEG:g} deg apart; then a Halton sequence uniform in solid angle up to "
                           f"{MAX_THETA_DEG:g} deg (brdfz/plan.py)",
                 "materials": len(keep),
                 "excluded": sorted(exclude), "rows": [[float(v) for v in r] for r in rows]},
    }


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("-o", "--output", default=None, help="default: the shipped model's sparse.json")
    ap.add_argument("--exclude", default="", help="comma-separated material names to leave out")
    ap.add_argument("-n", type=int, default=PLAN_MAX)
    args = ap.parse_args()
    rt = NPRuntime()
    names, latents = reference_latents()
    t = time.perf_counter()
    exclude = [e for e in args.exclude.split(",") if e]
    unknown = [e for e in exclude if e not in names]
    if unknown:
        sys.exit(f"unknown material(s): {', '.join(unknown)}")
    data = learn(rt, names, latents, exclude, args.n)
    out = args.output or os.path.join(rt.folder, "sparse.json")
    with open(out, "w") as f:
        json.dump(data, f, separators=(",", ":"))
        f.write("\n")
    log(f"wrote {out} ({time.perf_counter() - t:.0f} s)")


if __name__ == "__main__":
    main()
