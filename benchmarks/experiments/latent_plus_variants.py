"""Larger latent+ corrections than the shipped 6 values: do they buy decibels? (issue 11, negative so far)

The shipped latent+ correction (spec correction kind 1) is a per-channel gain and mapped offset,
6 float16 values, fitted to the FIT renders (brdfz.runtime.guard) with the latent fixed. Issue 11
allows up to 64 bytes of payload. This script fits, on the released encoder's latent, richer
corrections within that budget to the same FIT renders and scores each with the bench protocol
(128x128 sphere, 512 lights; default, Grace, Uffizi) and with the CHECK renders:

  - ``c6``: the shipped correction (fit_correction);
  - ``poly6-sh`` / ``poly10-sh``: gains plus a mapped offset that varies smoothly over
    (sqrt(theta_h / 90 deg), theta_d / 90 deg): a per-channel constant and a shared polynomial
    shape of degree 2 / 3 (11 / 15 values);
  - ``poly6-pc`` / ``poly10-pc``: the same polynomial per channel (21 / 33 values);
  - ``bias-L5-K24``: gains plus a 24-D update of the decoder's last hidden-layer bias in a fixed
    random orthonormal subspace (seed 0; "intrinsic dimension" fine-tuning, Li et al. 2018),
    evaluated with a numpy copy of the released decoder (needs ../shared's npz; 27 values).

None of these is in the format: the script only measures whether one would be worth adding.

    python benchmarks/experiments/latent_plus_variants.py --name 2026-12-16c-latent-plus-variants \
        .cache/brdfz/nbrdf/{aluminium,blue-fabric,natural-209,gray-plastic,pvc,white-fabric2}.binary \
        ../shared/data/rgl/{cardboard_rgb,satin_purple_rgb,vch_golden_yellow_rgb}.bsdf
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np

# This script lives in benchmarks/experiments/; HERE is benchmarks/, where results/ is.
HERE = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.dirname(HERE))
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))  # latent_inputs

from latent_inputs import latent_input  # noqa: E402

from brdfz.bench.envmap import report_envmaps  # noqa: E402
from brdfz.bench.render import LitSphere  # noqa: E402
from brdfz.brdf import merl_bin_centres, merl_geometric_mask  # noqa: E402
from brdfz.geometry import cos_terms  # noqa: E402
from brdfz.runtime.guard import CHECK, FIT, GenericRenders  # noqa: E402
from brdfz.runtime.grid import grid_mean_cos  # noqa: E402
from brdfz.runtime.model import NPRuntime  # noqa: E402
from brdfz.runtime.phi_stride import phi_stride_plan  # noqa: E402
from brdfz.runtime.refine import PointDecoder, fit_correction, lm  # noqa: E402

HALF_PI = np.pi / 2
NPZ = os.path.join(os.path.dirname(HERE), "..", "shared", "data", "npbrdf", "npbrdf_reference.npz")


def poly_basis(theta_h, theta_d, degree: int) -> np.ndarray:
    s, w = np.sqrt(np.clip(theta_h / HALF_PI, 0, 1)), theta_d / HALF_PI
    cols = [np.ones_like(s), s, w, s * s, s * w, w * w]
    if degree >= 3:
        cols += [s ** 3, s * s * w, s * w * w, w ** 3]
    return np.stack(cols, 1)


class PolyCorrection:
    def __init__(self, degree: int, shared: bool):
        self.degree, self.shared = degree, shared
        k = 6 if degree == 2 else 10
        self.size = 3 + (3 + k - 1 if shared else 3 * k)
        self.name = f"poly{k}-{'sh' if shared else 'pc'}"

    def offset(self, B, v):
        if self.shared:
            return v[3:6][None, :] + (B[:, 1:] @ v[6:])[:, None]
        return B @ v[3:].reshape(B.shape[1], 3)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("files", nargs="+")
    ap.add_argument("--name", required=True)
    ap.add_argument("--no-bias", action="store_true", help="skip the decoder-bias subspace (slow: numpy decoder)")
    ap.add_argument("-f", "--force", action="store_true")
    args = ap.parse_args(argv)
    out = os.path.join(HERE, "results", f"{args.name}.json")
    if os.path.exists(out) and not args.force:
        sys.exit(f"{out} exists (use -f)")
    rt = NPRuntime()
    conv = rt.conventions
    scenes = [LitSphere(e) for e in report_envmaps()]
    mask = merl_geometric_mask()
    th_c, td_c, _ = merl_bin_centres()
    ii, jj, _ = np.meshgrid(np.arange(90), np.arange(90), np.arange(180), indexing="ij")
    grid_th, grid_td = th_c[ii[mask]], td_c[jj[mask]]
    bias = None
    if not args.no_bias:
        a = np.load(NPZ)
        W = [a[f"dec.{i}.w"].astype(np.float32) for i in range(7)]
        Bs = [a[f"dec.{i}.b"].astype(np.float32) for i in range(7)]
        P, _ = np.linalg.qr(np.random.default_rng(0).standard_normal((400, 24)))
        bias = (W, Bs, P.astype(np.float32))
        plan = phi_stride_plan(4)
        x_grid = rt.features(*plan.angles).astype(np.float32)
    rows = []
    for path in args.files:
        t0 = time.perf_counter()
        inp = latent_input(rt, path, scenes)
        name, obs, mc, mu, score = inp.name, inp.obs, inp.mean_cos, inp.mu, inp.score_valid
        fit, check = GenericRenders(obs, FIT), GenericRenders(obs, CHECK)
        fd = PointDecoder(rt, *fit.angles, mean_cos_input=mc)
        cd = PointDecoder(rt, *check.angles, mean_cos_input=mc)
        yf, yc = fd.mapped(mu), cd.mapped(mu)
        y_grid = rt.decode_grid_mapped(mu).astype(np.float64)
        gdiv = grid_mean_cos()[:, None] if mc else 1.0
        row = {"name": name, "set": inp.set, "psnr": {}, "check": {}, "values": {}}

        def record(key, f_grid, f_check, n):
            row["psnr"][key], row["check"][key], row["values"][key] = score(f_grid), round(check.score(f_check), 3), n

        record("none", conv.unmap_values(y_grid) / gdiv, cd.fr(yc), 0)
        v6, _ = fit_correction(fit, fd, yf)
        record("c6", conv.unmap_values(y_grid + v6[3:]) / gdiv * np.exp(v6[:3]), cd.fr(yc, v6), 6)
        for corr in (PolyCorrection(2, True), PolyCorrection(2, False), PolyCorrection(3, True),
                     PolyCorrection(3, False)):
            deg = corr.degree
            Bf, Bc = poly_basis(*fit.angles[:2], deg), poly_basis(*check.angles[:2], deg)

            def fr(y, B, v, div):
                return conv.unmap_values(y + corr.offset(B, v)) / div * np.exp(v[:3])

            sd = np.full(corr.size, 0.3)
            sd[:3] = 0.5
            v, _ = lm(lambda v: fit.residual(fr(yf, Bf, v, fd.div)), np.zeros(corr.size), np.zeros(corr.size),
                      sd ** 2, 0.01, 12, 1e-4)
            v = v.astype(np.float16).astype(np.float64)
            record(corr.name, fr(y_grid, poly_basis(grid_th, grid_td, deg), v, gdiv), fr(yc, Bc, v, cd.div), corr.size)
        if bias is not None:
            W, Bs, P = bias
            z = np.asarray(mu, np.float32)[None, :]

            def hidden(x):  # activations entering the last hidden layer (index 5)
                h = np.maximum(x @ W[0][:4] + z @ W[0][4:] + Bs[0], 0)
                for i in range(1, 5):
                    h = np.maximum(h @ W[i] + Bs[i], 0)
                return h

            def head(h, v):
                h = np.maximum(h @ W[5] + Bs[5] + P @ v[3:].astype(np.float32), 0)
                return np.maximum(h @ W[6] + Bs[6], 0).astype(np.float64)

            def div_at(angles):
                if not mc:
                    return 1.0
                ci, co = cos_terms(*angles)
                return np.clip(0.5 * (ci + co), 1e-3, None)[:, None]

            hf = hidden(rt.features(*fit.angles).astype(np.float32))
            hc = hidden(rt.features(*check.angles).astype(np.float32))
            dfit, dcheck = div_at(fit.angles), div_at(check.angles)
            n = 3 + P.shape[1]
            sd = np.full(n, 0.05)
            sd[:3] = 0.5
            v, _ = lm(lambda v: fit.residual(conv.unmap_values(head(hf, v)) / dfit * np.exp(v[:3])),
                      np.zeros(n), np.zeros(n), sd ** 2, 0.01, 8, 1e-3)
            v = v.astype(np.float16).astype(np.float64)
            yg = plan.interpolate(head(hidden(x_grid), v))
            record("bias-L5-K24", conv.unmap_values(yg) / gdiv * np.exp(v[:3]),
                   conv.unmap_values(head(hc, v)) / dcheck * np.exp(v[:3]), n)
        row["seconds"] = round(time.perf_counter() - t0, 1)
        rows.append(row)
        print(f"{name} ({row['seconds']:.0f} s) " + "  ".join(
            f"{k} {'/'.join(f'{p:.2f}' for p in val)} ({row['check'][k]:.2f})" for k, val in row["psnr"].items()),
            flush=True)
        with open(out, "w") as f:
            json.dump({"protocol": "benchmarks/PROTOCOL.md, 128x128, 512 lights; check = CHECK renders",
                       "envs": ["default", "grace", "uffizi"], "rows": rows}, f, indent=1)
    keys = list(rows[0]["psnr"])
    print("mean gain over the encoder's latent (default / Grace / Uffizi), per set:")
    for st in ("nbrdf", "rgl"):
        sub = [r for r in rows if r["set"] == st]
        if not sub:
            continue
        for k in keys[1:]:
            g = np.mean([np.array(r["psnr"][k]) - np.array(r["psnr"]["none"]) for r in sub], axis=0)
            print(f"  {st:5s} {k:12s} ({sub[0]['values'][k]:2d} values) " + " / ".join(f"{x:+.2f}" for x in g))


if __name__ == "__main__":
    main()
