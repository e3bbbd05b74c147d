"""How RGL/EPFL inputs should enter the released model: as f_r, or as f_r times the mean cosine.

    python benchmarks/experiments/rgl_convention.py --name 2026-12-16-rgl-convention

The released model learned EPFL materials as f_r (cos theta_i + cos theta_o)/2. For each of the
19 RGL files, the released encoder's latent (no refinement, no correction) is computed both ways
(``mean-cos``: the file's interpolation times the mean cosine in, decoded values divided by it;
``f_r``: the interpolation as it is, decoded as it is) and rendered with the bench's renderer
(64x64 sphere, 256 lights: a cheaper variant of benchmarks/PROTOCOL.md) under the default, Grace
and Uffizi environments. The better one is `rgl_input` in brdfz/models/npbrdf/model.json.
"""

from __future__ import annotations

import argparse
import dataclasses
import glob
import json
import os
import sys

import numpy as np

# This script lives in benchmarks/experiments/; HERE is benchmarks/, where results/ is.
HERE = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.dirname(HERE))

from brdfz.bench.envmap import report_envmaps  # noqa: E402
from brdfz.bench.render import LitSphere, lookup_values, psnr  # noqa: E402
from brdfz.formats import load_observations  # noqa: E402
from brdfz.formats.rgl import RglBsdf  # noqa: E402
from brdfz.runtime.guard import bin_angles  # noqa: E402
from brdfz.runtime.model import NPRuntime  # noqa: E402
from brdfz.runtime.refine import PointDecoder  # noqa: E402


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("files", nargs="*")
    ap.add_argument("--name", required=True)
    args = ap.parse_args()
    shared = os.path.join(os.path.dirname(HERE), "..", "shared", "data")
    files = args.files or sorted(glob.glob(os.path.join(shared, "rgl", "*.bsdf")))
    scenes = [LitSphere(e, 64, 256) for e in report_envmaps()]
    bins = np.unique(np.concatenate([s.idx for s in scenes]))
    angles = bin_angles(bins)
    rt = NPRuntime("npbrdf")
    base = rt.conventions
    rows = []
    for path in files:
        obs = load_observations(path)
        ref = lookup_values(RglBsdf.from_file(path).to_merl_table())
        refs = [s.render(ref) for s in scenes]
        row = {"name": os.path.splitext(os.path.basename(path))[0]}
        for conv in ("mean-cos", "f_r"):
            rt.conventions = dataclasses.replace(base, rgl_input=conv)
            mc = rt.uses_mean_cos(obs)
            mu, _ = rt.encode(obs)
            dec = PointDecoder(rt, *angles, mean_cos_input=mc)
            flat = np.zeros_like(ref)
            f = dec.fr(dec.mapped(mu))
            flat[bins] = np.where(np.isfinite(f), np.clip(f, 0, None), 0.0)
            row[conv] = [round(psnr(r, s.render(flat), s.sphere.mask), 2) for r, s in zip(refs, scenes)]
        rt.conventions = base
        rows.append(row)
        print(json.dumps(row), flush=True)
    mean = {c: np.mean([r[c] for r in rows], 0).round(2).tolist() for c in ("mean-cos", "f_r")}
    wins = int(sum(np.mean(r["mean-cos"]) > np.mean(r["f_r"]) for r in rows))
    out = {"command": "python benchmarks/experiments/rgl_convention.py " + " ".join(sys.argv[1:]), "rows": rows, "mean": mean,
           "mean_cos_better_in": f"{wins} of {len(rows)}"}
    with open(os.path.join(HERE, "results", f"{args.name}.json"), "w") as f:
        json.dump(out, f, indent=1)
    print(json.dumps(mean), out["mean_cos_better_in"])


if __name__ == "__main__":
    main()
