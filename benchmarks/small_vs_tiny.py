"""Per input: the ``small`` level (the latent entry plus its residual network) against ``tiny``
(the latent entry alone), from a ``brdfz bench --methods brdfz-level-tiny,brdfz-level-small`` JSON:
how many inputs kept a residual, the gain per environment (mean, worst, best) per set, and every
input where ``small`` renders below ``tiny`` under some environment.

    python benchmarks/small_vs_tiny.py benchmarks/results/2026-12-18-curves-small-59.json \\
        --json benchmarks/results/2026-12-18-small-vs-tiny.json
"""

from __future__ import annotations

import argparse
import json

import numpy as np

ENVS = ("default", "grace", "uffizi")


def compare(doc) -> dict:
    sets = {m["name"]: ("rgl" if m["split"] == "rgl" else "nbrdf") for m in doc["materials"]}
    by = {}
    for r in doc["results"]:
        by.setdefault(r["material"], {})[r["method"]] = r
    out = {}
    for name, rows in sorted(by.items()):
        tiny, small = rows.get("brdfz-level-tiny"), rows.get("brdfz-level-small")
        if tiny is None or small is None:
            continue
        s = out.setdefault(sets[name], {"inputs": 0, "residual_kept": 0, "gain": [], "below": [], "bytes": []})
        s["inputs"] += 1
        s["residual_kept"] += int(small["bytes"] > tiny["bytes"])
        s["bytes"].append(small["bytes"])
        gain = [small["psnr"][e] - tiny["psnr"][e] for e in ENVS]
        s["gain"].append(gain)
        if min(gain) < 0:
            s["below"].append({"input": name, "gain_db": [round(g, 2) for g in gain]})
    for s in out.values():
        g = np.array(s.pop("gain"))
        b = s.pop("bytes")
        s["small_bytes"] = {"min": min(b), "max": max(b), "mean": round(float(np.mean(b)), 1)}
        s["gain_db"] = {k: dict(zip(ENVS, (round(float(v), 2) for v in f(g, axis=0))))
                        for k, f in (("mean", np.mean), ("worst", np.min), ("best", np.max))}
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("bench_json")
    ap.add_argument("--json", default=None, help="write the comparison here")
    args = ap.parse_args(argv)
    with open(args.bench_json) as f:
        res = {"source": args.bench_json, "sets": compare(json.load(f))}
    text = json.dumps(res, indent=1)
    print(text)
    if args.json:
        with open(args.json, "w") as f:
            f.write(text + "\n")


if __name__ == "__main__":
    main()
