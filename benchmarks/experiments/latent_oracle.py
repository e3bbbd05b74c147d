"""How far can per-material optimisation of a latent entry go at all? (issue 11: the ceiling)

`brdfz encode` refines the released encoder's latent z (7 values) and fits a latent+ correction
(6 values) to renders under environments brdfz generates, and keeps a candidate only when other
generated renders agree (``brdfz.runtime.guard``). Its gain over the encoder's own latent falls
short of issue 11's +1.5 dB goal. Is the limit the proxy (generated environments standing in for
unseen ones) or what 7 + 6 values can express at all?

This script cheats on purpose to answer that: it fits z, then the correction, to renders under
the **bench's own three environments** (default, Grace, Uffizi; 32x32 spheres with the bench's
512 lights, a cheaper copy of the bench scene), starting from the encoder's latent, with a loose
trust region (the spread between released latents, 5x what `brdfz encode` allows), and scores
the result with the bench protocol (128x128, 512 lights). No shipped path may do this. The gain
estimates the ceiling of any refinement objective for these 13 values (an estimate, not a bound:
the fit is local, by Levenberg-Marquardt, and on smaller spheres). Candidates per input:
``encoder`` (the released encoder's latent), ``oracle-z``, ``oracle-z+c6`` (the correction
fitted after z), ``oracle-c6`` (the correction on the encoder's latent). ``--summarize`` prints
the means next to what `brdfz encode` kept for the same inputs.

    python benchmarks/experiments/latent_oracle.py --name 2026-12-16d-latent-oracle \\
        .cache/brdfz/nbrdf/{aluminium,blue-fabric,gold-metallic-paint2,gray-plastic,natural-209,pvc,violet-acrylic,white-fabric2}.binary \\
        ../shared/data/rgl/{acrylic_felt_green_rgb,cardboard_rgb,cc_nothern_aurora_rgb,chm_light_blue_rgb,colodur_azure_4e_rgb,ilm_l3_37_matte_rgb,satin_purple_rgb,vch_golden_yellow_rgb}.bsdf
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np

# This script lives in benchmarks/experiments/; HERE is benchmarks/, where results/ is.
HERE = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.dirname(HERE))
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))  # latent_inputs

from latent_inputs import latent_input  # noqa: E402

from brdfz.bench.envmap import report_envmaps  # noqa: E402
from brdfz.bench.render import LitSphere  # noqa: E402
from brdfz.runtime.guard import FIT, GenericRenders, sphere_set  # noqa: E402
from brdfz.runtime.model import NPRuntime  # noqa: E402
from brdfz.runtime.table import table_from_mapped  # noqa: E402
from brdfz.runtime.refine import PointDecoder, fit_correction, lm  # noqa: E402

FIT_RESOLUTION, FIT_LIGHTS = 32, 512
TRUST = 1.0  # trust region: this fraction of the spread between released latents (encode: 0.2)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("files", nargs="*")
    ap.add_argument("--name", required=True)
    ap.add_argument("--iterations", type=int, default=8)
    ap.add_argument("--fit-resolution", type=int, default=FIT_RESOLUTION)
    ap.add_argument("--fit-lights", type=int, default=FIT_LIGHTS,
                    help="lights of the fitted scenes (the bench's 512: fewer, and the fit does not transfer)")
    ap.add_argument("--summarize", action="store_true",
                    help="only print the summary of an existing run next to `brdfz encode`'s gains")
    ap.add_argument("-f", "--force", action="store_true")
    args = ap.parse_args(argv)
    out = os.path.join(HERE, "results", f"{args.name}.json")
    if args.summarize:
        with open(out) as f:
            return summarize(json.load(f)["rows"])
    if os.path.exists(out) and not args.force:
        sys.exit(f"{out} exists (use -f)")
    rt = NPRuntime()
    conv = rt.conventions
    envs = report_envmaps()
    scenes = [LitSphere(e) for e in envs]
    oracle_spheres = sphere_set(tuple(LitSphere(e, args.fit_resolution, args.fit_lights) for e in envs))
    var = (TRUST * np.asarray(rt.latent_spread, np.float64)) ** 2
    rows = []
    for path in args.files:
        t0 = time.perf_counter()
        inp = latent_input(rt, path, scenes)
        name, scorer, mc, mu = inp.name, inp.scorer, inp.mean_cos, inp.mu
        oracle = GenericRenders(inp.obs, FIT, spheres=oracle_spheres)
        dec = PointDecoder(rt, *oracle.angles, mean_cos_input=mc)
        z, hist = lm(lambda z: oracle.residual(dec.fr(dec.mapped(z))), mu, mu, var, 0.01, args.iterations, 1e-3)
        z = z.astype(np.float16).astype(np.float32)  # what a latent entry stores
        row = {"name": name, "set": inp.set, "psnr": {}, "lm_energy": [round(e, 4) for e in hist],
               "z_step_in_spreads": round(float(np.sqrt(np.mean((z - mu) ** 2 / var))), 3)}
        for key, zz in (("encoder", mu), ("oracle-z", z)):
            y_grid = rt.decode_grid_mapped(zz).astype(np.float64)
            row["psnr"][key] = scorer.psnrs(table_from_mapped(y_grid, name, conv, mc))
            v, _ = fit_correction(oracle, dec, dec.mapped(zz), iterations=12)
            row["psnr"][("oracle-c6" if key == "encoder" else "oracle-z+c6")] = scorer.psnrs(
                table_from_mapped(y_grid, name, conv, mc, v))
        row["seconds"] = round(time.perf_counter() - t0, 1)
        rows.append(row)
        print(f"{name} ({row['seconds']:.0f} s, z moved {row['z_step_in_spreads']} spreads) " + "  ".join(
            f"{k} {'/'.join(f'{p:.2f}' for p in val)}" for k, val in row["psnr"].items()), flush=True)
        with open(out, "w") as f:
            json.dump({"protocol": "benchmarks/PROTOCOL.md, 128x128, 512 lights; fitted to the same three "
                       f"environments at {args.fit_resolution}x{args.fit_resolution}, {args.fit_lights} lights",
                       "command": " ".join(["python"] + sys.argv), "envs": ["default", "grace", "uffizi"],
                       "trust_region_spreads": TRUST, "rows": rows}, f, indent=1)
    summarize(rows)


SHIPPED = {"nbrdf": "2026-12-16-latent-released.json", "rgl": "2026-12-16-latent-released-rgl.json"}


def summarize(rows):
    """Mean gains over the encoder's latent per set, next to what `brdfz encode` kept for the same
    inputs (``benchmarks/latent_released.py``'s committed results)."""
    shipped = {}
    for st, fname in SHIPPED.items():
        path = os.path.join(HERE, "results", fname)
        if os.path.exists(path):
            with open(path) as f:
                shipped.update({(st, r["name"]): r["psnr"] for r in json.load(f)["rows"]})
    print("mean gain over the encoder's latent (default / Grace / Uffizi), per set:")
    for st in ("nbrdf", "rgl"):
        sub = [r for r in rows if r["set"] == st]
        if not sub:
            continue
        for k in ("oracle-z", "oracle-c6", "oracle-z+c6"):
            g = np.mean([np.array(r["psnr"][k]) - np.array(r["psnr"]["encoder"]) for r in sub], axis=0)
            print(f"  {st:5s} {k:12s} n={len(sub)} " + " / ".join(f"{x:+.2f}" for x in g))
        best = np.mean([np.max([np.array(r["psnr"][k]) for k in r["psnr"]], axis=0) - np.array(r["psnr"]["encoder"])
                        for r in sub], axis=0)
        print(f"  {st:5s} {'best of the 4':12s} n={len(sub)} " + " / ".join(f"{x:+.2f}" for x in best)
              + "   (per environment, in hindsight)")
        have = [r for r in sub if (st, r["name"]) in shipped]
        if have:
            g = np.mean([np.array(shipped[(st, r["name"])]["brdfz"]) - np.array(shipped[(st, r["name"])]["encoder"])
                         for r in have], axis=0)
            print(f"  {st:5s} {'brdfz encode':12s} n={len(have)} " + " / ".join(f"{x:+.2f}" for x in g)
                  + "   (shipped, same inputs, latent_released.py)")


if __name__ == "__main__":
    main()
