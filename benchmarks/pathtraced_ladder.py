"""Every level of the size knob as a user renders it: path-traced in Mitsuba 3 against the measurement.

Scene (``brdfz.mitsuba.scene.pathtraced_scene``): ``llvm_ad_rgb``, ``path`` with max_depth 2, a unit
sphere seen in perspective from 4 units with a 30 degree field, 128x128, 256 spp, ``uffizi.exr``.
Reference: for an RGL file Mitsuba's own ``measured`` plugin on the original file; for an NBRDF
table the table itself through the ``brdfz`` plugin. Every entry is rendered through the ``brdfz``
plugin on the entry file (a mainNet evaluates its network per sample, a latent its decoded table),
with its own importance sampling. Each row: PSNR (peak = the reference's brightest pixel, sphere
pixels) at each seed, its mean, the noise floor (the reference against itself at another seed),
the brightest pixel over the reference's (fireflies), and the energy check of
``brdfz.runtime.plausible`` on what is rendered.

Rows per input: ``table`` (an RGL file's own MERL table, the official reader's interpolation at the
bin centres), ``nbrdf`` (NBRDF's released fit of an RGL file, ``../shared/data/nbrdf``), the levels
``tiny``, ``small``, ``default``, ``large`` (``brdfz encode --level``), ``convert`` (the tiny
entry through ``brdfz convert --to mainnet``). Entries are kept in ``--cache`` so that a rerun
renders the same entries (``--fresh`` encodes again).

    python benchmarks/pathtraced_ladder.py --rgl chm_light_blue_rgb,satin_purple_rgb \\
        --nbrdf aluminium,ss440 --out benchmarks/results/DATE-pathtraced-ladder.json
    python benchmarks/pathtraced_ladder.py --summarize benchmarks/results/DATE-pathtraced-ladder.json
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import platform
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

SHARED = os.environ.get("BRDFZ_SHARED") or os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "shared")
LEVELS = ("tiny", "small", "default", "large")


def _cpu() -> str:
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor()


def encode_entries(path: str, name: str, cache: str, fresh: bool, log) -> dict:
    """level -> (entry file, encode seconds) for one input, made once into ``cache``."""
    import brdfz
    from brdfz.archive import read_archive
    from brdfz.runtime.mainnet.convert import convert_entry

    out = {}
    for lv in LEVELS + ("convert",):
        target = os.path.join(cache, f"{name}.{lv}.brdfz")
        meta = target + ".json"
        if os.path.exists(target) and os.path.exists(meta) and not fresh:
            out[lv] = (target, json.load(open(meta)))
            continue
        t = time.perf_counter()
        if lv == "convert":
            tiny = read_archive(out["tiny"][0])
            mainnet, _ = convert_entry(tiny.entries[0], tiny)
            lib = brdfz.Archive([brdfz.api.Entry(mainnet)])
            info = {"seconds": round(time.perf_counter() - t, 2)}
        else:
            entry = brdfz.encode(path, level=lv, name=name)
            lib = brdfz.Archive([entry])
            info = {"seconds": round(time.perf_counter() - t, 2), "stored_level": entry.encoding.get("level"),
                    "fallbacks": entry.encoding.get("fallbacks", {})}
        with open(target, "wb") as f:
            f.write(lib.to_bytes())
        json.dump(info, open(meta, "w"))
        out[lv] = (target, info)
        log(f"  encoded {lv} in {info['seconds']} s")
    return out


def energy_of_entry(path: str) -> dict:
    from brdfz.archive import LatentEntry, read_archive
    from brdfz.runtime.entry_table import runtime_for
    from brdfz.runtime import plausible

    arch = read_archive(path)
    e = arch.entries[0]
    if isinstance(e, LatentEntry):
        v = plausible.latent_check(runtime_for(e, arch), e, None)
    else:
        v = plausible.mainnet_check(e.layers, None)
    return dict(v.to_dict(), energy_ok_vs_1=v.energy_ok)


METHODS = ("table", "nbrdf") + LEVELS + ("convert",)


def summary(report: dict) -> str:
    """Markdown: PSNR (mean over the seeds) per input and method, the noise floor, the set means,
    and the worst peak ratio and albedo of each method."""
    rows = report["rows"]
    inputs = list(dict.fromkeys(r["input"] for r in rows))
    cell = {(r["input"], r["method"]): r for r in rows}
    out = ["| input | noise floor | " + " | ".join(METHODS) + " |", "|---|---:|" + "---:|" * len(METHODS)]
    for name in inputs:
        any_row = next(r for r in rows if r["input"] == name)
        vals = [f"{cell[(name, m)]['psnr_mean']:.2f}" if (name, m) in cell else "" for m in METHODS]
        out.append(f"| {name} ({any_row['set']}) | {any_row['noise_floor']:.2f} | " + " | ".join(vals) + " |")
    for set_name in ("rgl", "nbrdf"):
        names = [n for n in inputs if cell.get((n, "tiny"), {}).get("set") == set_name]
        if not names:
            continue
        vals = []
        for m in METHODS:
            ps = [cell[(n, m)]["psnr_mean"] for n in names if (n, m) in cell]
            vals.append(f"**{np.mean(ps):.2f}**" if len(ps) == len(names) else "")
        out.append(f"| mean, {len(names)} {set_name.upper()} | | " + " | ".join(vals) + " |")
    peaks = [f"{m} {max(r['peak_ratio'] for r in rows if r['method'] == m):.2f}" for m in METHODS
             if any(r["method"] == m for r in rows)]
    albedo = [f"{m} {max(r['energy']['albedo_max'] for r in rows if r['method'] == m):.3g}" for m in METHODS
              if any(r["method"] == m for r in rows)]
    out += ["", "Brightest pixel over the reference's, worst input: " + ", ".join(peaks) + ".",
            "Largest directional albedo (0 to 89.9 degrees), worst input: " + ", ".join(albedo) + "."]
    return "\n".join(out)


def main(argv=None) -> int:
    if argv is None and len(sys.argv) == 3 and sys.argv[1] == "--summarize":
        print(summary(json.load(open(sys.argv[2]))))
        return 0
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--rgl", default="", help="comma-separated RGL file stems of ../shared/data/rgl")
    ap.add_argument("--nbrdf", default="", help="comma-separated NBRDF material names")
    ap.add_argument("--seeds", default="4,5")
    ap.add_argument("--spp", type=int, default=256)
    ap.add_argument("--resolution", type=int, default=128)
    ap.add_argument("--envmap", default="uffizi.exr")
    ap.add_argument("--cache", default=".cache/pathtraced-ladder")
    ap.add_argument("--fresh", action="store_true")
    ap.add_argument("--reuse", default=None,
                    help="an earlier report: rows of entries with the same bytes (sha256) and the same scene are copied")
    ap.add_argument("--out", required=True)
    args = ap.parse_args(argv)

    import brdfz.mitsuba as bm
    from brdfz.bench.envmap import load_envmap
    from brdfz.corpus.nbrdf import NbrdfFits
    from brdfz.formats import load_observations
    from brdfz.formats.merl import write_merl
    from brdfz.mitsuba.scene import pathtraced_mask, pathtraced_scene, render_scene
    from brdfz.runtime import plausible
    from brdfz.runtime.mainnet.input_fit import observations_table

    variant = bm.set_variant("llvm_ad_rgb")
    env = load_envmap(os.path.join(SHARED, "data", "envmaps", args.envmap))
    seeds = [int(s) for s in args.seeds.split(",")]
    mask = pathtraced_mask(args.resolution)
    os.makedirs(args.cache, exist_ok=True)
    log = lambda m: print(m, file=sys.stderr, flush=True)  # noqa: E731
    rgl_nbrdf = NbrdfFits(os.path.join(SHARED, "data", "nbrdf", "rgl_nbrdf_shared.npz"))
    merl_nbrdf = NbrdfFits(os.path.join(SHARED, "data", "nbrdf", "merl_nbrdf_shared.npz"))

    def render(bsdf, seed):
        img = render_scene(pathtraced_scene(bsdf, env.pixels, args.resolution, args.spp, seed), seed=seed)
        return np.where(mask[..., None], img.astype(np.float64), 0.0)

    def score(ref, img):
        mse = float(np.mean((img - ref)[mask] ** 2))
        return 10 * np.log10(float(ref.max()) ** 2 / mse) if mse > 0 else float("inf")

    previous = {}
    if args.reuse:
        old = json.load(open(args.reuse))
        for r in old.get("rows", []):
            if "sha256" in r:
                previous[(r["input"], r["method"], r["sha256"])] = r
    inputs = [("rgl", n) for n in args.rgl.split(",") if n] + [("nbrdf", n) for n in args.nbrdf.split(",") if n]
    report = {"scene": {"variant": variant, "integrator": "path max_depth 2", "camera": "perspective, 4 units, fov 30",
                        "resolution": args.resolution, "spp": args.spp, "envmap": args.envmap, "seeds": seeds},
              "cpu": _cpu(), "rows": []}
    for source, name in inputs:
        t_in = time.perf_counter()
        log(f"{name} ({source})")
        if source == "rgl":
            path = os.path.join(SHARED, "data", "rgl", name + ".bsdf")
            obs = load_observations(path)
            ref_bsdf = {"type": "measured", "filename": os.path.abspath(path)}
            table_path = os.path.join(args.cache, f"{name}.table.binary")
            if not os.path.exists(table_path):
                from brdfz.brdf import MerlTable

                write_merl(MerlTable.from_function(obs.interpolant, name=name), table_path, force=True)
            extra = {"table": table_path}
            if name in rgl_nbrdf.names:
                nb_path = os.path.join(args.cache, f"{name}.nbrdf.binary")
                if not os.path.exists(nb_path):
                    write_merl(rgl_nbrdf.table(name), nb_path, force=True)
                extra["nbrdf"] = nb_path
        else:
            path = os.path.join(args.cache, f"{name}.binary")
            if not os.path.exists(path):
                write_merl(merl_nbrdf.table(name), path, force=True)
            obs = load_observations(path)
            ref_bsdf = {"type": "brdfz", "filename": os.path.abspath(path)}
            extra = {}
        ref_energy = plausible.input_albedo(obs).to_dict()
        entries = encode_entries(path, name, args.cache, args.fresh, log)
        refs = {s: render(ref_bsdf, s) for s in seeds}
        noise = score(refs[seeds[0]], render(ref_bsdf, seeds[0] + 100))
        ref_peak = max(float(r.max()) for r in refs.values())
        rows = []
        for method, file_path in list(extra.items()) + [(lv, entries[lv][0]) for lv in entries]:
            digest = hashlib.sha256(open(file_path, "rb").read()).hexdigest()
            if (name, method, digest) in previous:
                rows.append(dict(previous[(name, method, digest)], **({"seconds": entries[method][1]["seconds"]}
                                                                       if method in entries else {})))
                log(f"  {method:8s} {rows[-1]['psnr_mean']:7.2f} dB  (the same entry as in {args.reuse})")
                continue
            ps, peaks = [], []
            for s in seeds:
                img = render({"type": "brdfz", "filename": os.path.abspath(file_path)}, s)
                ps.append(score(refs[s], img))
                peaks.append(float(img.max()))
            if method in extra:
                table = load_observations(file_path)
                en = plausible.table_albedo(observations_table(table)).to_dict()
                info = {}
            else:
                en = energy_of_entry(file_path)
                info = entries[method][1]
            row = {"input": name, "set": source, "method": method, "psnr": [round(p, 3) for p in ps],
                   "psnr_mean": round(float(np.mean(ps)), 3), "noise_floor": round(noise, 3),
                   "peak_ratio": round(max(peaks) / ref_peak, 4), "energy": en, "bytes": os.path.getsize(file_path),
                   "sha256": digest, **info}
            rows.append(row)
            log(f"  {method:8s} {row['psnr_mean']:7.2f} dB  peak x{row['peak_ratio']:.3g}  albedo {en['albedo_max']}")
        report["rows"] += rows
        report.setdefault("inputs", {})[name] = {"reference_energy": ref_energy, "seconds": round(time.perf_counter() - t_in, 1)}
        with open(args.out, "w") as f:
            json.dump(report, f, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
