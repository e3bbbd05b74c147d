#!/usr/bin/env python
"""Storage sizes of format 2.0 from real files made by the real CLI (issue 12's targets, spec §18).

    BRDFZ_THREADS=1 python benchmarks/archive_sizes.py            # 40 NBRDF MERL tables + 19 RGL files
    python benchmarks/archive_sizes.py --no-refine --no-correction   # plain latent entries
    python benchmarks/archive_sizes.py --limit 5 --no-refine      # a quick look

1. ``brdfz encode`` (default settings: latent mode, float16 latent, compact metadata) of every input,
   one .brdfz per input (inputs are symlinked into a work folder, so that their names are the
   entry names); to reach a 100-entry library, the first inputs are encoded a second time with
   ``--seed 1`` under the name ``<name>-s1``;
2. ``brdfz add`` of those files into one library, then of one ``--embed-model`` file (the model
   counted once);
3. the same single-file encode with ``--metadata full``, for comparison.

Reports single-file sizes (all, and those with a 10-20 character name), the library's bytes per
entry beyond the entry's name, with and without the embedded model, and writes
``benchmarks/results/<name>.json`` and ``.md``.
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, ROOT)

from brdfz.bench.paths import shared_path  # noqa: E402
from brdfz.corpus.cache import cache_dir  # noqa: E402


def log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def brdfz(*args, cwd=None) -> str:
    cmd = [sys.executable, "-m", "brdfz.cli.main", *map(str, args)]
    r = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True)
    if r.returncode:
        raise SystemExit(f"{shlex.join(cmd)} failed: {r.stderr.strip()}")
    return r.stdout


def inputs() -> list[str]:
    out = []
    nb = cache_dir("nbrdf")
    out += sorted(os.path.join(nb, f) for f in os.listdir(nb) if f.endswith(".binary"))
    rgl = shared_path("data", "rgl")
    if rgl:
        out += sorted(os.path.join(rgl, f) for f in os.listdir(rgl) if f.endswith(".bsdf"))
    return out


def _plain(lib: dict) -> float:
    """Bytes per entry beyond its name over the entries without a correction block: their records
    and the header shared by all entries."""
    plain = [r for r in lib["records"] if not r["correction"]]
    return sum(r["bytes"] - len(r["entry"].encode()) for r in plain) / len(plain) + lib["header_bytes"] / lib["entries"]


def summarize(work: str, args, n_inputs: int, t0: float) -> dict:
    """The sizes of the files in a work folder of this script (seed0/, seed1/, full/, emb/,
    library.brdfz, library-embedded.brdfz)."""
    a, b, full = (os.path.join(work, d) for d in ("seed0", "seed1", "full"))
    singles = sorted(os.path.join(d, f) for d in (a, b) for f in os.listdir(d) if f.endswith(".brdfz"))
    lib, lib_emb = os.path.join(work, "library.brdfz"), os.path.join(work, "library-embedded.brdfz")
    if True:
        fulls = sorted(os.path.join(full, f) for f in os.listdir(full) if f.endswith(".brdfz"))

        def info(p):
            return json.loads(brdfz("info", p, "--json"))

        single = []
        for p in singles:
            e = info(p)["entries"][0]
            single.append({"entry": e["name"], "bytes": os.path.getsize(p),
                           "correction": (e.get("correction") or {}).get("kind")})
        single_full = [{"entry": info(p)["entries"][0]["name"], "bytes": os.path.getsize(p)} for p in fulls]
        li, le = info(lib), info(lib_emb)
        names = sum(len(e["name"].encode()) for e in li["entries"])
        model_record = next(e["size_bytes"] for e in le["entries"] if e["kind"] == "model")
        lat_e = [e for e in le["entries"] if e["kind"] == "latent"]
        names_e = sum(len(e["name"].encode()) for e in lat_e)
        # the model's JSON metadata (its conventions) is in the header's metadata block: count it
        # with the model; latents' compact metadata is in their records
        header_lib = li["file_bytes"] - sum(e["size_bytes"] for e in li["entries"])
        header_emb = le["file_bytes"] - sum(e["size_bytes"] for e in le["entries"])
        model_bytes = model_record + max(0, header_emb - header_lib)
        mid = [r for r in single if 10 <= len(r["entry"]) <= 20 and not r["correction"]]
        report = {
            "command": "python benchmarks/archive_sizes.py " + " ".join(map(shlex.quote, sys.argv[1:])),
            "format_version": li["format_version"], "inputs": n_inputs, "refine": not args.no_refine,
            "correction": not getattr(args, "no_correction", False),
            "single_files": single, "single_files_full_metadata": single_full,
            "single_max": max(r["bytes"] for r in single),
            "single_10_20_chars": {"n": len(mid), "max": max((r["bytes"] for r in mid), default=None),
                                   "mean": sum(r["bytes"] for r in mid) / max(1, len(mid))},
            "single_full_mean": sum(r["bytes"] for r in single_full) / len(single_full),
            "library": {"entries": li["entry_count"], "file_bytes": li["file_bytes"], "name_bytes": names,
                        "bytes_per_entry_beyond_name": (li["file_bytes"] - names) / li["entry_count"],
                        "header_bytes": header_lib,
                        "records": [{"entry": e["name"], "bytes": e["size_bytes"],
                                     "correction": (e.get("correction") or {}).get("kind")} for e in li["entries"]]},
            "library_embedded_model": {
                "entries": le["entry_count"], "file_bytes": le["file_bytes"], "model_entry_bytes": model_record,
                "model_bytes_with_metadata": model_bytes,
                "latent_bytes_per_entry_beyond_name": (le["file_bytes"] - model_bytes - names_e) / len(lat_e)},
            "seconds": round(time.perf_counter() - t0, 1),
        }
    return report


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--limit", type=int, default=0, help="use only the first N inputs")
    ap.add_argument("--library", type=int, default=100, help="entries of the library (default 100)")
    ap.add_argument("--no-refine", action="store_true", help="encode with --no-refine (faster; no check_psnr estimate)")
    ap.add_argument("--no-correction", action="store_true",
                    help="encode with --no-correction: plain latent entries, the issue's 30-byte target")
    ap.add_argument("--name", default="2026-12-16-archive-sizes")
    ap.add_argument("--out-dir", default=os.path.join(HERE, "results"))
    ap.add_argument("--summarize", metavar="WORK_DIR", default=None,
                    help="only report on the files of an earlier run's work folder (no encoding)")
    ap.add_argument("--made-by", default=None, help="with --summarize: the command that made WORK_DIR")
    ap.add_argument("-f", "--force", action="store_true")
    args = ap.parse_args(argv)
    if args.summarize:
        report = summarize(args.summarize, args, -1, time.perf_counter())
        report["work_dir_made_by"] = args.made_by
        return write_report(report, args)
    srcs = inputs()[: args.limit or None]
    if not srcs:
        log("error: no inputs (.cache/brdfz/nbrdf: brdfz corpus materialize --nbrdf; ../shared/data/rgl)")
        return 1
    stem = os.path.join(args.out_dir, args.name)
    if os.path.exists(stem + ".json") and not args.force:
        log(f"error: {stem}.json exists (use -f)")
        return 1
    extra = (["--no-refine"] if args.no_refine else []) + (["--no-correction"] if args.no_correction else [])
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as work:
        a, b, full = (os.path.join(work, d) for d in ("seed0", "seed1", "full"))
        for d in (a, b, full):
            os.makedirs(d)
        for s in srcs:
            os.symlink(s, os.path.join(a, os.path.basename(s)))
            os.symlink(s, os.path.join(full, os.path.basename(s)))
        again = srcs[: max(0, args.library - len(srcs))]
        for s in again:
            stem_, ext = os.path.splitext(os.path.basename(s))
            os.symlink(s, os.path.join(b, f"{stem_}-s1{ext}"))
        log(f"encoding {len(srcs)} inputs (+{len(again)} with --seed 1) ...")
        brdfz("encode", "-q", *extra, *sorted(os.path.join(a, f) for f in os.listdir(a)))
        if again:
            brdfz("encode", "-q", "--seed", "1", *extra, *sorted(os.path.join(b, f) for f in os.listdir(b)))
        singles = sorted(os.path.join(d, f) for d in (a, b) for f in os.listdir(d) if f.endswith(".brdfz"))
        lib = os.path.join(work, "library.brdfz")
        brdfz("add", lib, *singles[: args.library])
        first = srcs[0]
        emb_dir = os.path.join(work, "emb")
        os.makedirs(emb_dir)
        os.symlink(first, os.path.join(emb_dir, "embedded-" + os.path.basename(first)))
        brdfz("encode", "-q", "--embed-model", *extra, os.path.join(emb_dir, "embedded-" + os.path.basename(first)))
        emb_file = next(os.path.join(emb_dir, f) for f in os.listdir(emb_dir) if f.endswith(".brdfz"))
        lib_emb = os.path.join(work, "library-embedded.brdfz")
        brdfz("add", lib_emb, *singles[: args.library - 1], emb_file)
        log("full metadata ...")
        brdfz("encode", "-q", "--metadata", "full", *extra, *sorted(os.path.join(full, f) for f in os.listdir(full)))
        report = summarize(work, args, len(srcs), t0)
    return write_report(report, args)


def write_report(report: dict, args) -> int:
    stem = os.path.join(args.out_dir, args.name)
    li, le = report["library"], report["library_embedded_model"]
    single = report["single_files"]
    mid = [r for r in single if 10 <= len(r["entry"]) <= 20 and not r["correction"]]
    model_bytes = le["model_bytes_with_metadata"]
    os.makedirs(args.out_dir, exist_ok=True)
    with open(stem + ".json", "w") as f:
        json.dump(report, f, indent=1)
    lines = [f"# Archive sizes, format {report['format_version']} (`{report['command']}`)", "",
             "| what | bytes |", "|---|---:|",
             f"| single latent file, largest of {len(single)} | {report['single_max']} |",
             f"| single latent file without a correction block, name of 10-20 characters ({len(mid)} files): largest / mean | "
             f"{report['single_10_20_chars']['max']} / {report['single_10_20_chars']['mean']:.1f} |",
             f"| single latent file with --metadata full, mean | {report['single_full_mean']:.1f} |",
             f"| {li['entries']}-entry library: file | {li['file_bytes']:,} |",
             f"| per entry beyond its name | {report['library']['bytes_per_entry_beyond_name']:.2f} |",
             f"| per entry beyond its name, entries without a correction block | {_plain(report['library']):.2f} |",
             f"| the same with --embed-model: file | {le['file_bytes']:,} (model entry and its metadata {model_bytes:,}) |",
             f"| per latent entry beyond its name, model counted once | "
             f"{report['library_embedded_model']['latent_bytes_per_entry_beyond_name']:.2f} |", ""]
    with open(stem + ".md", "w") as f:
        f.write("\n".join(lines))
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
