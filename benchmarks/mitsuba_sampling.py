"""Data-driven (tabulated) against cosine-weighted BSDF sampling in Mitsuba: RMSE at equal spp and time.

For each entry, environment and integrator: a reference image at ``--ref-spp`` (tabulated
sampling), then each strategy at ``--spp`` with ``--seeds`` different seeds, and the RMSE against
the reference over the pixels that lie wholly on the sphere (linear RGB; a pixel on the sphere's
outline also averages the background, whose noise no BSDF sampler changes), from the MSE averaged
over the seeds (Monte Carlo noise under a light probe is heavy-tailed: one render's RMSE is an
unreliable estimate of it). The reference's own noise (from a second reference, another seed) and
the RMSE between the tabulated and a cosine reference at ``--ref-spp`` (both strategies converge
to the same image: a bias check) are reported next to it.

Integrators: ``bsdf`` (Mitsuba's ``direct`` with emitter_samples=0: light found by BSDF samples
only, what the sampler alone achieves) and ``mis`` (``direct`` with one emitter sample and one BSDF
sample combined by multiple importance sampling: what a renderer does). Environment ``white`` is a
constant one (a furnace: all the variance is the BSDF sampler's). Equal time: cosine sampling
rendered with spp x (tabulated time / cosine time), the times of warm renders at ``--ref-spp``
(so that per-render overhead does not count).

    python benchmarks/mitsuba_sampling.py LIB.brdfz ... --envmap white --envmap ../shared/data/envmaps/grace.exr \
        --out benchmarks/results/NAME.json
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


def scene(bsdf, env, res, spp, seed, integrator):
    from brdfz.mitsuba.scene import sphere_scene

    d = sphere_scene(bsdf, env.pixels, res, spp, seed)
    if integrator == "bsdf":
        d["integrator"] = {"type": "direct", "emitter_samples": 0, "bsdf_samples": 1}
    return d


def render(bsdf, env, res, spp, seed, integrator):
    from brdfz.mitsuba.scene import render_scene

    return render_scene(scene(bsdf, env, res, spp, seed, integrator), seed=seed).astype(np.float64)


def rmse(imgs, ref, mask):
    return float(np.sqrt(np.mean([np.mean((i[mask] - ref[mask]) ** 2) for i in imgs])))


def where_the_error_is(imgs_t, imgs_c, ref, mask) -> dict:
    """Where the RMSE comes from: the gain over the dimmer half of the pixels (by reference
    luminance), the gain in relative MSE (each pixel's squared error over its reference value
    squared, plus 1% of the mean's square), and the share of the cosine MSE in the brightest 5%."""
    lum = ref[mask] @ np.array([0.2126, 0.7152, 0.0722])
    dim = lum <= np.median(lum)
    bright = lum >= np.quantile(lum, 0.95)
    denom = (lum ** 2 + 0.01 * lum.mean() ** 2)[:, None]

    def per_pixel(imgs):
        return np.mean([(i[mask] - ref[mask]) ** 2 for i in imgs], axis=0)

    et, ec = per_pixel(imgs_t), per_pixel(imgs_c)
    return {"ratio_equal_spp_dim_half": float(np.sqrt(ec[dim].mean() / et[dim].mean())),
            "ratio_equal_spp_relative": float(np.sqrt((ec / denom).mean() / (et / denom).mean())),
            "cosine_mse_share_brightest_5pct": float(ec[bright].sum() / ec.sum()),
            "tabulated_mse_share_brightest_5pct": float(et[bright].sum() / et.sum())}


def env_stats(pixels) -> dict:
    """How peaked an environment is: relative variance of a uniform-direction estimate of its mean
    luminance, and the share of its energy in its brightest 1% of solid angle."""
    lum = np.asarray(pixels, np.float64)[..., :3] @ np.array([0.2126, 0.7152, 0.0722])
    h, w = lum.shape
    sa = np.sin((np.arange(h) + 0.5) / h * np.pi)[:, None] * np.ones((1, w))
    m1, m2 = (lum * sa).sum() / sa.sum(), (lum ** 2 * sa).sum() / sa.sum()
    order = np.argsort(lum.ravel())[::-1]
    cum_sa = np.cumsum(sa.ravel()[order]) / sa.sum()
    cum_e = np.cumsum((lum * sa).ravel()[order]) / (lum * sa).sum()
    return {"uniform_relative_variance": float(m2 / m1 ** 2 - 1),
            "energy_in_brightest_1pct": float(cum_e[np.searchsorted(cum_sa, 0.01)])}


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
    ap.add_argument("--integrator", action="append", choices=["bsdf", "mis"], default=None)
    ap.add_argument("--entry", action="append", default=None, help="only these entries (repeatable)")
    ap.add_argument("--sampler-settings", default=None, metavar="JSON",
                    help='tabulated sampler settings other than the defaults, e.g. \'{"n_u": 256, "n_v": 256}\' '
                         "(how much a finer table would still gain: an upper bound for this sampler family)")
    ap.add_argument("--out", required=True)
    a = ap.parse_args()
    import brdfz.mitsuba as bm
    from brdfz.archive import read_archive
    from brdfz.bench.envmap import load_envmap
    from brdfz.mitsuba.scene import sphere_mask
    from brdfz.render.material import brdf_entries

    variant = bm.set_variant(a.variant, log=lambda m: print(m, file=sys.stderr))
    settings = None
    if a.sampler_settings:
        import brdfz.mitsuba.plugin as plugin
        from brdfz.render.sampler import SamplerSettings, TabulatedSampler

        # The plugin has no scene parameter for these (the defaults are what users get); the
        # benchmark swaps the class the plugin builds its sampler from.
        try:
            settings = SamplerSettings(**json.loads(a.sampler_settings))
        except (ValueError, TypeError) as err:  # not JSON, or a key SamplerSettings does not have
            ap.error(f"--sampler-settings {a.sampler_settings!r}: {err}")

        class _Configured(TabulatedSampler):
            def __init__(self, brdf, _settings=None):
                super().__init__(brdf, settings)

        plugin.TabulatedSampler = _Configured
    envs = [_White() if e == "white" else load_envmap(e) for e in (a.envmap or ["white"])]
    seeds = list(range(1, a.seeds + 1))
    mask = sphere_mask(a.resolution, interior=True)
    rows = []
    for path in a.archives:
        for e in brdf_entries(read_archive(path)):
            if a.entry and e.name not in a.entry:
                continue
            base = {"type": "brdfz", "filename": path, "entry": e.name}
            tab, cos = dict(base, sampling="tabulated"), dict(base, sampling="cosine")
            row = {"file": os.path.basename(path), "entry": e.name, "kind": e.kind}
            for env in envs:
                for integ in a.integrator or ["bsdf", "mis"]:
                    ref = render(tab, env, a.resolution, a.ref_spp, 1000, integ)  # also warms the kernel
                    t0 = time.perf_counter()
                    ref2 = render(tab, env, a.resolution, a.ref_spp, 2000, integ)
                    t_t = time.perf_counter() - t0
                    ref_cos = render(cos, env, a.resolution, a.ref_spp, 3000, integ)
                    t0 = time.perf_counter()
                    render(cos, env, a.resolution, a.ref_spp, 4000, integ)
                    t_c = time.perf_counter() - t0
                    imgs_t = [render(tab, env, a.resolution, a.spp, s, integ) for s in seeds]
                    imgs_c = [render(cos, env, a.resolution, a.spp, s, integ) for s in seeds]
                    spp_eq = max(1, int(round(a.spp * t_t / t_c)))
                    imgs_ce = [render(cos, env, a.resolution, spp_eq, s, integ) for s in seeds]
                    r = {"rmse_tabulated": rmse(imgs_t, ref, mask), "rmse_cosine": rmse(imgs_c, ref, mask),
                         "rmse_cosine_equal_time": rmse(imgs_ce, ref, mask), "cosine_spp_equal_time": spp_eq,
                         "seconds_tabulated_ref_spp": round(t_t, 3), "seconds_cosine_ref_spp": round(t_c, 3),
                         # the reference's own noise at ref_spp, from a second reference
                         "reference_noise_rmse": rmse([ref2], ref, mask) / np.sqrt(2),
                         # tabulated against cosine reference (same spp): noise of both, plus any bias
                         "rmse_reference_tabulated_vs_cosine": rmse([ref_cos], ref, mask),
                         "mean_pixel": float(ref[mask].mean())}
                    r["ratio_equal_spp"] = r["rmse_cosine"] / r["rmse_tabulated"]
                    r["ratio_equal_time"] = r["rmse_cosine_equal_time"] / r["rmse_tabulated"]
                    r.update(where_the_error_is(imgs_t, imgs_c, ref, mask))
                    row[f"{env.name}/{integ}"] = r
                    print(f"{e.name} ({e.kind}) {env.name}/{integ}: tabulated {r['rmse_tabulated']:.4g}, cosine "
                          f"{r['rmse_cosine']:.4g} (x{r['ratio_equal_spp']:.2f}); equal time ({spp_eq} spp) "
                          f"{r['rmse_cosine_equal_time']:.4g} (x{r['ratio_equal_time']:.2f}); ref noise "
                          f"{r['reference_noise_rmse']:.3g}, tab vs cos ref {r['rmse_reference_tabulated_vs_cosine']:.3g}; "
                          f"dim half x{r['ratio_equal_spp_dim_half']:.2f}, relative x{r['ratio_equal_spp_relative']:.2f}, "
                          f"cosine MSE in the brightest 5% {r['cosine_mse_share_brightest_5pct']:.2f}",
                          file=sys.stderr)
            rows.append(row)
    report = {"command": " ".join(["python"] + sys.argv), "variant": variant, "envmaps": [e.name for e in envs],
              "envmap_stats": {e.name: env_stats(e.pixels) for e in envs},
              "seeds": seeds, "mask": "pixels wholly on the sphere",
              "resolution": a.resolution, "spp": a.spp, "ref_spp": a.ref_spp,
              "sampler_settings": None if settings is None else dataclasses.asdict(settings),
              "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), "load_average": os.getloadavg(),
              "rows": rows}
    with open(a.out, "w") as f:
        json.dump(report, f, indent=1)
    print(f"wrote {a.out}", file=sys.stderr)


if __name__ == "__main__":
    main()
