"""Each candidate of the mainNet fit (``brdfz.runtime.mainnet.input_fit``) scored both ways: by its
CHECK renders (what the encoder chooses by) and by the bench (benchmarks/PROTOCOL.md: 128 x 128
sphere, 512 median-cut lights, default / Grace / Uffizi, against the bench's reference table), so
that the choice can be checked against what the bench would have preferred.

Candidates, all from the same start (the shipped hyperNet's mainNet for the refined latent, as
``brdfz encode --mode mainnet``): the highlight fit on the input's dense table, the mapped fit on
the measured samples (RGL files; for MERL tables the mapped fit on the table) and the start itself.

    python benchmarks/mainnet_candidates.py ../shared/data/rgl/{aurora_white,chm_light_blue}_rgb.bsdf \\
        --json benchmarks/results/mainnet-candidates.json
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def mainnet_start(obs):
    """(the shipped mainnet model, the refined latent, the hyperNet's mainNet for it), as
    ``brdfz encode --mode mainnet`` makes them."""
    from brdfz.codec import EncodeSettings
    from brdfz.levels import _mainnet_runtime
    from brdfz.runtime.mainnet.encode import mainnet_widths
    from brdfz.runtime.mainnet.table_fit import _start_layers
    from brdfz.runtime.refine import RefineSettings, refine_mapped

    rt = _mainnet_runtime()
    s = EncodeSettings(mode="mainnet")
    mu, logvar = rt.encode(obs, seed=0)
    xm, ym = rt.encoder_inputs(obs, 0)
    z, _ = refine_mapped(rt, xm, ym, mu, logvar, RefineSettings(s.iterations, s.points, seed=0))
    return rt, z, _start_layers(rt, z, mainnet_widths(rt))


def candidates(path: str, scenes, steps: int, dtype: str) -> dict:
    from brdfz.bench.render import ReferenceScorer
    from brdfz.bench.runner import Material
    from brdfz.formats import load_observations
    from brdfz.runtime.mainnet import decode_mainnet_table
    from brdfz.runtime.mainnet import input_fit
    from brdfz.runtime.mainnet.table_fit import ConvertSettings, fit_table
    from brdfz.runtime.mainnet.quantized import stored_or_none

    name = os.path.basename(path).split(".")[0]
    rgl = path.endswith(".bsdf")
    ref = Material(name, "rgl" if rgl else "merl", path).load()
    scorer = ReferenceScorer(ref, scenes)
    obs = load_observations(path)
    rt, z, start = mainnet_start(obs)
    table = input_fit.observations_table(obs)
    check = input_fit.check_renders(obs)
    out = {"name": name, "steps": steps, "dtype": dtype,
           # the bench's reference against the measurement: an RGL file's interpolation at the bin
           # centres can reach far above anything measured (grazing angles)
           "reference_max": float(np.nanmax(ref.rgb)), "measured_max": float(np.max(obs.rgb))}

    def add(label, layers, seconds):
        out[label] = {"check_psnr": round(input_fit.check_psnr_of_layers(obs, layers, check), 3),
                      "bench_psnr": scorer.psnrs(decode_mainnet_table(layers)), "seconds": round(seconds, 1)}

    t = time.perf_counter()
    cs = ConvertSettings(dtype=dtype, steps=steps, seed=0, objective="highlight", points=input_fit.FIT_POINTS)
    add("highlight", fit_table(table, cs, start=start)[0], time.perf_counter() - t)
    if rgl:
        t = time.perf_counter()
        add("samples", input_fit._samples_fit(obs, rt, z, start, dtype, steps, 0, rt.uses_mean_cos(obs))[0],
            time.perf_counter() - t)
    else:
        t = time.perf_counter()
        add("mapped", fit_table(table, dataclasses.replace(cs, objective="mapped"), start=start)[0],
            time.perf_counter() - t)
    add("start", stored_or_none(start, dtype), 0.0)
    labels = [k for k in ("highlight", "samples", "mapped", "start") if k in out]
    by_check = max(labels, key=lambda k: out[k]["check_psnr"])
    by_bench = max(labels, key=lambda k: sum(out[k]["bench_psnr"]))
    out.update(chosen_by_check=by_check, best_by_bench=by_bench)
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("inputs", nargs="+", help="MERL .binary or RGL .bsdf files")
    ap.add_argument("--steps", type=int, default=1500)
    ap.add_argument("--dtype", default="mixed8")
    ap.add_argument("--json", required=True)
    args = ap.parse_args(argv)
    from brdfz.bench.envmap import report_envmaps
    from brdfz.bench.render import LitSphere

    scenes = [LitSphere(env, 128, 512) for env in report_envmaps()]
    rows = []
    for path in args.inputs:
        rows.append(candidates(path, scenes, args.steps, args.dtype))
        print(json.dumps(rows[-1]), flush=True)
    agree = sum(r["chosen_by_check"] == r["best_by_bench"] for r in rows)
    result = {"command": "python benchmarks/mainnet_candidates.py " + " ".join(sys.argv[1:]),
              "rows": rows, "check_agrees_with_bench": f"{agree} / {len(rows)}"}
    tmp = args.json + ".tmp"
    with open(tmp, "w") as f:
        json.dump(result, f, indent=1)
    os.replace(tmp, args.json)
    print(f"CHECK chose the bench's best candidate on {agree} of {len(rows)}")


if __name__ == "__main__":
    main()
