"""Storing z as float16 instead of float32: the rendering PSNR change on the real sets.

    python benchmarks/latent_float16.py --name 2026-12-16-latent-float16

For each NBRDF MERL table and RGL file: the released encoder's latent (float32), and the same
rounded to float16 as format 2.0 stores it; both decoded by the shipped decode path and rendered
with the bench protocol (benchmarks/PROTOCOL.md) under the default, Grace and Uffizi environments.
Reports the PSNR of float16 minus float32 per material and on average (issue 12's rule: float16 is
the default if the mean loss is below 0.05 dB and every material's below 0.2 dB).
"""

from __future__ import annotations

import argparse
import glob
import json
import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.dirname(HERE))

from brdfz.bench.envmap import report_envmaps  # noqa: E402
from brdfz.bench.render import LitSphere, lookup_values, psnr  # noqa: E402
from brdfz.bench.runner import Material  # noqa: E402
from brdfz.formats import load_observations  # noqa: E402
from brdfz.runtime.model import NPRuntime  # noqa: E402


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("files", nargs="*")
    ap.add_argument("--name", required=True)
    args = ap.parse_args()
    root = os.path.dirname(HERE)
    shared = os.path.join(root, "..", "shared", "data")
    files = args.files or (sorted(glob.glob(os.path.join(root, ".cache", "brdfz", "nbrdf", "*.binary")))
                           + sorted(glob.glob(os.path.join(shared, "rgl", "*.bsdf"))))
    scenes = [LitSphere(e) for e in report_envmaps()]
    rt = NPRuntime()
    rows = []
    for path in files:
        name = os.path.splitext(os.path.basename(path))[0]
        table = Material(name, "rgl" if path.endswith(".bsdf") else "merl", path).load()
        refs = [s.render(lookup_values(table)) for s in scenes]
        obs = load_observations(path)
        mc = rt.uses_mean_cos(obs)
        z32, _ = rt.encode(obs)
        z16 = np.asarray(z32, np.float16).astype(np.float32)
        row = {"name": name, "max_abs_dz": float(np.abs(z16 - z32).max())}
        for label, z in (("float32", z32), ("float16", z16)):
            t = rt.decode_table(z, mean_cos_input=mc)
            row[label] = [round(psnr(r, s.render(lookup_values(t, table.valid)), s.sphere.mask), 4)
                          for r, s in zip(refs, scenes)]
        row["change"] = np.subtract(row["float16"], row["float32"]).round(4).tolist()
        rows.append(row)
        print(json.dumps(row), flush=True)
    ch = np.array([r["change"] for r in rows])
    out = {"command": "python benchmarks/latent_float16.py " + " ".join(sys.argv[1:]), "rows": rows,
           "mean_change": ch.mean(0).round(4).tolist(), "worst_change": ch.min(0).round(4).tolist(),
           "largest_abs_change": float(np.abs(ch).max())}
    with open(os.path.join(HERE, "results", f"{args.name}.json"), "w") as f:
        json.dump(out, f, indent=1)
    print(json.dumps({k: v for k, v in out.items() if k != "rows"}))


if __name__ == "__main__":
    main()
