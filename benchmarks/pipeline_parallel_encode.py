#!/usr/bin/env python
"""``brdfz encode -j 2`` against ``-j 1`` on 8 latent inputs: wall time, and the archives' bytes.

    python benchmarks/pipeline_parallel_encode.py                 # 8 analytic MERL tables, default settings
    python benchmarks/pipeline_parallel_encode.py --fast          # --no-refine --no-correction --fraction 0.01
    python benchmarks/pipeline_parallel_encode.py --inputs ../shared/data/rgl/*.bsdf --limit 8

Each run is the real CLI in a subprocess (``brdfz encode -q -j N -o OUT INPUTS``), timed from start
to exit (process start, model load and worker start-up included). Runs alternate -j 1 / -j N
``--repeat`` times; the report gives each run's seconds, the ratio of medians, whether all archives
are byte-identical, the CPU (lscpu) and the load (``uptime`` before and after, ``top`` before), since
a machine shared with other work changes the ratio. Writes benchmarks/results/pipeline_parallel_encode.json.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
FAST = ["--no-refine", "--no-correction", "--fraction", "0.01"]


def sh(cmd: str) -> str:
    return subprocess.run(cmd, shell=True, capture_output=True, text=True).stdout.strip()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--inputs", nargs="*", help="Input files (default: the 8 analytic materials, tabulated).")
    ap.add_argument("--limit", type=int, default=8)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--fast", action="store_true", help="Cheap encodes: " + " ".join(FAST))
    ap.add_argument("--out", default=os.path.join(HERE, "results", "pipeline_parallel_encode.json"))
    args = ap.parse_args()
    work = tempfile.mkdtemp(prefix="brdfz-parallel-")
    if args.inputs:
        inputs = []
        for p in args.inputs[:args.limit]:
            link = os.path.join(work, os.path.basename(p))
            os.symlink(os.path.abspath(p), link)
            inputs.append(link)
    else:
        sys.path.insert(0, ROOT)
        from brdfz.corpus.analytic import ANALYTIC_MATERIALS, materialize_analytic

        names = list(ANALYTIC_MATERIALS)[:args.limit]
        materialize_analytic(work, names=names)
        inputs = [os.path.join(work, n + ".binary") for n in names]
    extra = FAST if args.fast else []
    load = {"uptime_before": sh("uptime"), "top_before": sh("top -bn1 | head -15")}
    times: dict = {1: [], args.jobs: []}
    digests = set()
    for r in range(args.repeat):
        for j in (1, args.jobs):
            out = os.path.join(work, f"j{j}-{r}.brdfz")
            cmd = [sys.executable, "-m", "brdfz.cli.main", "encode", "-q", *extra, "-j", str(j), "-o", out, *inputs]
            t0 = time.perf_counter()
            res = subprocess.run(cmd, capture_output=True, text=True)
            dt = time.perf_counter() - t0
            if res.returncode != 0:
                sys.exit(f"encode -j {j} failed: {res.stderr.strip()}")
            times[j].append(round(dt, 2))
            digests.add(open(out, "rb").read())
            print(f"-j {j}: {dt:.1f} s", file=sys.stderr)
    load["uptime_after"] = sh("uptime")
    ratio = statistics.median(times[1]) / statistics.median(times[args.jobs])
    doc = {"command": "python benchmarks/pipeline_parallel_encode.py " + " ".join(sys.argv[1:]),
           "inputs": [os.path.basename(p) for p in inputs], "settings": extra or "default",
           "seconds": {f"-j {k}": v for k, v in times.items()}, "speedup": round(ratio, 2),
           "byte_identical": len(digests) == 1, "cpu": sh("lscpu | grep 'Model name'"),
           "cores": len(os.sched_getaffinity(0)), **load}
    os.makedirs(os.path.dirname(args.out), exist_ok=True)
    with open(args.out, "w") as f:
        json.dump(doc, f, indent=2)
    print(json.dumps({k: doc[k] for k in ("seconds", "speedup", "byte_identical", "cpu")}, indent=2))
    print(load["uptime_before"], "\n", load["uptime_after"])


if __name__ == "__main__":
    main()
