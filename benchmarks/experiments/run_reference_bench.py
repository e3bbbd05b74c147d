#!/usr/bin/env python
"""Reproduce the README's benchmark: reference corpus (held-out + training materials) and the 19 real
RGL .bsdf files, under the embedded default environment and the shared Grace and Uffizi light probes,
with every registered method. Protocol: benchmarks/PROTOCOL.md.

    python benchmarks/experiments/run_reference_bench.py                    # held-out + 20 training + 19 .bsdf
    python benchmarks/experiments/run_reference_bench.py --all-train        # every training material
    python benchmarks/experiments/run_reference_bench.py --only alum-bronze,paper_blue_rgb   # a quick check

Writes benchmarks/results/<YYYY-MM-DD>.json and .md (``--out-dir``, ``-f`` to overwrite) and prints
the summary table. Reference tables come from the cache (.cache/brdfz/reference, made by
``brdfz corpus materialize``); missing ones are materialized first (about 16 s each) unless
``--no-materialize``. The shared data (``$BRDFZ_SHARED`` or ../shared) is read, never copied.
"""

from __future__ import annotations

import argparse
import datetime
import os
import shlex
import sys
import time

# This script lives in benchmarks/experiments/; HERE is benchmarks/, where results/ is.
HERE = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.dirname(HERE))

from brdfz.bench.envmap import report_envmaps  # noqa: E402
from brdfz.bench.methods import BenchContext  # noqa: E402
from brdfz.bench.paths import shared_path  # noqa: E402
from brdfz.bench.report import markdown, text_table, to_json, write_plot, write_text  # noqa: E402
from brdfz.bench.runner import BenchOptions, Material, run_bench  # noqa: E402
from brdfz.corpus.cache import cache_dir  # noqa: E402
from brdfz.corpus.split import HELD_OUT, training_reference_names  # noqa: E402
from brdfz.errors import BrdfzError  # noqa: E402


def log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def sample_evenly(names, n):
    """A deterministic, spread-out sample of n names (every k-th of the sorted list)."""
    names = sorted(names)
    if n >= len(names):
        return names
    step = len(names) / n
    return [names[int(i * step)] for i in range(n)]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--train-sample", type=int, default=20, help="training materials to include (default 20)")
    ap.add_argument("--all-train", action="store_true", help="include every training material")
    ap.add_argument("--no-rgl", action="store_true", help="leave out the 19 real .bsdf files")
    ap.add_argument("--only", default="", help="comma-separated material names (reference or .bsdf stems)")
    ap.add_argument("--methods", default="all", help="as brdfz bench --methods (default all)")
    ap.add_argument("--pca-k", default="1,2,3,4,5")
    ap.add_argument("--resolution", type=int, default=128)
    ap.add_argument("--lights", type=int, default=512)
    ap.add_argument("--out-dir", default=os.path.join(HERE, "results"))
    ap.add_argument("--name", default=None, help="result file stem (default: today's date)")
    ap.add_argument("--no-materialize", action="store_true", help="skip reference tables that are not cached")
    ap.add_argument("--plot", action="store_true", help="also write <stem>.png (needs matplotlib)")
    ap.add_argument("-f", "--force", action="store_true", help="overwrite existing results")
    args = ap.parse_args(argv)

    from brdfz.corpus.reference import ReferenceModel, materialize

    try:
        model = ReferenceModel()
    except BrdfzError as e:
        log(f"error: {e}")
        return 1
    try:
        envmaps = report_envmaps()
    except BrdfzError as e:
        log(f"error: {e}")
        return 1
    rgl_dir = shared_path("data", "rgl")

    held = [n for n in model.names if n in HELD_OUT]
    train_all = training_reference_names(model.names)
    train = train_all if args.all_train else sample_evenly(train_all, args.train_sample)
    rgl = [] if args.no_rgl or rgl_dir is None else sorted(
        os.path.join(rgl_dir, f) for f in os.listdir(rgl_dir) if f.endswith(".bsdf"))
    only = {s.strip() for s in args.only.split(",") if s.strip()}
    if only:
        known = set(held) | set(train_all) | {os.path.splitext(os.path.basename(p))[0] for p in rgl}
        unknown = only - known
        if unknown:
            log(f"error: unknown material(s): {', '.join(sorted(unknown))}")
            return 1
        held = [n for n in held if n in only]
        train = [n for n in train_all if n in only]
        rgl = [p for p in rgl if os.path.splitext(os.path.basename(p))[0] in only]

    folder = cache_dir("reference")
    materials = []
    for split, names in (("held-out", held), ("train", train)):
        for n in names:
            path = os.path.join(folder, f"{n}.binary")
            if not os.path.isfile(path):
                if args.no_materialize:
                    log(f"skipping {n}: not cached")
                    continue
                log(f"materializing {n} into the cache ...")
                materialize([n], folder, model)
            materials.append(Material(n, "merl", path, split))
    for p in rgl:
        materials.append(Material(os.path.splitext(os.path.basename(p))[0], "rgl", p, "rgl"))
    if rgl_dir is None and not args.no_rgl:
        log("note: shared RGL folder not found: no .bsdf materials")
    if not materials:
        log("error: no materials")
        return 1

    stem = args.name or datetime.date.today().isoformat()
    os.makedirs(args.out_dir, exist_ok=True)
    outs = {ext: os.path.join(args.out_dir, f"{stem}.{ext}") for ext in ("json", "md", "png")}
    for ext in ("json", "md"):
        if os.path.exists(outs[ext]) and not args.force:
            log(f"error: {outs[ext]} exists (use -f or --name)")
            return 1

    command = "python benchmarks/experiments/run_reference_bench.py " + " ".join(shlex.quote(a) for a in (argv or sys.argv[1:]))
    ctx = BenchContext(pca_k=tuple(int(k) for k in args.pca_k.split(",")), log=log, verbose=1,
                       options={"pca_train": "auto"})
    t0 = time.perf_counter()
    report = run_bench(materials, envmaps, [args.methods], ctx,
                       BenchOptions(args.resolution, args.lights), progress=log, command=command.strip())
    report["wall_s"] = round(time.perf_counter() - t0, 1)
    write_text(outs["json"], to_json(report), force=True)
    write_text(outs["md"], markdown(report), force=True)
    if args.plot and not write_plot(report, outs["png"], force=True):
        log("note: matplotlib is not installed: no plot")
    print(text_table(report), end="")
    log(f"wrote {outs['json']} and {outs['md']} ({report['wall_s']} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
