"""A short adaptation of the released model to one material (`brdfz train --init-from`), and its effect.

    python benchmarks/experiments/adapt_released.py .cache/brdfz/nbrdf/white-fabric2.binary \
        --others .cache/brdfz/nbrdf/blue-fabric.binary ../shared/data/rgl/cardboard_rgb.bsdf ... \
        --steps 300 --name 2026-12-16-adapt

Trains from brdfz/models/npbrdf on the one file (fresh Adam, cosine schedule), exports the result,
then encodes every file with both models (`brdfz encode` defaults) and renders them with the bench
protocol (default / Grace / Uffizi): does the adapted model render its material better, and the
others no worse?
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

# This script lives in benchmarks/experiments/; HERE is benchmarks/, where results/ is.
HERE = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, ROOT)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("target")
    ap.add_argument("--others", nargs="*", default=[])
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--lr", type=float, default=1e-5)
    ap.add_argument("--batch", type=int, default=4)
    ap.add_argument("--name", required=True)
    args = ap.parse_args()
    run = os.path.join(ROOT, "runs", args.name)
    model = run + "-model"
    t0 = time.perf_counter()
    if not os.path.exists(os.path.join(run, "checkpoint.pt")):
        subprocess.run([sys.executable, "-m", "brdfz.cli.main", "train", args.target, "-o", run, "--init-from",
                        os.path.join(ROOT, "brdfz", "models", "npbrdf"), "--steps", str(args.steps), "--batch",
                        str(args.batch), "--targets", "2048", "--lr", str(args.lr), "--seed", "0",
                        "--log-every", "50"], check=True)
    train_s = time.perf_counter() - t0
    subprocess.run([sys.executable, "-m", "brdfz.cli.main", "export-model", os.path.join(run, "checkpoint.pt"),
                    "-o", model, "--name", "npbrdf-adapted-" + os.path.splitext(os.path.basename(args.target))[0],
                    "-f"], check=True)
    from brdfz.bench.envmap import report_envmaps
    from brdfz.bench.render import LitSphere, lookup_values, psnr
    from brdfz.bench.runner import Material
    from brdfz.codec import EncodeSettings, encode_observations
    from brdfz.runtime.entry_table import decode_entry
    from brdfz.formats import load_observations
    from brdfz.runtime.model import NPRuntime

    scenes = [LitSphere(e) for e in report_envmaps()]
    runtimes = {"released": NPRuntime("npbrdf"), "adapted": NPRuntime(model)}
    rows = []
    for path in [args.target, *args.others]:
        name = os.path.splitext(os.path.basename(path))[0]
        table = Material(name, "rgl" if path.endswith(".bsdf") else "merl", path).load()
        refs = [s.render(lookup_values(table)) for s in scenes]
        row = {"name": name, "adapted_to": path == args.target}
        for label, rt in runtimes.items():
            for refine in (False, True):
                res = encode_observations(load_observations(path), rt, EncodeSettings(refine=refine, correction=refine))
                dec = decode_entry(res.entry, runtime=rt)
                flat = lookup_values(dec, table.valid)
                row[f"{label}{'' if refine else '-encoder'}"] = [round(psnr(r, s.render(flat), s.sphere.mask), 2)
                                                                   for r, s in zip(refs, scenes)]
        rows.append(row)
        print(json.dumps(row), flush=True)
    out = {"command": " ".join(sys.argv), "train_seconds": round(train_s, 1), "steps": args.steps, "lr": args.lr,
           "batch": args.batch, "rows": rows}
    with open(os.path.join(HERE, "results", f"{args.name}.json"), "w") as f:
        json.dump(out, f, indent=1)


if __name__ == "__main__":
    main()
