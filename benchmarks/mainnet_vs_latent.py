"""Per input, the mainnet entry against the latent entry of the same input, from `brdfz bench`
JSON reports: the goal "on no input does the default mainNet render more than 1 dB below the
latent entry" (docs/size-knob.md), environment by environment.

    python benchmarks/mainnet_vs_latent.py REPORT.json [REPORT.json ...] [--mainnet brdfz-mainnet]
        [--latent brdfz-latent] [--json OUT.json]

Rows of both methods are matched by material name (a later report's row replaces an earlier
one's); inputs are split into sets by the input file the bench records (.bsdf: rgl, else nbrdf).
"""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np


def rows(paths, method):
    out = {}
    for p in paths:
        with open(p) as f:
            report = json.load(f)
        for r in report["results"]:
            if r["method"] == method and r.get("psnr"):
                out[r["material"]] = r
    return out


def set_of(name: str, materials: dict) -> str:
    return "rgl" if str(materials.get(name, {}).get("path", "")).endswith(".bsdf") else "nbrdf"


def compare(paths, mainnet="brdfz-mainnet", latent="brdfz-latent", margin=1.0) -> dict:
    a, b = rows(paths, mainnet), rows(paths, latent)
    materials = {}
    for p in paths:
        with open(p) as f:
            for m in json.load(f).get("materials", []):
                if isinstance(m, dict) and "name" in m:
                    materials[m["name"]] = m
    sets: dict = {}
    for name in sorted(set(a) & set(b)):
        envs = [e for e in a[name]["psnr"] if e in b[name]["psnr"]]
        diff = {e: round(a[name]["psnr"][e] - b[name]["psnr"][e], 2) for e in envs}
        s = sets.setdefault(set_of(name, materials), {"inputs": 0, "diff": [], "misses": []})
        s["inputs"] += 1
        s["diff"].append([diff[e] for e in envs])
        s["envs"] = envs
        worst = min(diff, key=diff.get)
        if diff[worst] < -margin:
            s["misses"].append({"material": name, "environment": worst, "mainnet_minus_latent": diff[worst],
                                "all": diff})
    out = {}
    for k, s in sets.items():
        d = np.asarray(s["diff"], np.float64)
        out[k] = {"inputs": s["inputs"], "environments": s["envs"],
                  "mean_mainnet_minus_latent": [round(float(v), 2) for v in d.mean(0)],
                  "met": s["inputs"] - len(s["misses"]), "misses": s["misses"]}
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("reports", nargs="+")
    ap.add_argument("--mainnet", default="brdfz-mainnet")
    ap.add_argument("--latent", default="brdfz-latent")
    ap.add_argument("--json", default=None)
    a = ap.parse_args(argv)
    out = compare(a.reports, a.mainnet, a.latent)
    out["command"] = "python benchmarks/mainnet_vs_latent.py " + " ".join(argv if argv is not None else sys.argv[1:])
    text = json.dumps(out, indent=1)
    print(text)
    if a.json:
        with open(a.json, "w") as f:
            f.write(text + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
