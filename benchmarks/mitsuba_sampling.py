"""Data-driven (tabulated) against cosine-weighted BSDF sampling in Mitsuba: RMSE at equal spp and time.

For each entry and environment: a reference image at ``--ref-spp`` (tabulated sampling, its own
seed), then each strategy at ``--spp`` with ``--seeds`` different seeds, and the RMSE against the
reference over the sphere's pixels (linear RGB), from the MSE averaged over the seeds (Monte Carlo
noise under a light probe is heavy-tailed: one render's RMSE is an unreliable estimate of it).
Two integrator settings: ``bsdf`` (BSDF samples only: what the sampler alone achieves) and ``mis``
(one emitter sample and one BSDF sample, combined by multiple importance sampling: what a renderer
does). Environment ``white`` is a constant one (a furnace: all the variance is the BSDF
sampler's). Equal time: cosine sampling rendered with spp x (tabulated time / cosine time), times
measured on warm kernels (median over the seeds).

    python benchmarks/mitsuba_sampling.py LIB.brdfz ... --envmap white --envmap ../shared/data/envmaps/grace.exr \
        --out benchmarks/results/NAME.json
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def scene(bsdf, env, res, spp, seed, integrator):
    from brdfz.mitsuba.scene import sphere_scene

    d = sphere_scene(bsdf, env.pixels, res, spp, seed)
    if integrator == "bsdf":
        d["integrator"] = {"type": "direct", "emitter_samples": 0, "bsdf_samples": 1}
    return d


def render(bsdf, env, res, spp, seed, integrator):
    from brdfz.mitsuba.scene import render_scene

    return render_scene(scene(bsdf, env, res, spp, seed, integrator), seed=seed).astype(np.float64)


def renders(bsdf, env, res, spp, seeds, integrator):
    """Images and the median wall time over ``seeds`` renders (the first warms the kernel up)."""
    render(bsdf, env, res, spp, 12345, integrator)
    imgs, times = [], []
    for s in seeds:
        t0 = time.perf_counter()
        imgs.append(render(bsdf, env, res, spp, s, integrator))
        times.append(time.perf_counter() - t0)
    return imgs, float(np.median(times))


def rmse(imgs, ref, mask):
    return float(np.sqrt(np.mean([np.mean((i[mask] - ref[mask]) ** 2) for i in imgs])))


class _White:
    name = "white"
    pixels = np.ones((32, 64, 3), np.float32)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("archives", nargs="+", help="archives (every BRDF entry is measured)")
    ap.add_argument("--envmap", action="append", default=None, help="EXR, 'default' or 'white' (repeatable)")
    ap.add_argument("--seeds", type=int, default=4)
    ap.add_argument("--resolution", type=int, default=64)
    ap.add_argument("--spp", type=int, default=16)
    ap.add_argument("--ref-spp", type=int, default=4096)
    ap.add_argument("--variant", default="llvm_ad_rgb")
    ap.add_argument("--out", required=True)
    a = ap.parse_args()
    import brdfz.mitsuba as bm
    from brdfz.archive import read_archive
    from brdfz.bench.envmap import load_envmap
    from brdfz.mitsuba.scene import sphere_mask
    from brdfz.render.material import brdf_entries

    variant = bm.set_variant(a.variant, log=lambda m: print(m, file=sys.stderr))
    envs = [_White() if e == "white" else load_envmap(e) for e in (a.envmap or ["white"])]
    seeds = list(range(1, a.seeds + 1))
    mask = sphere_mask(a.resolution)
    rows = []
    for path in a.archives:
        for e in brdf_entries(read_archive(path)):
            base = {"type": "brdfz", "filename": path, "entry": e.name}
            tab, cos = dict(base, sampling="tabulated"), dict(base, sampling="cosine")
            row = {"file": os.path.basename(path), "entry": e.name, "kind": e.kind}
            for env in envs:
                for integ in ("bsdf", "mis"):
                    ref = render(tab, env, a.resolution, a.ref_spp, 1000, integ)
                    ref2 = render(tab, env, a.resolution, a.ref_spp, 2000, integ)
                    imgs_t, t_t = renders(tab, env, a.resolution, a.spp, seeds, integ)
                    imgs_c, t_c = renders(cos, env, a.resolution, a.spp, seeds, integ)
                    spp_eq = max(1, int(round(a.spp * t_t / t_c)))
                    imgs_ce, _ = renders(cos, env, a.resolution, spp_eq, seeds, integ)
                    r = {"rmse_tabulated": rmse(imgs_t, ref, mask), "rmse_cosine": rmse(imgs_c, ref, mask),
                         "rmse_cosine_equal_time": rmse(imgs_ce, ref, mask), "cosine_spp_equal_time": spp_eq,
                         "seconds_tabulated": round(t_t, 4), "seconds_cosine": round(t_c, 4),
                         # the reference's own noise at ref_spp, from a second reference
                         "reference_noise_rmse": rmse([ref2], ref, mask) / np.sqrt(2)}
                    r["ratio_equal_spp"] = r["rmse_cosine"] / r["rmse_tabulated"]
                    r["ratio_equal_time"] = r["rmse_cosine_equal_time"] / r["rmse_tabulated"]
                    row[f"{env.name}/{integ}"] = r
                    print(f"{e.name} ({e.kind}) {env.name}/{integ}: tabulated {r['rmse_tabulated']:.4g}, cosine "
                          f"{r['rmse_cosine']:.4g} (x{r['ratio_equal_spp']:.2f}); equal time ({spp_eq} spp) "
                          f"{r['rmse_cosine_equal_time']:.4g} (x{r['ratio_equal_time']:.2f}); ref noise "
                          f"{r['reference_noise_rmse']:.3g}", file=sys.stderr)
            rows.append(row)
    report = {"command": " ".join(["python"] + sys.argv), "variant": variant, "envmaps": [e.name for e in envs],
              "seeds": seeds,
              "resolution": a.resolution, "spp": a.spp, "ref_spp": a.ref_spp,
              "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), "load_average": os.getloadavg(),
              "rows": rows}
    with open(a.out, "w") as f:
        json.dump(report, f, indent=1)
    print(f"wrote {a.out}", file=sys.stderr)


if __name__ == "__main__":
    main()
