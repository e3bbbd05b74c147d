#!/usr/bin/env python
"""How a quantized mainNet's candidate is chosen: every candidate's bench PSNR, and six choice rules.

    BRDFZ_THREADS=1 python benchmarks/experiments/mainnet_qat_candidates.py color-changing-paint2 cardboard_rgb ... \
        --name 2026-12-16b-mainnet-qat-candidates

Each input goes through the real encode path (``brdfz encode --mode mainnet --dtype mixed8``); the
candidates the quantization-aware continuation offers (``brdfz.runtime.mainnet.quantized``: the
plain rounding of the float16 fit, then every checkpoint of both runs) are recorded with their
two measures (renders under the generated FIT and CHECK environments; mapped error on held-out
observations) and rendered with the bench renderer under the default environment, Grace and
Uffizi. The float16 entry is the baseline. Rules compared: renders alone, mapped error alone, the
plain rounding, renders among the candidates within 1/2/3/5/10% of the lowest error, the rank sum
(what the encoder uses), and the best candidate in hindsight. Names ending in ``_rgb`` are RGL
files (``../shared/data/rgl``), others NBRDF MERL tables (``.cache/brdfz/nbrdf``).
"""

from __future__ import annotations

import argparse
import json
import os
import sys

import numpy as np

# This script lives in benchmarks/experiments/; HERE is benchmarks/, where results/ is.
HERE = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.dirname(HERE))

from brdfz.bench.envmap import report_envmaps  # noqa: E402
from brdfz.bench.ours import Mainnet  # noqa: E402
from brdfz.bench.paths import shared_path  # noqa: E402
from brdfz.bench.render import LitSphere, lookup_values, psnr  # noqa: E402
from brdfz.bench.runner import Material  # noqa: E402
from brdfz.bench.methods import BenchContext  # noqa: E402
from brdfz.corpus.cache import cache_dir  # noqa: E402
from brdfz.runtime.mainnet import decode_mainnet_table  # noqa: E402
from brdfz.runtime.mainnet import quantized as Q  # noqa: E402


def rules(cands) -> dict:
    """{rule: chosen index} for candidates [(score, error), ...]."""
    g = [c[0] for c in cands]
    e = [c[1] for c in cands]
    out = {"renders alone": int(np.argmax(g)), "mapped error alone": int(np.argmin(e)), "plain rounding": 0,
           "rank sum (the encoder's)": Q.choose(g, e)}
    for t in (0.01, 0.02, 0.03, 0.05, 0.1):
        ok = [i for i in range(len(e)) if e[i] <= (1 + t) * min(e)]
        out[f"renders within {t:.0%} of the lowest error"] = max(ok, key=lambda i: g[i])
    return out


def material(name: str) -> Material:
    if name.endswith("_rgb"):
        return Material(name, "rgl", shared_path("data", "rgl", f"{name}.bsdf"), "rgl")
    return Material(name, "merl", os.path.join(cache_dir("nbrdf"), f"{name}.binary"), "nbrdf")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("materials", nargs="+")
    ap.add_argument("--name", required=True)
    ap.add_argument("-f", "--force", action="store_true")
    args = ap.parse_args(argv)
    stem = os.path.join(HERE, "results", args.name)
    if os.path.exists(stem + ".json") and not args.force:
        print(f"error: {stem}.json exists (use -f)", file=sys.stderr)
        return 1
    scenes = [LitSphere(e) for e in report_envmaps()]
    seen: dict = {}
    stored, choose = Q.stored_or_none, Q.choose

    def record_stored(layers, dtype):  # the continuation's candidates, in its own order
        out = stored(layers, dtype)
        seen.setdefault("layers", []).append(out)
        return out

    def record_choice(scores, errors):  # the last continuation of an encode is the one stored
        seen["measures"] = list(zip(scores, errors))
        seen["candidates"], seen["layers"] = seen.get("layers", []), []
        return choose(scores, errors)

    Q.stored_or_none, Q.choose = record_stored, record_choice
    ctx = BenchContext(log=lambda m: None, verbose=0, options={})
    methods = {}
    for dtype in ("float16", "mixed8"):
        m = type(f"M_{dtype}", (Mainnet,), {"encode_settings": lambda self, d=dtype: _settings(self, d)})
        methods[dtype] = m(ctx)
    rows = []
    for name in args.materials:
        mat = material(name)
        ref = mat.load()
        ref_imgs = [sc.render(lookup_values(ref)) for sc in scenes]

        def bench_psnr(table):
            flat = lookup_values(table, ref.valid)
            return [float(psnr(r, sc.render(flat), sc.sphere.mask)) for sc, r in zip(scenes, ref_imgs)]

        f16 = bench_psnr(methods["float16"].decode(methods["float16"].encode(ref)))
        seen.clear()
        methods["mixed8"].encode(ref)
        cands = [(float(g), float(e), bench_psnr(decode_mainnet_table(L)) if L is not None else None)
                 for (g, e), L in zip(seen["measures"], seen["candidates"])]
        chosen = rules([(g, e) for g, e, _ in cands])
        loss = {k: float(np.mean(np.subtract(f16, cands[i][2]))) for k, i in chosen.items()}
        loss["best in hindsight"] = min(float(np.mean(np.subtract(f16, c[2]))) for c in cands if c[2] is not None)
        rows.append({"material": name, "float16_psnr": f16, "candidates": cands, "chosen": chosen, "loss": loss})
        print(f"{name}: " + ", ".join(f"{k} {v:+.2f}" for k, v in loss.items()), file=sys.stderr, flush=True)
    keys = list(rows[0]["loss"])
    summary = {k: {"mean": float(np.mean([r["loss"][k] for r in rows])),
                   "worst": float(max(r["loss"][k] for r in rows))} for k in keys}
    lines = [f"# mainNet quantized candidates: loss against float16 (dB, mean of 3 environments), {len(rows)} inputs",
             "", f"`python benchmarks/experiments/mainnet_qat_candidates.py {' '.join(args.materials)} --name {args.name}`", "",
             "| rule | mean loss | worst |", "|---|---:|---:|"]
    lines += [f"| {k} | {v['mean']:+.3f} | {v['worst']:+.2f} |" for k, v in summary.items()]
    with open(stem + ".json", "w") as f:
        json.dump({"command": " ".join(sys.argv), "rows": rows, "summary": summary}, f, indent=1)
    with open(stem + ".md", "w") as f:
        f.write("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


def _settings(method, dtype):
    s = Mainnet.encode_settings(method)
    s.mainnet_dtype = dtype
    return s


if __name__ == "__main__":
    sys.exit(main())
