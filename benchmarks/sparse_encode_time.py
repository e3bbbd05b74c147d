#!/usr/bin/env python
"""Wall time of ``brdfz encode measured.csv`` for a sample list, a fresh process each run.

    python benchmarks/sparse_encode_time.py --rows 100 --repeats 5 --out benchmarks/results/DATE-sparse-encode-time.json

The CSVs are what a user would write after measuring ``brdfz plan N``: the plan's directions with
f_r evaluated there on real materials (NBRDF tables and RGL files from ``../shared``; the demo's
RGL file when those are missing). Each run is ``brdfz encode -q -f x.csv -o x.brdfz`` (the
installed command) in a new process, so the time includes Python's start, the imports and the model's load, as a user
sees it. Runs of the materials alternate, so a change of the machine's speed spreads over all.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, ".."))
sys.path.insert(0, HERE)

from brdfz.bench.runner import machine_info  # noqa: E402

DEFAULT_MATERIALS = ("brass", "blue-fabric", "specular-black-phenolic", "satin_purple_rgb", "vch_golden_yellow_rgb")


def samplers(names):
    from brdfz.bench.paths import shared_path
    from brdfz.corpus.nbrdf import NbrdfFits
    from brdfz.formats.rgl import RglBsdf

    out = {}
    rgl_dir = shared_path("data", "rgl")
    fits = None
    for name in names:
        if name.endswith("_rgb"):
            path = os.path.join(rgl_dir, name + ".bsdf") if rgl_dir else None
            if not path or not os.path.isfile(path):
                path = os.path.join(HERE, "..", "brdfz", "demo", "aurora_white_rgb.bsdf")
                name = "aurora_white_rgb"
            out[name] = RglBsdf.from_file(path).eval_rusinkiewicz
        else:
            fits = fits or NbrdfFits()
            out[name] = (lambda a, b, c, _n=name: fits.eval_fr(_n, a, b, c))
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--rows", type=int, default=100)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--materials", default=",".join(DEFAULT_MATERIALS))
    ap.add_argument("--out", default=None)
    args = ap.parse_args()
    from sparse_acquisition import measured_csv

    from brdfz.plan import plan_rows
    from brdfz.runtime.model import NPRuntime

    rows = plan_rows(args.rows, NPRuntime())[1]
    tmp = tempfile.mkdtemp(prefix="brdfz-sparse-time-")
    files = {}
    for name, sampler in samplers(args.materials.split(",")).items():
        files[name] = os.path.join(tmp, f"{name}.csv")
        with open(files[name], "wb") as f:
            f.write(measured_csv(rows, sampler))
    command = shutil.which("brdfz")
    if command is None:
        sys.exit("needs the brdfz command on PATH (pip install -e .)")
    times = {name: [] for name in files}
    load = [os.getloadavg()[0]]
    for rep in range(args.repeats):
        for name, path in files.items():
            t = time.perf_counter()
            r = subprocess.run([command, "encode", "-q", "-f", path, "-o", path[:-4] + ".brdfz"],
                               capture_output=True, text=True)
            dt = time.perf_counter() - t
            if r.returncode != 0:
                sys.exit(f"{name}: brdfz encode failed: {r.stderr.strip()}")
            times[name].append(round(dt, 3))
            print(f"{name:26s} run {rep + 1}: {dt:.2f} s", file=sys.stderr, flush=True)
        load.append(os.getloadavg()[0])
    allt = [t for v in times.values() for t in v]
    out = {"date": datetime.date.today().isoformat(), "machine": machine_info(),
           "command": "python benchmarks/sparse_encode_time.py " + " ".join(sys.argv[1:]),
           "rows": args.rows, "repeats": args.repeats, "load_average_1min": [round(v, 2) for v in load],
           "seconds": times,
           "summary": {"median_s": round(float(np.median(allt)), 3), "max_s": round(float(max(allt)), 3),
                       "per_material_median_s": {k: round(float(np.median(v)), 3) for k, v in times.items()}}}
    text = json.dumps(out, indent=1)
    if args.out:
        with open(args.out, "w") as f:
            f.write(text + "\n")
    print(json.dumps(out["summary"], indent=1))


if __name__ == "__main__":
    main()
