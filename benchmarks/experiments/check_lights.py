"""Does the CHECK render set rank mainNet candidates by too few lights?

For each RGL file: the two candidates of ``brdfz encode --mode mainnet`` (the highlight fit on
the file's table and the mapped fit on its samples, from the same start, as
``runtime.mainnet.input_fit`` makes them), scored by the generated CHECK and FIT environments at
the shipped sphere size and lights (24 x 24 / 16 x 16 pixels, 32 lights) and at more lights and
pixels. Nothing here is a bench environment.

    python benchmarks/experiments/check_lights.py ../shared/data/rgl/chm_light_blue_rgb.bsdf --json OUT.json

With ``--bench``: ``brdfz bench --methods brdfz-mainnet`` on the inputs in this process (one
worker), the candidates chosen by the CHECK environments at 512 lights instead of 32 (the
entries' stored ``check_psnr`` too), to measure what that choice would change:

    python benchmarks/experiments/check_lights.py ../shared/data/rgl --bench --json OUT.json
"""

from __future__ import annotations

import argparse
import json
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))
sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))  # benchmarks/: mainnet_candidates

VARIANTS = ((24, 32), (24, 512), (64, 512))  # (sphere pixels, median-cut lights)


def candidates(path: str, steps: int = 1500):
    from brdfz.formats import load_observations
    from brdfz.runtime.mainnet import input_fit
    from brdfz.runtime.mainnet.table_fit import ConvertSettings, fit_table
    from mainnet_candidates import mainnet_start

    obs = load_observations(path)
    rt, z, start = mainnet_start(obs)
    cs = ConvertSettings(dtype="mixed8", steps=steps, seed=0, objective="highlight", points=input_fit.FIT_POINTS)
    high = fit_table(input_fit.observations_table(obs), cs, start=start)[0]
    samples = input_fit._samples_fit(obs, rt, z, start, "mixed8", steps, 0, rt.uses_mean_cos(obs))[0]
    return obs, {"highlight": high, "samples": samples}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("inputs", nargs="+")
    ap.add_argument("--json", required=True)
    ap.add_argument("--bench", action="store_true", help="bench mainnet mode with the 512-light choice")
    args = ap.parse_args(argv)
    if args.bench:
        return bench_with_more_lights(args.inputs, args.json)
    from brdfz.runtime.guard import CHECK, FIT, GenericRenders, RenderSet
    from brdfz.runtime.mainnet.input_fit import check_psnr_of_layers

    rows = []
    for path in args.inputs:
        obs, cands = candidates(path)
        row = {"name": os.path.basename(path).split(".")[0], "scores": []}
        for rs in (CHECK, FIT):
            for res, lights in VARIANTS:
                g = GenericRenders(obs, RenderSet(rs.names, res, lights))
                row["scores"].append({"environments": list(rs.names), "resolution": res, "lights": lights,
                                      **{k: round(check_psnr_of_layers(obs, L, g), 2) for k, L in cands.items()}})
                print(row["name"], row["scores"][-1], flush=True)
        rows.append(row)
    tmp = args.json + ".tmp"
    with open(tmp, "w") as f:
        json.dump({"command": "python benchmarks/experiments/check_lights.py " + " ".join(sys.argv[1:]),
                   "rows": rows}, f, indent=1)
    os.replace(tmp, args.json)


def bench_with_more_lights(inputs, out):
    from brdfz.bench.paths import shared_path
    from brdfz.cli.main import cli
    from brdfz.runtime.guard import CHECK, GenericRenders, RenderSet
    from brdfz.runtime.mainnet import input_fit

    more = RenderSet(CHECK.names, CHECK.resolution, 512)
    input_fit.check_renders = lambda obs: GenericRenders(obs, more)
    envs = ["--envmap", "default"]
    for probe in ("grace.exr", "uffizi.exr"):
        envs += ["--envmap", shared_path("data", "envmaps", probe)]
    cli.main(["bench", *inputs, "--methods", "brdfz-mainnet", *envs, "-j", "1", "--json", out, "-f", "-q"],
             standalone_mode=False)


if __name__ == "__main__":
    main()
