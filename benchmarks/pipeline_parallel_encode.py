#!/usr/bin/env python
"""``brdfz encode|render|bench -j 2`` against ``-j 1``: wall time, and whether the outputs are the same.

    python benchmarks/pipeline_parallel_encode.py                 # encode 8 analytic MERL tables, default settings
    python benchmarks/pipeline_parallel_encode.py --fast          # --no-refine --no-correction --fraction 0.01
    python benchmarks/pipeline_parallel_encode.py --inputs ../shared/data/rgl/*.bsdf --limit 8
    python benchmarks/pipeline_parallel_encode.py --command render --limit 4   # a library of 4 latent entries
    python benchmarks/pipeline_parallel_encode.py --command bench --limit 3    # 3 tables, npf and pca-k3

Each run is the real CLI in a subprocess, timed from start to exit (process start, model load and
worker start-up included):

* encode: ``brdfz encode -q -j N -o OUT INPUTS``; the same output = byte-identical archives.
* render: ``brdfz render LIB -q -j N -o DIR --resolution 64 --spp 16`` of a library of the inputs
  (encoded once beforehand with --fast settings), each run with an empty render cache, so the
  latent entries' tables are decoded in every run as in a first render; the same output =
  byte-identical PNGs.
* bench: ``brdfz bench INPUTS -q -j N --methods npf,pca-k3 --pca-train analytic --resolution 64
  --lights 64 --json OUT``; the same output = the same report but for its timing columns, date
  and command.

Runs alternate -j 1 / -j N ``--repeat`` times; the report gives each run's seconds, the ratio of
medians, whether all outputs are the same, the CPU (lscpu) and the load (``uptime`` before and
after, ``top`` before), since a machine shared with other work changes the ratio. Writes
benchmarks/results/pipeline_parallel_<command>.json.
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
BENCH = ["--methods", "npf,pca-k3", "--pca-train", "analytic", "--resolution", "64", "--lights", "64"]


def output_key(command: str, out: str):
    """What must be the same for every -j: the archive's bytes, the PNGs' bytes, the untimed report."""
    if command == "render":
        return tuple((f, open(os.path.join(out, f), "rb").read()) for f in sorted(os.listdir(out)))
    if command == "bench":
        with open(out) as f:
            rep = json.load(f)
        untimed = [{k: v for k, v in row.items() if not k.endswith("_s")} for row in rep["results"]]
        return json.dumps([untimed, rep["notes"], rep["protocol"]], sort_keys=True)
    return open(out, "rb").read()


def sh(cmd: str) -> str:
    return subprocess.run(cmd, shell=True, capture_output=True, text=True).stdout.strip()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--inputs", nargs="*", help="Input files (default: the 8 analytic materials, tabulated).")
    ap.add_argument("--limit", type=int, default=8)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--fast", action="store_true", help="Cheap encodes: " + " ".join(FAST))
    ap.add_argument("--command", choices=["encode", "render", "bench"], default="encode")
    ap.add_argument("--out", default=None, help="Report (default: benchmarks/results/pipeline_parallel_<command>.json).")
    args = ap.parse_args()
    args.out = args.out or os.path.join(HERE, "results", f"pipeline_parallel_{args.command}.json")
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
    brdfz = [sys.executable, "-m", "brdfz.cli.main"]
    library = os.path.join(work, "lib.brdfz")
    if args.command == "render":
        res = subprocess.run(brdfz + ["encode", "-q", *FAST, "-o", library, *inputs], capture_output=True, text=True)
        if res.returncode != 0:
            sys.exit(f"encode of the library failed: {res.stderr.strip()}")

    def command(j: int, out: str) -> list:
        if args.command == "render":
            return brdfz + ["render", library, "-q", "-j", str(j), "-o", out, "--resolution", "64", "--spp", "16"]
        if args.command == "bench":
            return brdfz + ["bench", *inputs, "-q", "-j", str(j), *BENCH, "--json", out]
        return brdfz + ["encode", "-q", *extra, "-j", str(j), "-o", out, *inputs]

    load = {"uptime_before": sh("uptime"), "top_before": sh("top -bn1 | head -15")}
    times: dict = {1: [], args.jobs: []}
    digests = set()
    for r in range(args.repeat):
        for j in (1, args.jobs):
            out = os.path.join(work, f"j{j}-{r}" + {"encode": ".brdfz", "bench": ".json", "render": ""}[args.command])
            env = dict(os.environ, BRDFZ_CACHE=os.path.join(work, f"cache-j{j}-{r}"))
            t0 = time.perf_counter()
            res = subprocess.run(command(j, out), capture_output=True, text=True, env=env)
            dt = time.perf_counter() - t0
            if res.returncode != 0:
                sys.exit(f"{args.command} -j {j} failed: {res.stderr.strip()}")
            times[j].append(round(dt, 2))
            digests.add(output_key(args.command, out))
            print(f"-j {j}: {dt:.1f} s", file=sys.stderr)
    load["uptime_after"] = sh("uptime")
    ratio = statistics.median(times[1]) / statistics.median(times[args.jobs])
    settings = {"encode": extra or "default", "bench": BENCH,
                "render": ["--resolution", "64", "--spp", "16", "library encoded with", *FAST]}[args.command]
    doc = {"command": "python benchmarks/pipeline_parallel_encode.py " + " ".join(sys.argv[1:]),
           "inputs": [os.path.basename(p) for p in inputs], "settings": settings,
           "seconds": {f"-j {k}": v for k, v in times.items()}, "speedup": round(ratio, 2),
           "same_output": len(digests) == 1, "cpu": sh("lscpu | grep 'Model name'"),
           "cores": len(os.sched_getaffinity(0)), **load}
    os.makedirs(os.path.dirname(args.out), exist_ok=True)
    with open(args.out, "w") as f:
        json.dump(doc, f, indent=2)
    print(json.dumps({k: doc[k] for k in ("seconds", "speedup", "same_output", "cpu")}, indent=2))
    print(load["uptime_before"], "\n", load["uptime_after"])


if __name__ == "__main__":
    main()
