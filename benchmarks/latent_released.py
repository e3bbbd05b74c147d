"""Latent mode with the released NP model on real data: every candidate of one encode, side by side.

For each input (the NBRDF MERL tables and the RGL files by default) one ``brdfz encode`` pass
(brdfz.codec.choose_latent) yields the candidates the encoder chooses from: the released
encoder's own latent (``encoder``: no optimisation, the paper's method), the render-refined
latent (``refined``), each with a latent+ correction (``+correction``), and the one the CHECK
renders keep (``brdfz``: what `brdfz encode --correction` stores; ``brdfz-nocorr``: what it stores
with --no-correction). Each is decoded as a full table (the shipped decode path: every 4th phi_d
bin, interpolated) and rendered with the bench protocol (benchmarks/PROTOCOL.md: 128x128 sphere,
512 median-cut lights, PSNR on linear HDR, peak = reference maximum) under the default, Grace and
Uffizi environments. Optionally NPF and brdfz's mainnet mode run on the same references, and a
few materials are also decoded at every bin (fp32) to measure the phi_d interpolation.

    python benchmarks/latent_released.py --nbrdf --rgl --methods npf --full-decode 8 \
        --name 2026-12-16-latent-released
"""

from __future__ import annotations

import argparse
import glob
import json
import os
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.dirname(HERE))

from brdfz.bench.envmap import report_envmaps  # noqa: E402
from brdfz.bench.render import LitSphere, ReferenceScorer  # noqa: E402
from brdfz.bench.runner import Material  # noqa: E402
from brdfz.codec import EncodeSettings, choose_latent  # noqa: E402
from brdfz.formats import load_observations  # noqa: E402
from brdfz.runtime.model import NPRuntime  # noqa: E402

ENVS = ("default", "grace", "uffizi")
CANDIDATES = ("encoder", "encoder+correction", "refined", "refined+correction")


def shared(*p):
    return os.path.join(os.path.dirname(HERE), "..", "shared", *p)


def inputs(args):
    files = list(args.files)
    if args.nbrdf:
        files += sorted(glob.glob(os.path.join(os.path.dirname(HERE), ".cache", "brdfz", "nbrdf", "*.binary")))
    if args.rgl:
        files += sorted(glob.glob(shared("data", "rgl", "*.bsdf")))
    if args.limit:
        files = files[: args.limit]
    return files


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("files", nargs="*")
    ap.add_argument("--nbrdf", action="store_true", help="the 40 NBRDF tables (.cache/brdfz/nbrdf)")
    ap.add_argument("--rgl", action="store_true", help="the 19 RGL files (../shared/data/rgl)")
    ap.add_argument("--limit", type=int, default=0)
    ap.add_argument("--methods", default="", help="bench methods to run too, e.g. npf,brdfz-mainnet")
    ap.add_argument("--model", default=None, help="model folder for --methods brdfz-mainnet")
    ap.add_argument("--full-decode", type=int, default=0, help="also decode the first N inputs at every bin")
    ap.add_argument("--name", required=True)
    ap.add_argument("-f", "--force", action="store_true")
    args = ap.parse_args(argv)
    out_json = os.path.join(HERE, "results", f"{args.name}.json")
    if os.path.exists(out_json) and not args.force:
        sys.exit(f"{out_json} exists (use -f)")
    rt = NPRuntime()
    scenes = [LitSphere(e) for e in report_envmaps()]
    methods = []
    if args.methods:
        from brdfz.bench.methods import BenchContext, build_method, load_methods

        load_methods()
        ctx = BenchContext(options={"model": args.model} if args.model else {})
        methods = [build_method(m, ctx) for m in args.methods.split(",")]
    rows = []
    files = inputs(args)
    for n, path in enumerate(files):
        t0 = time.perf_counter()
        rgl = path.endswith(".bsdf")
        name = os.path.splitext(os.path.basename(path))[0]
        mat = Material(name, "rgl" if rgl else "merl", path)
        table = mat.load()
        score = ReferenceScorer(table, scenes).psnrs

        obs = load_observations(path)
        mc = rt.uses_mean_cos(obs)
        sec = {}
        te = time.perf_counter()
        mu, logvar = rt.encode(obs)
        sec["encoder"] = time.perf_counter() - te
        choice = choose_latent(rt, obs, mu, logvar, EncodeSettings(correction=True), mc, sec)
        sec["total_encode"] = time.perf_counter() - te
        row = {"name": name, "set": "rgl" if rgl else "nbrdf", "seconds": {k: round(v, 3) for k, v in sec.items()},
               "check_psnr": choice.scores, "kept": choice.name, "psnr": {}}
        from brdfz.runtime.table import table_from_mapped

        for zname in ("encoder", "refined"):
            z = choice.candidates[zname][0]
            td = time.perf_counter()
            y = rt.decode_grid_mapped(z)
            sec[f"decode_{zname}"] = time.perf_counter() - td
            row["psnr"][zname] = score(table_from_mapped(y, name, rt.conventions, mc))
            v = choice.candidates[zname + "+correction"][1]
            row["psnr"][zname + "+correction"] = score(table_from_mapped(y, name, rt.conventions, mc, v))
            if zname == "encoder" and n < args.full_decode:
                td = time.perf_counter()
                yf = rt.decode_grid_mapped(z, phi_stride=1)
                sec["decode_full_fp32"] = time.perf_counter() - td
                row["psnr"]["encoder-full-fp32"] = score(table_from_mapped(yf, name, rt.conventions, mc))
        kept_nc = max(("encoder", "refined"), key=lambda k: choice.scores[k])
        row["psnr"]["brdfz"] = row["psnr"][choice.name]
        row["psnr"]["brdfz-nocorr"] = row["psnr"][kept_nc]
        for m in methods:
            m.prepare(table)
            tm = time.perf_counter()
            enc = m.encode(table)
            sec[f"{m.name}_encode"] = time.perf_counter() - tm
            tm = time.perf_counter()
            row["psnr"][m.name] = score(m.decode(enc))
            sec[f"{m.name}_decode"] = time.perf_counter() - tm
            row.setdefault("bytes", {})[m.name] = enc.nbytes
        row["seconds"] = {k: round(v, 3) for k, v in sec.items()}
        rows.append(row)
        print(f"[{n + 1}/{len(files)}] {name} ({time.perf_counter() - t0:.0f} s) kept {choice.name}: "
              + "  ".join(f"{k} {'/'.join(f'{p:.2f}' for p in v)}" for k, v in row["psnr"].items()), flush=True)
        with open(out_json, "w") as f:
            json.dump({"protocol": "benchmarks/PROTOCOL.md, 128x128, 512 lights", "envs": ENVS,
                       "model": rt.name, "rows": rows}, f, indent=1)
    write_markdown(rows, os.path.join(HERE, "results", f"{args.name}.md"), " ".join(sys.argv))


def write_markdown(rows, path, command):
    keys = list(dict.fromkeys(k for r in rows for k in r["psnr"]))
    lines = [f"# {os.path.basename(path)[:-3]}", "", f"`{command}`", "",
             "PSNR dB, default / Grace / Uffizi (bench protocol). `encoder` = the released model's own encoder "
             "output, no optimisation; `brdfz` = what `brdfz encode --correction` stores.", ""]
    for s in ("nbrdf", "rgl"):
        rs = [r for r in rows if r["set"] == s]
        if not rs:
            continue
        lines += [f"## {s} ({len(rs)} materials): means", "", "| candidate | default | grace | uffizi | n |",
                  "|---|---:|---:|---:|---:|"]
        for k in keys:
            vals = [r["psnr"][k] for r in rs if k in r["psnr"]]
            m = np.mean(vals, axis=0)
            lines.append(f"| {k} | {m[0]:.2f} | {m[1]:.2f} | {m[2]:.2f} | {len(vals)} |")
        kept = {}
        for r in rs:
            kept[r["kept"]] = kept.get(r["kept"], 0) + 1
        lines += ["", f"kept: {kept}", ""]
    lines += ["## per material", "", "| material | set | kept | " + " | ".join(keys) + " |",
              "|---|---|---|" + "---:|" * len(keys)]
    for r in rows:
        lines.append(f"| {r['name']} | {r['set']} | {r['kept']} | " + " | ".join(
            "/".join(f"{p:.1f}" for p in r["psnr"][k]) if k in r["psnr"] else "" for k in keys) + " |")
    with open(path, "w") as f:
        f.write("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
