#!/usr/bin/env python
"""mainNet storage dtypes side by side: float16 (today's default) against the quantization-aware
int8 variants, on the 19 real RGL files and the 40 NBRDF MERL tables, under the embedded default
environment and the shared Grace and Uffizi light probes (the bench renderer of brdfz/bench).

    BRDFZ_THREADS=1 python benchmarks/mainnet_quantization.py            # all 59 materials
    python benchmarks/mainnet_quantization.py --only aniso_morpho_melenaus_rgb,blue-acrylic
    python benchmarks/mainnet_quantization.py --sizes benchmarks/results/2026-12-16-mainnet-quantization

Every variant is the real encode path (``brdfz encode --mode mainnet --dtype D``): the same latent
and hyperNet start, fine-tuned with the last steps through the storage rounding
(``brdfz.runtime.mainnet.finetune``). Variants:

- ``float16``: every tensor float16 (4,518 payload bytes for 4-16-32-32-16-3);
- ``int8``: every tensor int8, one float32 scale per tensor (2,299 bytes);
- ``mixed``: the first and the last layer float16, the matrices between them int8 with a float16
  scale per column, all biases float16 (2,630 bytes);
- ``mixed8``: the first layer float16, every other matrix int8 with a float16 scale per column,
  the hidden biases int8 with one float16 scale each, the output bias float16 (2,514 bytes).

The quantized variants continue the float16 fit through their rounding and keep the checkpoint
that renders best under the generated FIT and CHECK environments (``brdfz.runtime.mainnet.quantized``).

Writes ``<stem>.json`` / ``<stem>.md`` (the bench report and a side-by-side table: bytes, PSNR per
environment, loss against float16 per material) and ``<stem>/<variant>.brdfz`` (every entry made,
so that sizes can be recomputed under another archive format: ``--sizes <stem>``).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shlex
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.dirname(HERE))

from brdfz.bench.envmap import report_envmaps  # noqa: E402
from brdfz.errors import BrdfzError  # noqa: E402
from brdfz.bench.methods import BenchContext, register_method  # noqa: E402
from brdfz.bench.ours import Mainnet  # noqa: E402
from brdfz.bench.paths import shared_path  # noqa: E402
from brdfz.bench.report import markdown, to_json, write_text  # noqa: E402
from brdfz.bench.runner import BenchOptions, Material, run_bench  # noqa: E402
from brdfz.corpus.cache import cache_dir  # noqa: E402

VARIANTS = ("float16", "int8", "mixed", "mixed8")
ENTRIES: dict = {v: [] for v in VARIANTS}


def log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def _variant(dtype: str):
    class Variant(Mainnet):
        name = f"mainnet-{dtype}"
        description = f"brdfz mainnet mode, {dtype} storage"

        def encode_settings(self):
            s = super().encode_settings()
            s.mainnet_dtype = dtype
            return s

        def encode(self, table):
            enc = super().encode(table)
            ENTRIES[dtype].append(enc.payload)
            return enc

    return Variant


for _d in VARIANTS:
    register_method(f"mainnet-{_d}", _variant(_d), description=f"mainnet {_d}", default=False)


def side_by_side(report: dict, sizes: dict | None = None) -> tuple[list[dict], str]:
    envs = [e["name"] for e in report["envmaps"]] if "envmaps" in report else None
    rows = [r for r in report["results"] if "error" not in r]
    envs = envs or sorted(rows[0]["psnr"])
    by = {(r["material"], r["method"]): r for r in rows}
    mats = sorted({r["material"] for r in rows})
    base = "mainnet-float16"
    out = []
    for v in VARIANTS:
        m = f"mainnet-{v}"
        have = [k for k in mats if (k, m) in by and (k, base) in by]
        if not have:
            continue
        nbytes = [sizes[v][k] if sizes else by[(k, m)]["bytes"] for k in have]
        mean_psnr = {e: float(np.mean([by[(k, m)]["psnr"][e] for k in have])) for e in envs}
        loss = [float(np.mean([by[(k, base)]["psnr"][e] - by[(k, m)]["psnr"][e] for e in envs])) for k in have]
        out.append({"variant": v, "n": len(have), "bytes_mean": float(np.mean(nbytes)),
                    "bytes_max": int(max(nbytes)), "psnr": mean_psnr,
                    "psnr_mean": float(np.mean(list(mean_psnr.values()))),
                    "loss_vs_float16_mean": float(np.mean(loss)), "loss_vs_float16_max": float(max(loss)),
                    "loss_vs_float16_by_split": {
                        s: float(np.mean([l for k, l in zip(have, loss) if _split(report, k) == s]))
                        for s in sorted({_split(report, k) for k in have})}})
    lines = ["| variant | n | bytes (mean) | bytes (max) | " + " | ".join(f"PSNR {e}" for e in envs)
             + " | mean PSNR | loss vs float16 (mean) | loss (worst material) |",
             "|---|---:|---:|---:|" + "---:|" * len(envs) + "---:|---:|---:|"]
    for r in out:
        lines.append(f"| {r['variant']} | {r['n']} | {r['bytes_mean']:,.0f} | {r['bytes_max']:,} | "
                     + " | ".join(f"{r['psnr'][e]:.2f}" for e in envs)
                     + f" | {r['psnr_mean']:.2f} | {r['loss_vs_float16_mean']:+.3f} dB | "
                     f"{r['loss_vs_float16_max']:+.3f} dB |")
    return out, "\n".join(lines) + "\n"


def _split(report, material):
    for m in report.get("materials", []):
        if m.get("name") == material:
            return m.get("split", "?")
    return "?"


def entry_sizes_of(folder: str) -> dict:
    """{variant: {material: bytes}} of the saved entries, under the current archive writer."""
    from brdfz.archive import read_archive
    from brdfz.archive.sizes import standalone_size
    from brdfz.archive.storage import stored_form

    out = {}
    for v in VARIANTS:
        path = os.path.join(folder, f"{v}.brdfz")
        if os.path.isfile(path):
            out[v] = {e.name: standalone_size(stored_form(e)) for e in read_archive(path).entries}
    return out


def _model_with_hypernet() -> str | None:
    from brdfz.runtime.model import NPRuntime

    rt = NPRuntime()
    if rt.has("hypernet"):
        return None
    return os.path.join(os.path.dirname(HERE), "brdfz", "models", "npbrdf")


_LINE = re.compile(r"\[\d+/\d+\] (\S+): mainnet-(\S+)\s+default ([\d.]+) grace ([\d.]+) uffizi ([\d.]+)\s+rmse ([\d.]+)")


def _db(v) -> str:
    return "-" if v is None else f"{v:+.3f}"


def merge_logs(specs, stem: str, force: bool) -> int:
    """Per-material rendering PSNR of each variant from bench progress lines (2 decimals), paired
    with float16 on the materials both have; mean / median / worst loss, and by source."""
    rows: dict = {}
    for spec in specs:
        path, _, renames = spec.partition("=")
        rename = dict(r.split(":", 1) for r in renames.split(",") if r)
        for line in open(path):
            m = _LINE.search(line)
            if m:
                name, variant = m[1], rename.get(m[2], m[2])
                rows.setdefault(name, {})[variant] = [float(m[3]), float(m[4]), float(m[5])]
    variants = sorted({v for r in rows.values() for v in r if v != "float16"})
    out = []
    for v in variants:
        mats = sorted(k for k, r in rows.items() if v in r and "float16" in r)
        loss = {k: float(np.mean(np.subtract(rows[k]["float16"], rows[k][v]))) for k in mats}
        rgl = [loss[k] for k in mats if k.endswith("_rgb")]
        merl = [loss[k] for k in mats if not k.endswith("_rgb")]
        out.append({"variant": v, "n": len(mats), "n_rgl": len(rgl), "n_merl": len(merl),
                    "psnr_float16": [float(np.mean([rows[k]["float16"][e] for k in mats])) for e in range(3)],
                    "psnr": [float(np.mean([rows[k][v][e] for k in mats])) for e in range(3)],
                    "loss_mean": float(np.mean(list(loss.values()))), "loss_median": float(np.median(list(loss.values()))),
                    "loss_max": max(loss.values()), "worst": max(loss, key=loss.get),
                    "loss_mean_rgl": float(np.mean(rgl)) if rgl else None,
                    "loss_mean_merl": float(np.mean(merl)) if merl else None, "loss": loss})
    lines = ["| variant | materials (RGL + MERL) | PSNR float16 (default / Grace / Uffizi) | PSNR variant | "
             "loss vs float16: mean | median | worst (material) | mean RGL | mean MERL |",
             "|---|---:|---|---|---:|---:|---|---:|---:|"]
    for r in out:
        f = " / ".join(f"{x:.2f}" for x in r["psnr_float16"])
        p = " / ".join(f"{x:.2f}" for x in r["psnr"])
        lines.append(f"| {r['variant']} | {r['n']} ({r['n_rgl']} + {r['n_merl']}) | {f} | {p} | "
                     f"{r['loss_mean']:+.3f} dB | {r['loss_median']:+.3f} | {r['loss_max']:+.2f} ({r['worst']}) | "
                     f"{_db(r['loss_mean_rgl'])} | {_db(r['loss_mean_merl'])} |")
    for ext in (".json", ".md"):
        if os.path.exists(stem + ext) and not force:
            log(f"error: {stem + ext} exists (use -f)")
            return 1
    write_text(stem + ".json", json.dumps({"logs": specs, "variants": out}, indent=1), force=True)
    write_text(stem + ".md", "\n".join(lines) + "\n", force=True)
    print("\n".join(lines))
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--only", default="", help="comma-separated material names")
    ap.add_argument("--model", default=None,
                    help="model folder with a hypernet.onnx (default: the shipped default model if it has "
                         "one, else brdfz/models/npbrdf)")
    ap.add_argument("--variants", default=",".join(VARIANTS), help="dtypes to run (float16 is the baseline)")
    ap.add_argument("--resolution", type=int, default=128)
    ap.add_argument("--lights", type=int, default=512)
    ap.add_argument("--out-dir", default=os.path.join(HERE, "results"))
    ap.add_argument("--name", default="2026-12-16-mainnet-quantization")
    ap.add_argument("--sizes", metavar="STEM", default=None,
                    help="recompute the side-by-side table of an earlier run (its saved entries) with "
                         "the current archive format, without encoding anything")
    ap.add_argument("--merge-logs", nargs="+", metavar="LOG[=OLD:NEW,...]", default=None,
                    help="side-by-side table from the progress logs of earlier runs (=OLD:NEW renames a "
                         "variant of that log, e.g. run1.log=mixed:mixed-v1), written to <name>.md/.json")
    ap.add_argument("-f", "--force", action="store_true")
    args = ap.parse_args(argv)
    if args.merge_logs:
        return merge_logs(args.merge_logs, os.path.join(args.out_dir, args.name), args.force)

    if args.sizes:
        stem = args.sizes[:-5] if args.sizes.endswith(".json") else args.sizes
        with open(stem + ".json") as f:
            report = json.load(f)
        sizes = entry_sizes_of(stem)
        rows, table = side_by_side(report, sizes)
        report["side_by_side"] = rows
        report["side_by_side_sizes"] = "standalone .brdfz file of one entry under the current writer"
        write_text(stem + ".json", to_json(report), force=True)
        with open(stem + ".md") as f:
            md = f.read().split("\n## Side by side")[0]
        write_text(stem + ".md", md + "\n## Side by side (file sizes: one-entry archives, current format)\n\n"
                   + table, force=True)
        print(table, end="")
        return 0

    try:
        envmaps = report_envmaps()
    except BrdfzError as e:
        log(f"error: {e}")
        return 1
    rgl_dir = shared_path("data", "rgl")
    nbrdf_dir = cache_dir("nbrdf")
    materials = []
    if rgl_dir:
        materials += [Material(f[:-5], "rgl", os.path.join(rgl_dir, f), "rgl")
                      for f in sorted(os.listdir(rgl_dir)) if f.endswith(".bsdf")]
    if os.path.isdir(nbrdf_dir):
        materials += [Material(f[:-7], "merl", os.path.join(nbrdf_dir, f), "nbrdf")
                      for f in sorted(os.listdir(nbrdf_dir)) if f.endswith(".binary")]
    only = {s.strip() for s in args.only.split(",") if s.strip()}
    if only:
        materials = [m for m in materials if m.name in only]
    if not materials:
        log("error: no materials (../shared/data/rgl, .cache/brdfz/nbrdf: brdfz corpus materialize --nbrdf)")
        return 1
    stem = os.path.join(args.out_dir, args.name)
    for ext in (".json", ".md"):
        if os.path.exists(stem + ext) and not args.force:
            log(f"error: {stem + ext} exists (use -f or --name)")
            return 1
    command = "python benchmarks/mainnet_quantization.py " + " ".join(shlex.quote(a) for a in (argv or sys.argv[1:]))
    ctx = BenchContext(log=log, verbose=1, options={"model": args.model or _model_with_hypernet()})
    t0 = time.perf_counter()
    report = run_bench(materials, envmaps, [",".join(f"mainnet-{v}" for v in args.variants.split(","))],
                       ctx, BenchOptions(args.resolution, args.lights), progress=log, command=command.strip())
    report["wall_s"] = round(time.perf_counter() - t0, 1)
    os.makedirs(stem, exist_ok=True)
    from brdfz.archive import Archive, write_archive

    for v, entries in ENTRIES.items():
        if entries:
            write_archive(Archive(entries), os.path.join(stem, f"{v}.brdfz"), force=True)
    rows, table = side_by_side(report)
    report["side_by_side"] = rows
    write_text(stem + ".json", to_json(report), force=True)
    write_text(stem + ".md", markdown(report) + "\n## Side by side\n\n" + table, force=True)
    print(table, end="")
    log(f"wrote {stem}.json, .md and {stem}/ ({report['wall_s']} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
