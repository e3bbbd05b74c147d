"""``brdfz convert --to mainnet`` on the two real sets: rendering PSNR of the converted mainnet
entry against the latent entry it came from, both against the original material.

Per input (the 40 NBRDF tables, ``brdfz corpus materialize --nbrdf``, and the 19 RGL files): the
latent entry ``brdfz encode`` writes by default (cached as .brdfz files under --cache, so reruns
skip the encode), its decoded table's bench PSNRs under the three README environments (default,
Grace, Uffizi; 128 x 128, 512 lights), then ``convert_entry`` under each --objectives objective
(default: the shipped ``highlight`` and the plain ``mapped`` one, for comparison) and the
converted entry's PSNRs. Loss = latent PSNR - mainnet PSNR per environment (positive = the mainnet
renders worse). Reports the mean loss per set, the worst input, how many inputs lose more than
1 dB under some environment, and the conversion time per entry.

    python benchmarks/convert_to_mainnet.py --nbrdf-dir .cache/brdfz/nbrdf \\
        --json benchmarks/results/convert-to-mainnet.json
"""

from __future__ import annotations

import argparse
import glob
import json
import os
import sys
import time

import numpy as np

from brdfz.archive import Archive, read_archive, write_archive
from brdfz.archive.storage import stored_form
from brdfz.bench.envmap import report_envmaps
from brdfz.bench.render import LitSphere, ReferenceScorer
from brdfz.bench.runner import Material
from brdfz.codec import EncodeSettings, encode_observations
from brdfz.runtime.entry_table import decode_entry
from brdfz.formats import load_observations
from brdfz.runtime.mainnet.convert import ConvertSettings, convert_entry
from brdfz.runtime.model import NPRuntime


def inputs(args):
    out = []
    if args.nbrdf_dir:
        out += [("nbrdf", p) for p in sorted(glob.glob(os.path.join(args.nbrdf_dir, "*.binary")))]
    if args.rgl_dir:
        out += [("rgl", p) for p in sorted(glob.glob(os.path.join(args.rgl_dir, "*.bsdf")))]
    def name(sp):
        return os.path.splitext(os.path.basename(sp[1]))[0]

    if args.only:
        out = [sp for sp in out if name(sp) in set(args.only.split(","))]
    if args.skip:
        out = [sp for sp in out if name(sp) not in set(args.skip.split(","))]
    first = (args.first or "").split(",")
    return sorted(out, key=lambda sp: first.index(name(sp)) if name(sp) in first else len(first))


def latent_entry(rt, path, name, cache):
    """The default latent entry of ``brdfz encode`` for this input (cached as a .brdfz file)."""
    cached = os.path.join(cache, name + ".brdfz")
    if os.path.exists(cached):
        return read_archive(cached).get(name), 0.0
    t = time.perf_counter()
    res = encode_observations(load_observations(path), rt, EncodeSettings(), source_file=path, name=name)
    entry = stored_form(res.entry)
    write_archive(Archive([entry]), cached, force=True)
    return entry, time.perf_counter() - t


def summary(rows, objectives, envs):
    out = {}
    for obj in objectives:
        for s in sorted({r["set"] for r in rows}) + ["all"]:
            sel = [r for r in rows if s in ("all", r["set"])]
            if not sel:
                continue
            loss = np.array([[r["latent_psnr"][e] - r[obj]["psnr"][e] for e in envs] for r in sel])
            per_input = loss.mean(axis=1)
            worst = int(np.argmax(loss.max(axis=1)))
            out[f"{obj}/{s}"] = {
                "inputs": len(sel),
                "mean_loss_db": dict(zip(envs, np.round(loss.mean(axis=0), 3).tolist())),
                "mean_loss_db_all_envs": round(float(loss.mean()), 3),
                "worst_input": sel[worst]["name"],
                "worst_loss_db": dict(zip(envs, np.round(loss[worst], 3).tolist())),
                "inputs_over_1db": int(np.sum(loss.max(axis=1) > 1.0)),
                "mean_input_loss_max": round(float(per_input.max()), 3),
                "seconds_per_entry": round(float(np.mean([r[obj]["seconds"] for r in sel])), 2),
                "seconds_max": round(float(np.max([r[obj]["seconds"] for r in sel])), 2),
            }
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--nbrdf-dir", default=None, help="folder of the 40 NBRDF .binary tables")
    ap.add_argument("--rgl-dir", default=None, help="folder of the RGL .bsdf files (default: shared data)")
    ap.add_argument("--only", default=None, help="comma-separated input names")
    ap.add_argument("--skip", default=None, help="comma-separated input names to leave out")
    ap.add_argument("--first", default=None, help="comma-separated input names to run first, in this order")
    ap.add_argument("--objectives", default="highlight,mapped")
    ap.add_argument("--dtype", default=ConvertSettings.dtype)
    ap.add_argument("--steps", type=int, default=ConvertSettings.steps)
    ap.add_argument("--share", type=float, default=ConvertSettings.share, help="highlight objective's share")
    ap.add_argument("--cache", default="/tmp/brdfz-convert-latents", help="latent entries cache folder")
    ap.add_argument("--json", default=None, help="results (rewritten after every input)")
    ap.add_argument("--shard", default="0/1", help="i/n: every n-th input from the i-th (parallel runs)")
    ap.add_argument("--merge", nargs="*", default=None, help="only merge these result files into --json")
    args = ap.parse_args(argv)
    if args.merge is not None:
        rows, head = [], None
        for p in args.merge:
            with open(p) as f:
                d = json.load(f)
            rows += d["rows"]
            head = head or d
        objectives = [o for o in ("highlight", "mapped") if all(o in r for r in rows)]
        done = dict(head, rows=sorted(rows, key=lambda r: (r["set"], r["name"])), merged_from=args.merge,
                    summary=summary(rows, objectives, head["environments"]))
        print(json.dumps(done["summary"], indent=2))
        with open(args.json, "w") as f:
            json.dump(done, f, indent=1, sort_keys=True)
        return
    if args.rgl_dir is None:
        from brdfz.bench.paths import shared_path

        args.rgl_dir = shared_path("data", "rgl")
    objectives = args.objectives.split(",")
    os.makedirs(args.cache, exist_ok=True)
    rt = NPRuntime()
    scenes = [LitSphere(env, 128, 512) for env in report_envmaps()]
    envs = [s.envmap.name for s in scenes]
    rows = []
    i, n = (int(v) for v in args.shard.split("/"))
    command = " ".join(["python", "benchmarks/convert_to_mainnet.py"] + (argv or sys.argv[1:]))
    for set_name, path in inputs(args)[i::n]:
        name = os.path.splitext(os.path.basename(path))[0]
        ref = Material(name, "rgl" if set_name == "rgl" else "merl", path).load()
        scorer = ReferenceScorer(ref, scenes)
        entry, enc_s = latent_entry(rt, path, name, args.cache)
        t = time.perf_counter()
        latent_table = decode_entry(entry, runtime=rt)
        dec_s = time.perf_counter() - t
        row = {"name": name, "set": set_name, "encode_seconds": round(enc_s, 2), "decode_seconds": round(dec_s, 2),
               "latent_psnr": dict(zip(envs, scorer.psnrs(latent_table)))}
        for obj in objectives:
            t = time.perf_counter()
            mn, info = convert_entry(entry, settings=ConvertSettings(dtype=args.dtype, steps=args.steps, objective=obj,
                                                                   share=args.share),
                                     runtime=rt, table=latent_table)
            dt = time.perf_counter() - t + dec_s  # a conversion decodes the latent's table first
            row[obj] = {"psnr": dict(zip(envs, scorer.psnrs(decode_entry(mn)))), "seconds": round(dt, 2),
                        "info": info}
        rows.append(row)
        print(name, row["latent_psnr"], {o: (row[o]["psnr"], row[o]["seconds"]) for o in objectives},
              flush=True, file=sys.stderr)
        result = {"command": command, "dtype": args.dtype, "steps": args.steps, "environments": envs,
                  "summary": summary(rows, objectives, envs), "rows": rows}
        if args.json:
            with open(args.json, "w") as f:
                json.dump(result, f, indent=1, sort_keys=True)
    print(json.dumps(result["summary"], indent=2))


if __name__ == "__main__":
    main()
