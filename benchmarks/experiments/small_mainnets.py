"""Would a mainNet between the latent entry (~116 B) and the `small` level (921 B) be on the curve?

Encodes each input as a mainNet level of the topologies and dtypes given (the levels' own encoder,
``brdfz.levels.encode_level``: mainnet mode's candidates at that topology), scores it by the
bench protocol (128 x 128 spheres, 512 lights, default / Grace / Uffizi) and sets it beside the
`tiny` level and PCA k = 32 (384 B) of the same input from a ``size_curve.py`` JSON.

    python benchmarks/experiments/small_mainnets.py --nbrdf aluminium,gray-plastic \\
        --rgl cardboard_rgb --nets 4-8-8-8-8-3:int8,4-12-12-8-6-3:int8 \\
        --curve benchmarks/results/2026-12-18f-size-curve.json --json OUT.json

Give topologies of the default's depth (four hidden layers): only those start from the resized
hyperNet; a shallower one starts from random weights (26.7 dB on gray-plastic).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.dirname(os.path.dirname(HERE)))
sys.path.insert(0, os.path.dirname(HERE))

from size_curve import ENVS, _scenes  # noqa: E402


def parse_nets(text):
    out = []
    for item in text.split(","):
        widths, dtype = item.split(":")
        out.append((tuple(int(w) for w in widths.split("-")), dtype))
    return out


def row(set_name, name, path, nets):
    from brdfz.bench.render import ReferenceScorer
    from brdfz.bench.runner import Material
    from brdfz.codec import EncodeSettings
    from brdfz.runtime.entry_table import decode_entry
    from brdfz.formats import load_observations
    from brdfz.levels import Level, encode_level, entry_bytes
    from brdfz.runtime.mainnet.input_fit import DEFAULT_FINETUNE_STEPS
    from brdfz.runtime.model import NPRuntime

    ref = Material(name, "rgl" if set_name == "rgl" else "merl", path).load()
    scorer = ReferenceScorer(ref, _scenes())
    obs = load_observations(path)
    rt = NPRuntime()
    out = {"name": name, "set": set_name, "nets": {}}
    for widths, dtype in nets:
        label = "-".join(map(str, widths)) + ":" + dtype
        lv = Level(label, "mainnet", widths, dtype, DEFAULT_FINETUNE_STEPS)
        t = time.perf_counter()
        entry, check, _ = encode_level(obs, lv, rt, EncodeSettings(level="default"), path, name)
        out["nets"][label] = {"bytes": entry_bytes(entry), "psnr": scorer.psnrs(decode_entry(entry, runtime=rt)),
                              "check_psnr": round(check, 2), "objective": entry.metadata["encoder"].get("objective"),
                              "wall_s": round(time.perf_counter() - t, 1)}
        print(name, label, out["nets"][label], file=sys.stderr, flush=True)
    return out


def main(argv=None) -> int:
    from brdfz.bench.paths import shared_path

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--nbrdf", default="")
    ap.add_argument("--nbrdf-dir", default=".cache/brdfz/nbrdf")
    ap.add_argument("--rgl", default="")
    ap.add_argument("--nets", required=True, help="WIDTHS:DTYPE,... e.g. 4-12-12-3:int8")
    ap.add_argument("--curve", required=True, help="size_curve.py JSON with the same inputs (tiny, PCA k=32)")
    ap.add_argument("--json", required=True)
    a = ap.parse_args(argv)
    nets = parse_nets(a.nets)
    jobs = [("nbrdf", n, os.path.join(a.nbrdf_dir, n + ".binary")) for n in a.nbrdf.split(",") if n]
    jobs += [("rgl", n, shared_path("data", "rgl", n + ".bsdf")) for n in a.rgl.split(",") if n]
    with open(a.curve) as f:
        curve = {r["name"]: r for r in json.load(f)["rows"]}
    rows = []
    for set_name, name, path in jobs:
        r = row(set_name, name, path, nets)
        c = curve.get(name, {})
        r["tiny"] = c.get("levels", {}).get("tiny")
        r["pca32"] = c.get("pca", {}).get("32")
        rows.append(r)
    summary = {}
    for set_name in ("nbrdf", "rgl"):
        sel = [r for r in rows if r["set"] == set_name]
        if not sel:
            continue
        s = {}
        for label in [k for k in sel[0]["nets"]]:
            s[label] = {"bytes_mean": round(float(np.mean([r["nets"][label]["bytes"] for r in sel])), 1),
                        "psnr_mean": [round(float(np.mean([r["nets"][label]["psnr"][i] for r in sel])), 2)
                                      for i in range(len(ENVS))]}
        for ref in ("tiny", "pca32"):
            have = [r for r in sel if r[ref]]
            if have:
                s[ref] = {"bytes_mean": round(float(np.mean([r[ref]["bytes"] for r in have])), 1),
                          "psnr_mean": [round(float(np.mean([r[ref]["psnr"][i] for r in have])), 2)
                                        for i in range(len(ENVS))]}
        summary[set_name] = s
    out = {"command": "python benchmarks/experiments/small_mainnets.py " + " ".join(argv if argv is not None else sys.argv[1:]),
           "environments": list(ENVS), "rows": rows, "summary": summary}
    with open(a.json, "w") as f:
        json.dump(out, f, indent=1)
    print(json.dumps(summary, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
