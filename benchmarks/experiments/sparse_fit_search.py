#!/usr/bin/env python
"""How often the sparse fit's search finds the right basin: the development materials encoded
from 20-1,000 planned (the shipped plan) and random directions, the fit's energy and the PSNR of
its decoded table.

    python benchmarks/experiments/sparse_fit_search.py --out benchmarks/results/DATE-sparse-fit-search.json

Only the materials set aside for developing the sparse encoder (``DEV_NBRDF``, ``DEV_RGL`` of
benchmarks/sparse_acquisition.py), so that choosing the search's settings here leaves the
benchmark's materials unseen. Run it at two commits to compare two searches. PSNR: spheres by
``brdfz.bench.render`` under the three report environments at 64x64 and 128 lights (a quicker
version of the benchmark's 128x128, 512 lights), the mean of the three.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", ".."))
sys.path.insert(0, os.path.join(HERE, ".."))

from sparse_acquisition import DEV_NBRDF, DEV_RGL, Scorer, measured_csv, random_rows  # noqa: E402

from brdfz.archive import LatentEntry  # noqa: E402
from brdfz.archive.correction import correction_block  # noqa: E402
from brdfz.bench.envmap import report_envmaps  # noqa: E402
from brdfz.bench.paths import shared_path  # noqa: E402
from brdfz.bench.render import LitSphere  # noqa: E402
from brdfz.bench.runner import machine_info  # noqa: E402
from brdfz.corpus.nbrdf import NbrdfFits  # noqa: E402
from brdfz.formats.rgl import RglBsdf  # noqa: E402
from brdfz.formats.samples import read_samples  # noqa: E402
from brdfz.plan import plan_rows  # noqa: E402
from brdfz.runtime.entry_table import decode_entry  # noqa: E402
from brdfz.runtime.model import NPRuntime  # noqa: E402
from brdfz.runtime.sparse import fit_sparse_latent  # noqa: E402


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--counts", default="20,50,100,400,1000")
    ap.add_argument("--only", default=",".join(DEV_NBRDF + DEV_RGL))
    ap.add_argument("--out", default=None)
    args = ap.parse_args()
    counts = [int(c) for c in args.counts.split(",")]
    rt, fits = NPRuntime(), NbrdfFits()
    scenes = [LitSphere(e, 64, 128) for e in report_envmaps()]
    rows, fit_s = [], 0.0
    tmp = os.path.join(os.environ.get("TMPDIR", "/tmp"), f"sparse-fit-search-{os.getpid()}.csv")
    for name in args.only.split(","):
        if name.endswith("_rgb"):
            bsdf = RglBsdf.from_file(shared_path("data", "rgl", name + ".bsdf"))
            ref, sampler = bsdf.to_merl_table(), bsdf.eval_rusinkiewicz
        else:
            ref, sampler = fits.table(name), (lambda a, b, c, _n=name: fits.eval_fr(_n, a, b, c))
        scorer = Scorer(ref, scenes)
        for n in counts:
            for kind in ("planned", "random"):
                dirs = plan_rows(n, rt)[1] if kind == "planned" else random_rows(n, n)
                with open(tmp, "wb") as f:
                    f.write(measured_csv(dirs, sampler))
                t = time.perf_counter()
                fit = fit_sparse_latent(rt, read_samples(tmp))
                fit_s += time.perf_counter() - t
                entry = LatentEntry(name, fit.z, rt.sha256, rt.name, {}, correction=correction_block(None, fit.mean_cos))
                ps = scorer.psnrs(decode_entry(entry, runtime=rt))
                rows.append({"material": name, "n": n, "directions": kind, "psnr": ps,
                             "psnr_mean": round(float(np.mean(list(ps.values()))), 2),
                             "energy": round(fit.energy, 1), "start": fit.start, "mean_cos": fit.mean_cos})
                print(name, n, kind, rows[-1]["psnr_mean"], rows[-1]["energy"], fit.start, file=sys.stderr, flush=True)
    os.remove(tmp)
    summary = {kind: {str(n): round(float(np.mean([r["psnr_mean"] for r in rows if r["n"] == n and r["directions"] == kind])), 2)
                      for n in counts} for kind in ("planned", "random")}
    out = {"date": datetime.date.today().isoformat(), "machine": machine_info(),
           "command": "python benchmarks/experiments/sparse_fit_search.py " + " ".join(sys.argv[1:]),
           "rows": rows, "summary": summary, "fit_seconds": round(fit_s, 1)}
    if args.out:
        with open(args.out, "w") as f:
            f.write(json.dumps(out, indent=1) + "\n")
    print(json.dumps(summary, indent=1))


if __name__ == "__main__":
    main()
