"""Does the brdfz Mitsuba plugin add error of its own? Two measurements on real archive entries.

1. Images: each entry through the plugin (mainnet: its network per sample; latent: its decoded
   table, interpolated) against the entry's decoded MERL table read the way MERL tables are read
   (floor lookup, ``interpolation=nearest``), same scene, the plugin with seed 1 and the table with
   seed 0. The noise floor is the table with seed 1 against seed 0; the target is
   PSNR >= floor - 0.5 dB.
2. Points: the table route against direct evaluation at 200,000 random direction pairs
   (cosine-distributed, both above the horizon): for latent entries the decoder itself
   (``latent="direct"``, float32 ONNX decoder; the table comes from the runtime's table decode),
   for mainnet entries the network itself (a continuous function: this isolates the interpolation
   error of the table route). Relative error of f_r, and the bench's table metric
   (RMSE of log(1 + f_r cos theta_i)).

    python benchmarks/mitsuba_plugin_vs_table.py LIB.brdfz ... [--pairs 4] --out benchmarks/results/NAME.json
    python benchmarks/mitsuba_plugin_vs_table.py --summarize benchmarks/results/NAME.json   # a --pairs run's table
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def cosine_dirs(rng, n):
    r = np.sqrt(rng.random(n))
    phi = 2 * np.pi * rng.random(n)
    x, y = r * np.cos(phi), r * np.sin(phi)
    return np.stack([x, y, np.sqrt(np.clip(1 - x * x - y * y, 1e-12, None))], 1)


def point_errors(archive, entry, n=200_000, seed=0):
    from brdfz.render.material import LatentDirectBrdf, MainnetBrdf, brdf_from_entry

    rng = np.random.default_rng(seed)
    wi, wo = cosine_dirs(rng, n), cosine_dirs(rng, n)
    t0 = time.perf_counter()
    direct = brdf_from_entry(entry, archive, latent="direct")
    assert isinstance(direct, (LatentDirectBrdf, MainnetBrdf))
    f_direct = direct.eval(wi, wo)
    t_direct = time.perf_counter() - t0
    out = {"pairs": n, "direct_kind": direct.kind, "direct_eval_s": round(t_direct, 3)}
    t0 = time.perf_counter()
    from brdfz.runtime.entry_table import decode_entry
    from brdfz.render.material import TableBrdf

    table = decode_entry(entry, archive)
    out["table_decode_s"] = round(time.perf_counter() - t0, 3)
    for interp in ("linear", "nearest"):
        tb = TableBrdf(table, "table", interp)
        t0 = time.perf_counter()
        f_tab = tb.eval(wi, wo)
        dt = time.perf_counter() - t0
        rel = np.abs(f_tab - f_direct) / np.maximum(np.abs(f_direct), 1e-3)
        ci = wi[:, 2:3]
        log_rmse = float(np.sqrt(np.mean((np.log1p(f_tab * ci) - np.log1p(f_direct * ci)) ** 2)))
        out[interp] = {"median_rel_err": round(float(np.median(rel)), 5),
                       "p99_rel_err": round(float(np.percentile(rel, 99)), 5),
                       "log_rmse": round(log_rmse, 6), "eval_s": round(dt, 3)}
    return out, table


def image_check(archive_path, entry, table, envs, resolution, spp, pairs=1):
    """Seed pair k (k = 0..pairs-1, fixed in advance): table seed 2k is the reference, the plugin
    with seed 2k+1 the test, the table with seed 2k+1 the noise floor. With pairs > 1 also: the
    plugin's own noise (plugin 2k against plugin 2k+1) and the same-seed difference (table 2k
    against plugin 2k: the samples are mostly shared, so this bounds the plugin's bias, the
    difference of the expected images: E|t - p|^2 = bias^2 + Var(t - p) >= bias^2)."""
    from brdfz.bench.render import psnr
    from brdfz.formats.merl import write_merl
    from brdfz.mitsuba.scene import render_scene, sphere_mask, sphere_scene

    mask = sphere_mask(resolution)
    res = {}
    with tempfile.TemporaryDirectory() as d:
        tp = os.path.join(d, "decoded.binary")
        write_merl(table, tp)
        table_bsdf = {"type": "brdfz", "filename": tp, "interpolation": "nearest"}
        plugin_bsdf = {"type": "brdfz", "filename": archive_path, "entry": entry.name}
        for env in envs:
            def rend(b, s):
                return render_scene(sphere_scene(b, env.pixels, resolution, spp, s), seed=s)

            if pairs == 1:  # the original single-pair measurement (its JSON layout)
                t0 = rend(table_bsdf, 0)
                t1 = rend(table_bsdf, 1)
                t0p = time.perf_counter()
                p1 = rend(plugin_bsdf, 1)
                dt = time.perf_counter() - t0p
                p0 = rend(plugin_bsdf, 0)
                floor = psnr(t0, t1, mask)
                res[env.name] = {"psnr": round(psnr(t0, p1, mask), 3), "noise_floor": round(floor, 3),
                                 "psnr_same_seed": round(psnr(t0, p0, mask), 3),
                                 "plugin_render_s": round(dt, 3)}
                print(f"  {env.name}: plugin {res[env.name]['psnr']:.2f} dB, floor {floor:.2f} dB, "
                      f"same seed {res[env.name]['psnr_same_seed']:.2f} dB", file=sys.stderr)
                continue
            t = [rend(table_bsdf, s) for s in range(2 * pairs)]
            p = [rend(plugin_bsdf, s) for s in range(2 * pairs)]
            rows = []
            for k in range(pairs):
                a, b = 2 * k, 2 * k + 1
                rows.append({"seeds": [a, b], "psnr": round(psnr(t[a], p[b], mask), 3),
                             "noise_floor": round(psnr(t[a], t[b], mask), 3),
                             "plugin_noise": round(psnr(p[a], p[b], mask), 3),
                             "psnr_same_seed": round(psnr(t[a], p[a], mask), 3)})
            diff = np.array([r["psnr"] - r["noise_floor"] for r in rows])
            # Means of the images over all seeds: their difference is the bias plus noise / sqrt(2 pairs)
            tm, pm = np.mean(t, axis=0), np.mean(p, axis=0)
            res[env.name] = {"pairs": rows,
                             "mean_psnr": round(float(np.mean([r["psnr"] for r in rows])), 3),
                             "mean_noise_floor": round(float(np.mean([r["noise_floor"] for r in rows])), 3),
                             "mean_plugin_noise": round(float(np.mean([r["plugin_noise"] for r in rows])), 3),
                             "psnr_minus_floor_mean": round(float(diff.mean()), 3),
                             "psnr_minus_floor_min": round(float(diff.min()), 3),
                             "psnr_minus_floor_max": round(float(diff.max()), 3),
                             "min_psnr_same_seed": round(float(min(r["psnr_same_seed"] for r in rows)), 3),
                             "psnr_of_seed_means": round(psnr(tm, pm, mask), 3)}
            r = res[env.name]
            print(f"  {env.name}: plugin {r['mean_psnr']:.2f} dB, floor {r['mean_noise_floor']:.2f} dB, "
                  f"plugin noise {r['mean_plugin_noise']:.2f} dB, psnr - floor {r['psnr_minus_floor_mean']:+.2f} "
                  f"({r['psnr_minus_floor_min']:+.2f} .. {r['psnr_minus_floor_max']:+.2f}), "
                  f"same seed >= {r['min_psnr_same_seed']:.2f} dB", file=sys.stderr, flush=True)
    return res


def summarize(path):
    """README table of a --pairs run: per entry the mean PSNR (floor) per environment, the worst
    environment's mean PSNR - floor, the range over single pairs, and two bounds on what the
    plugin's bias (the difference of the expected images) can cost against the floor,
    10 log10(1 + B / MSE_floor), the worst over pairs and environments: B = the same-seed MSE of a
    pair (>= bias^2, see image_check), and B = the MSE between the two renderers' images averaged
    over all 2 x pairs seeds (bias^2 + noise / (2 pairs) >= bias^2)."""
    with open(path) as f:
        d = json.load(f)
    print("| entry | kind | " + " | ".join(d["rows"][0]["images"]) + " | mean PSNR - floor, worst environment "
          "| single pairs | bias bound: same seed | bias bound: seed means |")
    print("|---|---|" + "---:|" * (len(d["rows"][0]["images"]) + 4))
    for r in d["rows"]:
        im = r["images"]
        cells = [f"{v['mean_psnr']:.2f} ({v['mean_noise_floor']:.2f})" for v in im.values()]
        we = min(im, key=lambda k: im[k]["psnr_minus_floor_mean"])
        lo = min(v["psnr_minus_floor_min"] for v in im.values())
        hi = max(v["psnr_minus_floor_max"] for v in im.values())
        bound = max(10 * np.log10(1 + 10 ** ((p["noise_floor"] - p["psnr_same_seed"]) / 10))
                    for v in im.values() for p in v["pairs"])
        bound_m = max(10 * np.log10(1 + 10 ** ((p["noise_floor"] - v["psnr_of_seed_means"]) / 10))
                      for v in im.values() for p in v["pairs"])
        print(f"| {r['entry']} | {r['kind']} | " + " | ".join(cells)
              + f" | {im[we]['psnr_minus_floor_mean']:+.2f} ({we}) | {lo:+.2f} .. {hi:+.2f} | {bound:.3f} | {bound_m:.3f} |")


def main():
    if sys.argv[1:2] == ["--summarize"]:
        return summarize(sys.argv[2])
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("archives", nargs="+")
    ap.add_argument("--envmap", action="append", default=None)
    ap.add_argument("--resolution", type=int, default=128)
    ap.add_argument("--spp", type=int, default=64)
    ap.add_argument("--variant", default="llvm_ad_rgb")
    ap.add_argument("--pairs", type=int, default=1, help="seed pairs per image (see image_check)")
    ap.add_argument("--entry", action="append", default=None, help="only these entries (all by default)")
    ap.add_argument("--out", required=True)
    a = ap.parse_args()
    import brdfz.mitsuba as bm
    from brdfz.archive import read_archive
    from brdfz.bench.envmap import load_envmap
    from brdfz.render.material import brdf_entries

    variant = bm.set_variant(a.variant, log=lambda m: print(m, file=sys.stderr))
    envs = [load_envmap(e) for e in (a.envmap or ["default"])]
    load0 = os.getloadavg()
    rows = []
    for path in a.archives:
        arc = read_archive(path)
        for e in brdf_entries(arc):
            if a.entry and e.name not in a.entry:
                continue
            print(f"{path}: {e.name} ({e.kind})", file=sys.stderr)
            pts, table = point_errors(arc, e)
            print(f"  points: {json.dumps(pts)}", file=sys.stderr)
            img = image_check(path, e, table, envs, a.resolution, a.spp, a.pairs)
            rows.append({"file": os.path.basename(path), "entry": e.name, "kind": e.kind, "points": pts,
                         "images": img})
    report = {"command": " ".join(["python"] + sys.argv), "variant": variant, "resolution": a.resolution,
              "spp": a.spp, "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
              "load_average_before_after": [load0, os.getloadavg()], "rows": rows}
    with open(a.out, "w") as f:
        json.dump(report, f, indent=1)
    print(f"wrote {a.out}", file=sys.stderr)


if __name__ == "__main__":
    main()
