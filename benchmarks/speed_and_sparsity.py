#!/usr/bin/env python
"""Encode/decode wall times of the shipped model and graceful degradation under sparse input.

    python benchmarks/speed_and_sparsity.py [--materials N] [--out benchmarks/results/speed.json]

For each material (NBRDF MERL tables from the cache: `brdfz corpus materialize --nbrdf`) it
times: encoder only, `brdfz encode`'s default (refinement and latent+ correction, kept by CHECK
renders), a full-table latent decode (the shipped strided path, and every bin), and (when the
model has a hyperNet) a mainnet encode and decode. Then it encodes from 100%, 10% and 1% of the
observations (randomly dropped, fixed seed) and reports the rendering PSNR of each decode under
the embedded default environment (the paper's Table 1).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

from brdfz.codec import EncodeSettings, encode_observations  # noqa: E402
from brdfz.runtime.entry_table import decode_entry  # noqa: E402
from brdfz.corpus.cache import cache_dir  # noqa: E402
from brdfz.formats.merl import read_merl  # noqa: E402
from brdfz.runtime.model import NPRuntime  # noqa: E402


def reference_tables(n):
    folder = cache_dir("nbrdf")
    names = sorted(f[:-7] for f in os.listdir(folder) if f.endswith(".binary"))
    step = max(1, len(names) // max(n, 1))
    names = names[::step][:n]  # spread over the alphabetical list, not the first n
    return [(m, os.path.join(folder, m + ".binary")) for m in names]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--materials", type=int, default=8)
    ap.add_argument("--fractions", default="1,0.1,0.01")
    ap.add_argument("--envmap", default=None, help="EXR for rendering PSNR (default: embedded environment)")
    ap.add_argument("--out", default="benchmarks/results/speed_sparsity.json")
    ap.add_argument("--no-mainnet", action="store_true", help="skip the mainnet timings")
    ap.add_argument("--no-sparsity", action="store_true", help="timings only")
    ap.add_argument("--only", default=None, help="comma-separated NBRDF material names instead of --materials")
    ap.add_argument("--no-every-bin", action="store_true", help="skip the every-bin decode timing")
    args = ap.parse_args()
    from brdfz.bench.envmap import default_envmap, load_envmap
    from brdfz.bench.render import LitSphere, psnr

    env = LitSphere(load_envmap(args.envmap) if args.envmap else default_envmap())

    def render_sphere(table, lit):
        return lit.render(table)

    rt = NPRuntime()
    rows = []
    tables = reference_tables(args.materials)
    if args.only:
        tables = [(m, os.path.join(cache_dir("nbrdf"), m + ".binary")) for m in args.only.split(",")]
    for name, path in tables:
        ref = read_merl(path)
        obs = ref.to_observations()
        ref_img = render_sphere(ref, env)
        row = {"material": name}
        t = time.perf_counter()
        plain = encode_observations(obs, rt, EncodeSettings(refine=False, correction=False))
        row["encode_s_no_refine"] = time.perf_counter() - t
        t = time.perf_counter()
        refined = encode_observations(obs, rt, EncodeSettings())
        row["encode_s_refine"] = time.perf_counter() - t
        t = time.perf_counter()
        table = decode_entry(refined.entry, runtime=rt)
        row["decode_s_latent"] = time.perf_counter() - t
        if not args.no_every_bin:
            t = time.perf_counter()
            rt.decode_table(refined.entry.z, phi_stride=1)
            row["decode_s_latent_every_bin"] = time.perf_counter() - t
        row["psnr_refined"] = psnr(ref_img, render_sphere(table, env))
        row["psnr_plain"] = psnr(ref_img, render_sphere(decode_entry(plain.entry, runtime=rt), env))
        for frac in [] if args.no_sparsity else [float(f) for f in args.fractions.split(",")]:
            for refine in (False, True):
                res = encode_observations(obs, rt, EncodeSettings(refine=refine, correction=refine, fraction=frac))
                img = render_sphere(decode_entry(res.entry, runtime=rt), env)
                row[f"psnr_f{frac:g}_{'refined' if refine else 'plain'}"] = psnr(ref_img, img)
        if rt.has("hypernet") and not args.no_mainnet:
            t = time.perf_counter()
            mn = encode_observations(obs, rt, EncodeSettings(mode="mainnet"))
            row["encode_s_mainnet"] = time.perf_counter() - t
            times = []
            for _ in range(7):  # ~0.1 s each: the median of 7 is steadier than one run on a shared VM
                t = time.perf_counter()
                mtable = decode_entry(mn.entry)
                times.append(time.perf_counter() - t)
            row["decode_s_mainnet"] = float(np.median(times))
            row["decode_s_mainnet_min"] = float(np.min(times))
            row["psnr_mainnet"] = psnr(ref_img, render_sphere(mtable, env))
        rows.append(row)
        print(json.dumps(row), flush=True)
    summary = {k: float(np.mean([r[k] for r in rows])) for k in rows[0] if k != "material"}
    out = {"date": time.strftime("%Y-%m-%d"), "machine": f"{platform.machine()}, {os.cpu_count()} cores",
           "model": rt.name, "rows": rows, "mean": summary,
           "command": "python benchmarks/speed_and_sparsity.py " + " ".join(sys.argv[1:])}
    os.makedirs(os.path.dirname(args.out), exist_ok=True)
    with open(args.out, "w") as f:
        json.dump(out, f, indent=2)
    print(json.dumps(summary, indent=2))


if __name__ == "__main__":
    main()
