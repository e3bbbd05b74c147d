"""How closely the tabulated sampler follows each material: relative variance of its sample weight.

Lighting-free measure of a BSDF sampler (numpy, ``brdfz.render``): for incident elevations
``--theta``, draw ``--samples`` directions with the sampler and take the luminance weight
w = lum(f_r(wi, wo)) cos theta_o / pdf(wo) (a furnace estimate of the directional albedo). A
sampler whose pdf is proportional to lum(f_r) cos theta_o gives a constant w: relative variance
Var(w) / E(w)^2 = 0; cosine sampling gives the variance a renderer would see from it. The
default settings are measured next to variants (more incident slices, finer cells, a smaller
cosine share) to see what the tabulation itself still costs.

    python benchmarks/experiments/mitsuba_sampler_variance.py LIB.brdfz ... --out benchmarks/results/NAME.json
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))

VARIANTS = {"default": {}, "slice centre only (before 2026-12-16)": {"theta_supersample": 1},
            "48 slices": {"n_theta_i": 48}, "128 x 128 cells": {"n_u": 128, "n_v": 128},
            "cosine share 0.05": {"cosine_mix": 0.05},
            # 60x the cells of the default and a fifth of its cosine share: near what a tabulation can do
            "90 slices, 256 x 256 cells, cosine share 0.02": {"n_theta_i": 90, "n_u": 256, "n_v": 256,
                                                               "cosine_mix": 0.02}}


def relative_variance(brdf, sampler, thetas, n, rng):
    from brdfz.render.sampler import LUMINANCE

    out = []
    for th in thetas:
        wi = np.broadcast_to(np.array([np.sin(th), 0.0, np.cos(th)]), (n, 3))
        wo, pdf = sampler.sample(wi, rng.random(n), rng.random((n, 2)))
        ok = pdf > 0
        w = np.zeros(n)
        w[ok] = (brdf.eval(wi[ok], wo[ok]) @ LUMINANCE) * wo[ok, 2] / pdf[ok]
        out.append(float(w.var() / w.mean() ** 2))
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("inputs", nargs="+")
    ap.add_argument("--theta", type=float, action="append", default=None)
    ap.add_argument("--samples", type=int, default=200000)
    ap.add_argument("--variant", action="append", default=None, choices=list(VARIANTS),
                    help="only these variants (repeatable; default: all)")
    ap.add_argument("--out", required=True)
    a = ap.parse_args()
    variants = {k: v for k, v in VARIANTS.items() if not a.variant or k in a.variant}
    from brdfz.mitsuba.preview import entry_names
    from brdfz.render import open_brdf
    from brdfz.render.sampler import CosineSampler, SamplerSettings, TabulatedSampler

    thetas = a.theta or [0.2, 0.6, 1.0, 1.3, 1.45]
    rows = []
    for path in a.inputs:
        for name in entry_names(path):
            brdf = open_brdf(path, name)
            row = {"file": os.path.basename(path), "entry": name or os.path.basename(path), "kind": brdf.kind,
                   "cosine": relative_variance(brdf, CosineSampler(), thetas, a.samples, np.random.default_rng(0))}
            for label, kw in variants.items():
                settings = SamplerSettings(**kw)
                t0 = time.perf_counter()
                sampler = TabulatedSampler(brdf, settings)
                row[label + " build seconds"] = round(time.perf_counter() - t0, 2)
                row[label] = relative_variance(brdf, sampler, thetas, a.samples, np.random.default_rng(0))
            rows.append(row)
            print(json.dumps(row), file=sys.stderr)
    with open(a.out, "w") as f:
        json.dump({"command": " ".join(["python"] + sys.argv), "thetas": thetas, "samples": a.samples,
                   "variants": {k: dataclasses.asdict(SamplerSettings(**v)) for k, v in variants.items()},
                   "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), "rows": rows}, f, indent=1)
    print(f"wrote {a.out}", file=sys.stderr)


if __name__ == "__main__":
    main()
