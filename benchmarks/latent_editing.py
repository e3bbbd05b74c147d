"""Latent editing numbers (issue 14): blend smoothness, trait-edit signs, neighbours, explorer cost.

    python benchmarks/latent_editing.py --name 2026-12-16-latent-editing [-f]

1. Real materials are encoded with the real CLI (``brdfz encode``, default model, latent mode):
   NBRDF's MERL tables (.cache/brdfz/nbrdf/*.binary, ``brdfz corpus materialize --nbrdf``) and
   the RGL files (../shared/data/rgl). Encoded once into .cache/brdfz/edit/inputs.brdfz.
2. Smoothness: 11 steps t = 0, 0.1, ..., 1 between 3 pairs; at each step the measured albedo and
   lobe width (``brdfz.edit.measure``, from f_r itself); a pair passes if one property is monotone
   and its largest step is at most 3x its mean step. A thumbnail strip per pair. The 3 pairs
   (``PAIRS``) are the ones fixed when this benchmark was written (commit f6d301d), before any
   blend was measured, one of each kind (a MERL plastic to a MERL metal, a diffuse MERL fabric to
   a near-mirror MERL phenolic, an RGL diffuse material to an RGL satin); they are not changed
   after seeing results, and every pair of the 7 inputs and 30 random pairs of the
   released latents are reported too. ``--parts geodesic``: the same pairs along a geodesic of
   the decoder's pull-back metric (``brdfz.edit.geodesic``) instead of the straight line;
   ``--parts diagnostics``: the checks that the failures are the decoder's, not the measures';
   ``--parts appearance`` (the 3 pairs and every pair of the 7 inputs), ``appearance-chosen`` (the
   3 pairs) and ``appearance-released`` (the 30 released pairs): along the appearance path
   (``brdfz.edit.appearance``, the geodesic of what a viewer sees), with seconds per path;
   ``--brightness-weight 0``: the same without its brightness coordinate (an ablation).
3. Trait edits: 5 traits x 5 materials, +0.5 along the unit direction; the measured property that
   the trait names (chosen before measuring: bright -> albedo up, glossy -> lobe width down,
   rough -> lobe width up, matte -> specular contrast down, diffred -> diffuse red share up)
   must move the right way.
4. Neighbours: a 100-entry library of the released latents of the 100 MERL materials
   (npbrdf_reference.npz: that model's own latents, written as latent entries of the default
   model); rendering PSNR to the 5 nearest by latent distance against 5 random others.
5. ``brdfz explore`` on that library: wall time (2 threads, whatever else runs: the load average
   is recorded), page size; a Playwright screenshot of the page for the README (docs/explorer.png).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

import numpy as np

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, REPO)

NBRDF = os.path.join(REPO, ".cache", "brdfz", "nbrdf")
RGL = os.path.join(REPO, "..", "shared", "data", "rgl")
CACHE = os.path.join(REPO, ".cache", "brdfz", "edit")
RESULTS = os.path.join(REPO, "benchmarks", "results")

PAIRS = [("gray-plastic", "brass"), ("blue-fabric", "specular-violet-phenolic"),
         ("cardboard_rgb", "satin_purple_rgb")]
TRAIT_MATERIALS = ["gray-plastic", "brass", "blue-fabric", "yellow-matte-plastic", "specular-violet-phenolic"]
TRAITS = [("bright", "albedo", +1), ("glossy", "lobe_width", -1), ("rough", "lobe_width", +1),
          ("matte", "specular_contrast", -1), ("diffred", "diffuse_red", +1)]
AMOUNT = 0.5
STEPS = 11


def brdfz(*args, env=None):
    t0 = time.perf_counter()
    r = subprocess.run([sys.executable, "-m", "brdfz.cli.main", *map(str, args)], capture_output=True, text=True,
                       env=env, cwd=REPO)
    if r.returncode:
        raise SystemExit(f"brdfz {' '.join(map(str, args))} failed: {r.stderr.strip()}")
    return r.stdout, time.perf_counter() - t0


def inputs_library(force: bool, refine: bool = True) -> str:
    path = os.path.join(CACHE, "inputs.brdfz" if refine else "inputs-norefine.brdfz")
    if os.path.exists(path) and not force:
        return path
    os.makedirs(CACHE, exist_ok=True)
    names = sorted({n for p in PAIRS for n in p} | set(TRAIT_MATERIALS))
    files = []
    for n in names:
        f = os.path.join(RGL, n + ".bsdf") if n.endswith("_rgb") else os.path.join(NBRDF, n + ".binary")
        if not os.path.exists(f):
            raise SystemExit(f"{f} missing (brdfz corpus materialize --nbrdf; ../shared/data/rgl)")
        files.append(f)
    brdfz("encode", *files, "-o", path, "-f", "-q", *([] if refine else ["--no-refine"]))
    return path


def smoothness(arc, space, scene, exposure, out_dir):
    from brdfz.bench.png import png_bytes, side_by_side, tonemap
    from brdfz.edit.measure import albedo, lobe_width
    from brdfz.edit.mix import blend

    rows = []
    for a, b in PAIRS:
        ea, eb = arc[a], arc[b]
        curve, thumbs = [], []
        for t in np.linspace(0, 1, STEPS):
            z, corr, mc = blend([ea, eb], [1 - t, t])
            f = space.brdf(z, mc, corr)
            curve.append({"t": round(float(t), 2), "albedo": albedo(f), "lobe_width": lobe_width(f)})
            thumbs.append(tonemap(scene.render(f), exposure))
        props = {p: pair_passes([c[p] for c in curve]) for p in ("albedo", "lobe_width")}
        strip = f"pair-{a}--{b}.png"
        with open(os.path.join(out_dir, strip), "wb") as fh:
            fh.write(png_bytes(side_by_side(*thumbs)))
        rows.append({"a": a, "b": b, "mean_cos": mc, "curve": curve, "properties": props, "strip": strip,
                     "passes": any(v["passes"] for v in props.values())})
    return rows


def pair_passes(values) -> dict:
    v = np.asarray(values, np.float64)
    d = np.diff(v)
    mono = bool(np.all(d >= 0) or np.all(d <= 0))
    mean = float(np.mean(np.abs(d)))
    ratio = float(np.max(np.abs(d)) / mean) if mean > 0 else 0.0
    return {"monotone": mono, "max_step_over_mean": round(ratio, 3), "passes": mono and ratio <= 3}


def all_pairs(arc, space):
    """The same criterion on every pair of the encoded inputs (no thumbnails)."""
    from brdfz.edit.mix import blend

    ents = arc.latents()
    rows = []
    for i in range(len(ents)):
        for j in range(i + 1, len(ents)):
            steps = (blend([ents[i], ents[j]], [1 - t, t]) for t in np.linspace(0, 1, STEPS))
            curves = _curves(space.brdf(z, mc, corr) for z, corr, mc in steps)
            props = {p: pair_passes(v) for p, v in curves.items()}
            props["log_lobe_width"] = pair_passes(np.log10(curves["lobe_width"]))
            rows.append({"a": ents[i].name, "b": ents[j].name, "properties": props})
    n = len(rows)
    count = {p: sum(r["properties"][p]["passes"] for r in rows) for p in ("albedo", "lobe_width", "log_lobe_width")}
    either = sum(r["properties"]["albedo"]["passes"] or r["properties"]["lobe_width"]["passes"] for r in rows)
    mono = {p: sum(r["properties"][p]["monotone"] for r in rows) for p in ("albedo", "lobe_width")}
    return {"pairs": n, "passes": count, "passes_albedo_or_lobe_width": either, "monotone": mono, "rows": rows}


def released_pairs(space, n: int = 30, seed: int = 0):
    """The criterion on ``n`` random pairs of the released latents of the 100 MERL materials."""
    from brdfz.corpus.reference import ReferenceModel, is_epfl

    ref = ReferenceModel()
    names = [m for m in ref.names if not is_epfl(m)]
    rng = np.random.default_rng(seed)
    rows = []
    for _ in range(n):
        a, b = rng.choice(len(names), 2, replace=False)
        za, zb = ref.latent(names[a]).astype(np.float64), ref.latent(names[b]).astype(np.float64)
        curves = _curves(space.brdf(((1 - t) * za + t * zb).astype(np.float32)) for t in np.linspace(0, 1, STEPS))
        rows.append({"a": names[a], "b": names[b], "properties": {p: pair_passes(v) for p, v in curves.items()}})
    count = {p: sum(r["properties"][p]["passes"] for r in rows) for p in ("albedo", "lobe_width")}
    mono = {p: sum(r["properties"][p]["monotone"] for r in rows) for p in ("albedo", "lobe_width")}
    either = sum(r["properties"]["albedo"]["passes"] or r["properties"]["lobe_width"]["passes"] for r in rows)
    return {"pairs": n, "seed": seed, "passes": count, "passes_albedo_or_lobe_width": either, "monotone": mono,
            "rows": rows}


def _curves(brdfs) -> dict:
    """Albedo and lobe width along a blend, from its tables one at a time (each is large)."""
    from brdfz.edit.measure import albedo, lobe_width

    curves = {"albedo": [], "lobe_width": []}
    for f in brdfs:
        curves["albedo"].append(albedo(f))
        curves["lobe_width"].append(lobe_width(f))
    return curves


def _curve_props(curves) -> dict:
    return {p: pair_passes(v) for p, v in curves.items()}


def _count(rows, n, extra=None) -> dict:
    count = {p: sum(r["properties"][p]["passes"] for r in rows) for p in ("albedo", "lobe_width")}
    mono = {p: sum(r["properties"][p]["monotone"] for r in rows) for p in ("albedo", "lobe_width")}
    either = sum(r["properties"]["albedo"]["passes"] or r["properties"]["lobe_width"]["passes"] for r in rows)
    return {"pairs": n, "passes": count, "passes_albedo_or_lobe_width": either, "monotone": mono, "rows": rows,
            **(extra or {})}


def geodesic_part(arc, space, scene, exposure, out_dir, seed: int = 0, n_released: int = 30):
    """Blend smoothness along the geodesic path (``brdfz.edit.geodesic``): the 3 pairs (curves and
    strips), every pair of the 7 inputs, and the same 30 random pairs of the released latents."""
    from brdfz.bench.png import png_bytes, side_by_side, tonemap
    from brdfz.corpus.reference import ReferenceModel, is_epfl
    from brdfz.edit.geodesic import geodesic_blends, geodesic_path, path_point
    from brdfz.edit.measure import albedo, lobe_width

    ts = np.linspace(0, 1, STEPS)
    t0 = time.perf_counter()
    chosen = []
    for a, b in PAIRS:
        blends, info = geodesic_blends([arc[a], arc[b]], ts, space)
        curve, thumbs = [], []
        for t, (z, corr, mc) in zip(ts, blends):
            f = space.brdf(z, mc, corr)
            curve.append({"t": round(float(t), 2), "albedo": albedo(f), "lobe_width": lobe_width(f)})
            thumbs.append(tonemap(scene.render(f), exposure))
        props = _curve_props({p: [c[p] for c in curve] for p in ("albedo", "lobe_width")})
        strip = f"geodesic-{a}--{b}.png"
        with open(os.path.join(out_dir, strip), "wb") as fh:
            fh.write(png_bytes(side_by_side(*thumbs)))
        chosen.append({"a": a, "b": b, "curve": curve, "properties": props, "strip": strip, "path": info,
                       "passes": any(v["passes"] for v in props.values())})
    ents = arc.latents()
    rows = []
    for i in range(len(ents)):
        for j in range(i + 1, len(ents)):
            blends, info = geodesic_blends([ents[i], ents[j]], ts, space)
            curves = _curves(space.brdf(z, mc, corr) for z, corr, mc in blends)
            rows.append({"a": ents[i].name, "b": ents[j].name, "properties": _curve_props(curves), "path": info})
    ref = ReferenceModel()
    names = [m for m in ref.names if not is_epfl(m)]
    rng = np.random.default_rng(seed)  # the same pairs as released_pairs
    rel = []
    for _ in range(n_released):
        a, b = rng.choice(len(names), 2, replace=False)
        Z, info = geodesic_path(space, ref.latent(names[a]), ref.latent(names[b]))
        curves = _curves(space.brdf(path_point(Z, t)) for t in ts)
        rel.append({"a": names[a], "b": names[b], "properties": _curve_props(curves), "path": info})
    return {"chosen": chosen, "all_pairs": _count(rows, len(rows)),
            "released_pairs": _count(rel, n_released, {"seed": seed}),
            "seconds": round(time.perf_counter() - t0, 1)}


def render_steps(thumb_linear, mask) -> dict:
    """How evenly the rendered thumbnails change: RMS difference of consecutive linear renders
    (over the sphere's pixels), max / mean step. Not in any path's metric (other directions, lights)."""
    d = [float(np.sqrt(np.mean((np.asarray(b)[mask] - np.asarray(a)[mask]) ** 2)))
         for a, b in zip(thumb_linear, thumb_linear[1:])]
    mean = float(np.mean(d))
    return {"steps": [round(x, 5) for x in d], "max_step_over_mean": round(max(d) / mean, 3) if mean > 0 else 0.0}


def appearance_part(arc, space, scene, exposure, out_dir, which=("chosen", "all"), seed: int = 0,
                    n_released: int = 30, brightness_weight=None):
    """Blend smoothness along the appearance path (``brdfz.edit.appearance``: the geodesic of linear
    f_r cos theta_i at the albedo quadrature and of the directional albedo): the 3 pairs (curves,
    strips, and the rendered steps of the line for comparison), every pair of the 7 inputs, and the
    same 30 random pairs of the released latents; seconds per path and the load average."""
    from brdfz.bench.png import png_bytes, side_by_side, tonemap
    from brdfz.corpus.reference import ReferenceModel, is_epfl
    from brdfz.edit.appearance import ALBEDO_WEIGHT, BRIGHTNESS_WEIGHT, appearance_blends, appearance_path
    from brdfz.edit.geodesic import path_point
    from brdfz.edit.measure import albedo, lobe_width
    from brdfz.edit.mix import blend

    ts = np.linspace(0, 1, STEPS)
    nu = BRIGHTNESS_WEIGHT if brightness_weight is None else float(brightness_weight)
    out = {"albedo_weight": ALBEDO_WEIGHT, "brightness_weight": nu,
           "loadavg_before": [round(x, 2) for x in os.getloadavg()]}
    seconds = []
    if "chosen" in which:
        chosen = []
        for a, b in PAIRS:
            t0 = time.perf_counter()
            blends, info = appearance_blends([arc[a], arc[b]], ts, space, brightness_weight=nu)
            info["seconds"] = round(time.perf_counter() - t0, 1)
            seconds.append(info["seconds"])
            curve, thumbs, lin, lin_line = [], [], [], []
            for t, (z, corr, mc) in zip(ts, blends):
                f = space.brdf(z, mc, corr)
                curve.append({"t": round(float(t), 2), "albedo": albedo(f), "lobe_width": lobe_width(f)})
                img = scene.render(f)
                lin.append(img)
                thumbs.append(tonemap(img, exposure))
                zl, cl, ml = blend([arc[a], arc[b]], [1 - t, t])
                lin_line.append(scene.render(space.brdf(zl, ml, cl)))
            props = _curve_props({p: [c[p] for c in curve] for p in ("albedo", "lobe_width")})
            strip = f"appearance{'' if nu == BRIGHTNESS_WEIGHT else f'-nu{nu:g}'}-{a}--{b}.png"
            with open(os.path.join(out_dir, strip), "wb") as fh:
                fh.write(png_bytes(side_by_side(*thumbs)))
            chosen.append({"a": a, "b": b, "curve": curve, "properties": props, "strip": strip, "path": info,
                           "render_steps": render_steps(lin, scene.mask),
                           "render_steps_line": render_steps(lin_line, scene.mask),
                           "passes": any(v["passes"] for v in props.values())})
        out["chosen"] = chosen
    if "all" in which:
        ents = arc.latents()
        rows = []
        for i in range(len(ents)):
            for j in range(i + 1, len(ents)):
                t0 = time.perf_counter()
                blends, info = appearance_blends([ents[i], ents[j]], ts, space, brightness_weight=nu)
                info["seconds"] = round(time.perf_counter() - t0, 1)
                seconds.append(info["seconds"])
                curves = _curves(space.brdf(z, mc, corr) for z, corr, mc in blends)
                rows.append({"a": ents[i].name, "b": ents[j].name, "properties": _curve_props(curves), "path": info})
        out["all_pairs"] = _count(rows, len(rows))
    if "released" in which:
        ref = ReferenceModel()
        names = [m for m in ref.names if not is_epfl(m)]
        rng = np.random.default_rng(seed)  # the same pairs as released_pairs
        rel = []
        for _ in range(n_released):
            a, b = rng.choice(len(names), 2, replace=False)
            t0 = time.perf_counter()
            Z, info = appearance_path(space, ref.latent(names[a]), ref.latent(names[b]), brightness_weight=nu)
            info["seconds"] = round(time.perf_counter() - t0, 1)
            seconds.append(info["seconds"])
            curves = _curves(space.brdf(path_point(Z, t)) for t in ts)
            rel.append({"a": names[a], "b": names[b], "properties": _curve_props(curves), "path": info})
        out["released_pairs"] = _count(rel, n_released, {"seed": seed})
    out["seconds_per_path"] = {"mean": round(float(np.mean(seconds)), 1), "min": min(seconds), "max": max(seconds),
                               "paths": len(seconds), "total": round(float(np.sum(seconds)), 1)}
    out["loadavg_after"] = [round(x, 2) for x in os.getloadavg()]
    return out


def diagnostics(arc, space):
    """Is a failed pair the decoder's or the measure's? (1) the lobe width's profile grid: 401 nodes
    against 4,001; (2) the albedo quadrature: 16 x 16 nodes against 64 x 64; (3) the released
    latents of the same 5 MERL materials (straight line, no corrections): do they blend better?"""
    from itertools import combinations

    import brdfz.edit.measure as M
    from brdfz.corpus.reference import ReferenceModel
    from brdfz.edit.albedo import directional_albedo
    from brdfz.edit.mix import blend

    grid, fine = M.PROFILE_THETA_H, np.radians(80.0) * np.linspace(0, 1, 4001) ** 2
    w_rel, a_rel = 0.0, 0.0
    for a, b in PAIRS:
        for t in np.linspace(0, 1, STEPS):
            z, corr, mc = blend([arc[a], arc[b]], [1 - t, t])
            f = space.brdf(z, mc, corr)
            try:
                M.PROFILE_THETA_H = fine
                w_fine = M.lobe_width(f)
            finally:
                M.PROFILE_THETA_H = grid
            w_rel = max(w_rel, abs(M.lobe_width(f) / w_fine - 1))
            a_fine = directional_albedo(f, n_u=64, n_phi=64).mean_luminance
            a_rel = max(a_rel, abs(M.albedo(f) / a_fine - 1))
    out_alt = alternative_widths(arc, space)
    a, b = PAIRS[0]
    peak = []
    for t in np.linspace(0, 1, STEPS):  # luminance of f_r at the peak (theta_h = 0) of the profile
        z, corr, mc = blend([arc[a], arc[b]], [1 - t, t])
        peak.append(round(float(M._profile(space.brdf(z, mc, corr))[0]), 3))
    ref = ReferenceModel()
    merl = [n for n in arc.names() if not n.endswith("_rgb")]
    out = {"lobe_width_401_vs_4001_max_rel": round(w_rel, 4), "albedo_16_vs_64_max_rel": round(a_rel, 4),
           "pairs": list(PAIRS), "alternative_widths": out_alt, "peak_along_first_pair": peak}
    for label, get in (("released", ref.latent), ("encoded", lambda n: arc[n].z)):
        rows = []
        for x, y in combinations(merl, 2):
            za, zb = get(x).astype(np.float64), get(y).astype(np.float64)
            curves = _curves(space.brdf(((1 - t) * za + t * zb).astype(np.float32)) for t in np.linspace(0, 1, STEPS))
            rows.append({"a": x, "b": y, "properties": _curve_props(curves)})
        out[f"merl_pairs_{label}_latents"] = _count(rows, len(rows))
    return out


def alternative_widths(arc, space):
    """Two other lobe widths on every pair of the inputs (straight line, as mix blends), to see
    whether the lobe width's failures are HWHM's: the half-energy angle (the theta_h within which
    half of the profile's excess over the 60-degree floor lies, weighted by solid angle sin theta_h;
    continuous in f) and the crossing of the geometric mean of peak and floor (half maximum in log)."""
    from brdfz.edit.albedo import LUMA
    from brdfz.edit.mix import blend

    u = np.linspace(0, 1, 513)
    th = np.radians(60.0) * u ** 2

    def widths(f):
        p = np.asarray(f(th, np.full_like(th, np.radians(5.0)), np.full_like(th, np.pi / 2))) @ LUMA
        floor, peak = p[-1], p[0]
        g = np.clip(p - floor, 0, None) * np.sin(th) * 2 * th[-1] * u
        c = np.concatenate([[0.0], np.cumsum(0.5 * (g[1:] + g[:-1]) * (u[1] - u[0]))])
        half_energy = float(np.degrees(np.interp(0.5 * c[-1], c, th))) if c[-1] > 0 else 90.0
        level = np.sqrt(max(peak, 1e-12) * max(floor, 1e-12))
        below = np.flatnonzero(p < level)
        if peak > 1.05 * floor and below.size and below[0] > 0:
            k = int(below[0])
            log_half = float(np.degrees(th[k - 1] + (p[k - 1] - level) / (p[k - 1] - p[k]) * (th[k] - th[k - 1])))
        else:
            log_half = 90.0
        return {"half_energy": half_energy, "log_half_max": log_half}

    ents = arc.latents()
    counts = {"half_energy": 0, "log_half_max": 0}
    mono = dict(counts)
    for i in range(len(ents)):
        for j in range(i + 1, len(ents)):
            curves = {k: [] for k in counts}
            for t in np.linspace(0, 1, STEPS):
                z, corr, mc = blend([ents[i], ents[j]], [1 - t, t])
                for k, v in widths(space.brdf(z, mc, corr)).items():
                    curves[k].append(v)
            for k, v in curves.items():
                r = pair_passes(v)
                counts[k] += r["passes"]
                mono[k] += r["monotone"]
    first = {a: widths(space.entry_brdf(arc[a]))["half_energy"] for a in ("gray-plastic", "brass")}
    return {"pairs": len(ents) * (len(ents) - 1) // 2, "passes": counts, "monotone": mono,
            "half_energy_deg": {k: round(v, 2) for k, v in first.items()}}


SWEEP = (-0.5, -0.2, 0.2, 0.5)


def trait_sweep(arc, space):
    """Diagnostic: the same 25 cases at other amounts (a negative amount expects the opposite sign)."""
    from brdfz.edit.measure import measure
    from brdfz.archive.correction import entry_decoding

    out = {}
    for amount in SWEEP:
        agree = 0
        for m in TRAIT_MATERIALS:
            e = arc[m]
            corr, mc = entry_decoding(e)
            base = measure(space.brdf(e.z, mc, corr))
            for trait, prop, sign in TRAITS:
                z = (e.z.astype(np.float64) + amount * space.trait(trait)).astype(np.float32)
                delta = measure(space.brdf(z, mc, corr), [prop])[prop] - base[prop]
                agree += bool(np.sign(delta) == sign * np.sign(amount))
        out[str(amount)] = agree
    return {"amounts": list(SWEEP), "agree_of_25": out}


def trait_table(arc, space):
    from brdfz.edit.measure import measure
    from brdfz.archive.correction import entry_decoding

    rows = []
    for m in TRAIT_MATERIALS:
        e = arc[m]
        corr, mc = entry_decoding(e)
        base = measure(space.brdf(e.z, mc, corr))
        for trait, prop, sign in TRAITS:
            z = (e.z.astype(np.float64) + AMOUNT * space.trait(trait)).astype(np.float32)
            after = measure(space.brdf(z, mc, corr), [prop])[prop]
            delta = after - base[prop]
            rows.append({"material": m, "trait": trait, "property": prop, "expected": "+" if sign > 0 else "-",
                         "before": round(base[prop], 4), "after": round(after, 4),
                         "agrees": bool(np.sign(delta) == sign)})
    return rows


def library100(path: str, runtime) -> tuple[str, dict]:
    from brdfz.archive import Archive, LatentEntry, write_archive
    from brdfz.corpus.reference import ReferenceModel, is_epfl
    from brdfz.edit.space import ReferenceSpace

    ref = ReferenceModel()
    names = [n for n in ref.names if not is_epfl(n)]
    meta = {"source_format": "merl", "description": "latent released with the model (npbrdf_reference.npz)"}
    ents = [LatentEntry(n, ref.latent(n), runtime.sha256, runtime.name, meta) for n in names]
    write_archive(Archive(ents), path, force=True)
    # the default model is the released one: its decoder agrees with the npz weights on these latents
    rs = ReferenceSpace()
    rng = np.random.default_rng(0)
    th, td, pd = rng.uniform(0, 1.4, 2000), rng.uniform(0, 1.4, 2000), rng.uniform(0, np.pi, 2000)
    z = ref.latent("gold-paint")
    a, b = rs.fr(z, th, td, pd), runtime.decode_fr(z, th, td, pd)
    ok = a > 1e-3
    return path, {"entries": len(ents), "max_rel_diff_vs_npz": float(np.max(np.abs(a[ok] - b[ok]) / a[ok]))}


def neighbour_quality(arc, space, scene, k=5, seed=0):
    from brdfz.edit.neighbours import nearest
    from brdfz.edit.render import rendering_psnr

    ents = arc.latents()
    Z = np.stack([e.z for e in ents]).astype(np.float64)
    imgs = [scene.render(space.entry_brdf(e)) for e in ents]
    rng = np.random.default_rng(seed)
    near_p, rand_p, wins = [], [], 0
    for i in range(len(ents)):
        idx, _ = nearest(Z[i], Z, k, exclude=i)
        others = [j for j in range(len(ents)) if j != i]
        rnd = rng.choice(others, k, replace=False)
        pn = np.mean([rendering_psnr(imgs[i], imgs[j], scene.mask) for j in idx])
        pr = np.mean([rendering_psnr(imgs[i], imgs[j], scene.mask) for j in rnd])
        near_p.append(pn)
        rand_p.append(pr)
        wins += pn > pr
    return {"k": k, "mean_psnr_nearest": round(float(np.mean(near_p)), 2),
            "mean_psnr_random": round(float(np.mean(rand_p)), 2), "entries_where_nearest_win": int(wins),
            "entries": len(ents)}


def explore_timing(lib: str, site: str):
    import resource

    load0 = os.getloadavg()
    env = dict(os.environ, BRDFZ_THREADS="2")
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    out, wall = brdfz("explore", lib, "-o", site, "-f", "--json", env=env)
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)
    doc = json.loads(out)
    size = sum(os.path.getsize(os.path.join(d, f)) for d, _, fs in os.walk(site) for f in fs)
    return {"wall_s": round(wall, 1), "reported_s": doc["seconds"], "cpu_s": round(cpu, 1), "site_bytes": size,
            "entries": doc["entries"], "blends": doc["interpolations"], "loadavg_before": [round(x, 2) for x in load0],
            "loadavg_after": [round(x, 2) for x in os.getloadavg()], "command": f"brdfz explore {lib} -o {site} -f"}


def _curve_table(r, title: str) -> list[str]:
    """Markdown lines: a blend's albedo and lobe width at each t."""
    c = r["curve"]
    return ["", title, "",
            "| t | " + " | ".join(f"{x['t']:.1f}" for x in c) + " |",
            "|---|" + "---:|" * len(c),
            "| albedo | " + " | ".join(f"{x['albedo']:.4f}" for x in c) + " |",
            "| lobe width (deg) | " + " | ".join(f"{x['lobe_width']:.2f}" for x in c) + " |"]


def _pairs_line(label, a) -> str:
    return (f"{label}: {a['pairs']} pairs, same criterion: albedo passes {a['passes']['albedo']}, lobe width "
            f"{a['passes']['lobe_width']}, either {a['passes_albedo_or_lobe_width']}; monotone: albedo "
            f"{a['monotone']['albedo']}, lobe width {a['monotone']['lobe_width']}"
            + (f"; log10 lobe width passes {a['passes']['log_lobe_width']} (a diagnostic: widths span three "
               f"decades)" if "log_lobe_width" in a["passes"] else "") + ".")


def markdown(res) -> str:
    how = "`brdfz encode`" + ("" if res["inputs"]["refine"] else " --no-refine")
    L = [f"# Latent editing ({res['name']})", "", f"Model: {res['model']}. Command: `{res['command']}`. Inputs: "
         f"{', '.join(res['inputs']['entries'])} ({how}).", ""]
    if "smoothness" in res:
        L += ["## Blends: 11 steps between two materials", "",
              "| pair | albedo monotone | albedo max/mean step | lobe width monotone | lobe max/mean step | passes |",
              "|---|---|---:|---|---:|---|"]
        for r in res["smoothness"]:
            a, w = r["properties"]["albedo"], r["properties"]["lobe_width"]
            L.append(f"| {r['a']} -> {r['b']} | {a['monotone']} | {a['max_step_over_mean']} | {w['monotone']} | "
                     f"{w['max_step_over_mean']} | {r['passes']} |")
        for r in res["smoothness"]:
            L += _curve_table(r, f"{r['a']} -> {r['b']} (`{r['strip']}`):")
    if "all_pairs" in res:
        L += ["", _pairs_line("All pairs of the encoded inputs", res["all_pairs"])]
    if "released_pairs" in res:
        L += ["", _pairs_line(f"Random pairs of the released latents (seed {res['released_pairs']['seed']})",
                              res["released_pairs"])]
    if "geodesic" in res:
        g = res["geodesic"]
        L += ["", "## Blends along a geodesic (`brdfz.edit.geodesic`, the same pairs)", "",
              "| pair | path energy line -> geodesic | albedo monotone | albedo max/mean step | lobe width monotone "
              "| lobe max/mean step | passes |", "|---|---|---|---:|---|---:|---|"]
        for r in g["chosen"]:
            a, w = r["properties"]["albedo"], r["properties"]["lobe_width"]
            L.append(f"| {r['a']} -> {r['b']} | {r['path']['energy_line']:.3f} -> {r['path']['energy']:.3f} | "
                     f"{a['monotone']} | {a['max_step_over_mean']} | {w['monotone']} | {w['max_step_over_mean']} | "
                     f"{r['passes']} |")
        for r in g["chosen"]:
            L += _curve_table(r, f"{r['a']} -> {r['b']}, geodesic (`{r['strip']}`):")
        L += ["", _pairs_line("Geodesic, all pairs of the encoded inputs", g["all_pairs"]),
              "", _pairs_line(f"Geodesic, the same random pairs of the released latents (seed "
                              f"{g['released_pairs']['seed']})", g["released_pairs"]),
              "", f"({g['seconds']} s for the {3 + g['all_pairs']['pairs'] + g['released_pairs']['pairs']} paths.)"]
    if "appearance" in res:
        g = res["appearance"]
        L += ["", "## Blends along the appearance path (`brdfz.edit.appearance`, the same pairs)", "",
              f"The geodesic of linear f_r cos theta_i at the albedo quadrature's 1,578 directions, the directional "
              f"albedo a(wo) per channel (weight {g.get('albedo_weight', 1):g}) and its mean luminance, the "
              f"brightness measured here (weight {g.get('brightness_weight', 300):g}): the metric includes the albedo "
              f"measured, not the "
              f"lobe width. Render steps: RMS difference of consecutive linear thumbnails, max / mean (not in the "
              f"metric)."]
        if "chosen" in g:
            L += ["", "| pair | path energy line -> path | iterations | s | albedo monotone | albedo max/mean step "
                  "| lobe width monotone | lobe max/mean step | passes | render max/mean step: line, path |",
                  "|---|---|---:|---:|---|---:|---|---:|---|---|"]
            for r in g["chosen"]:
                a, w = r["properties"]["albedo"], r["properties"]["lobe_width"]
                L.append(f"| {r['a']} -> {r['b']} | {r['path']['energy_line']:.4g} -> {r['path']['energy']:.4g} | "
                         f"{r['path']['iterations']} | {r['path']['seconds']} | {a['monotone']} | "
                         f"{a['max_step_over_mean']} | {w['monotone']} | {w['max_step_over_mean']} | {r['passes']} | "
                         f"{r['render_steps_line']['max_step_over_mean']}, {r['render_steps']['max_step_over_mean']} |")
            for r in g["chosen"]:
                L += _curve_table(r, f"{r['a']} -> {r['b']}, appearance path (`{r['strip']}`):")
        if "all_pairs" in g:
            L += ["", _pairs_line("Appearance path, all pairs of the encoded inputs", g["all_pairs"])]
        if "released_pairs" in g:
            L += ["", _pairs_line(f"Appearance path, the same random pairs of the released latents (seed "
                                  f"{g['released_pairs']['seed']})", g["released_pairs"])]
        for key in ("seconds_per_path", "seconds_per_path_released"):
            sp = g.get(key)
            if sp:
                L += ["", f"Seconds per path{' (released pairs)' if key.endswith('released') else ''}: mean "
                          f"{sp['mean']}, {sp['min']} - {sp['max']} ({sp['paths']} paths, {sp['total']} s)"
                      + (f"; load average before {g['loadavg_before']}, after {g['loadavg_after']} (2 shared cores)"
                         if "loadavg_before" in g and key == "seconds_per_path" else "") + "."]
    if "diagnostics" in res:
        d = res["diagnostics"]
        L += ["", "## Diagnostics: the decoder's or the measures'?", "",
              f"On the 3 pairs' 33 blends: lobe width on 401 profile nodes vs 4,001: at most "
              f"{100 * d['lobe_width_401_vs_4001_max_rel']:.1f}% apart; albedo on 16 x 16 nodes vs 64 x 64: at most "
              f"{100 * d['albedo_16_vs_64_max_rel']:.1f}% apart.", "",
              f"{PAIRS[0][0]} -> {PAIRS[0][1]}: f_r at the lobe's peak (luminance, theta_h = 0), t = 0 ... 1: "
              + ", ".join(f"{v:.3g}" for v in d.get("peak_along_first_pair", [])) + ".", "",
              _pairs_line("The 5 MERL inputs, the released latents (straight line)", d["merl_pairs_released_latents"]),
              "", _pairs_line("The same, our encoded latents without corrections", d["merl_pairs_encoded_latents"])]
        if "alternative_widths" in d:
            w = d["alternative_widths"]
            L += ["", f"Other lobe widths on the {w['pairs']} pairs of the inputs (straight line): half-energy angle "
                  f"passes {w['passes']['half_energy']} (monotone {w['monotone']['half_energy']}), half maximum in "
                  f"log passes {w['passes']['log_half_max']} (monotone {w['monotone']['log_half_max']}); the "
                  f"half-energy angle of gray-plastic is {w['half_energy_deg']['gray-plastic']} deg, of brass "
                  f"{w['half_energy_deg']['brass']} deg (it counts the diffuse part's slow fall as lobe)."]
    if "traits" in res:
        t = res["traits"]
        L += ["", f"## Trait edits (+{AMOUNT} along each unit direction): {t['agree']}/{t['total']} agree "
              f"({100 * t['agree'] / t['total']:.0f}%)", "",
              "| material | " + " | ".join(f"{tr} ({p} {'up' if s > 0 else 'down'})" for tr, p, s in TRAITS) + " |",
              "|---|" + "---|" * len(TRAITS)]
        for m in TRAIT_MATERIALS:
            cells = []
            for tr, _, _ in TRAITS:
                row = next(x for x in t["rows"] if x["material"] == m and x["trait"] == tr)
                cells.append(f"{row['before']:.3g} -> {row['after']:.3g} {'ok' if row['agrees'] else 'WRONG'}")
            L.append(f"| {m} | " + " | ".join(cells) + " |")
    if "trait_sweep" in res:
        s = res["trait_sweep"]["agree_of_25"]
        L += ["", "Other amounts (a negative amount expects the opposite sign): "
              + ", ".join(f"{a}: {v}/25" for a, v in s.items()) + "."]
    if "neighbours" in res:
        n = res["neighbours"]
        L += ["", "## Neighbours (100 released latents)", "",
              f"Mean rendering PSNR to the {n['k']} nearest by latent distance: {n['mean_psnr_nearest']} dB; to "
              f"{n['k']} random others: {n['mean_psnr_random']} dB; nearest ahead for "
              f"{n['entries_where_nearest_win']} of {n['entries']} entries."]
    if "explore" in res:
        e = res["explore"]
        L += ["", "## brdfz explore on the 100-entry library", "",
              f"{e['entries']} entries, {e['blends']} blends: {e['wall_s']} s wall ({e['reported_s']} s reported by "
              f"the command; {e.get('cpu_s', '?')} CPU s), site {e['site_bytes'] / 1e6:.2f} MB; load average before "
              f"{e['loadavg_before']}, after {e['loadavg_after']} (2 cores, shared)."]
    return "\n".join(L) + "\n"


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--name", default="2026-12-16-latent-editing")
    ap.add_argument("--screenshot", default=os.path.join(REPO, "docs", "explorer.png"))
    ap.add_argument("--reencode", action="store_true", help="Encode the inputs again.")
    ap.add_argument("--no-refine", action="store_true",
                    help="Encode the inputs without latent refinement (the encoder's posterior mean).")
    ap.add_argument("--parts", default="blends,pairs,released,geodesic,diagnostics,traits,sweep,neighbours,explore",
                    help="Comma-separated parts to run; results merge into an existing NAME.json.")
    ap.add_argument("--explore-only", action="store_true",
                    help="Only time brdfz explore on the 100-entry library (results NAME-explore.json).")
    ap.add_argument("--brightness-weight", type=float, default=None,
                    help="--parts appearance*: the weight of the brightness coordinate of the appearance metric "
                         "(default: brdfz.edit.appearance.BRIGHTNESS_WEIGHT; 0 = the metric without it).")
    ap.add_argument("-f", "--force", action="store_true")
    args = ap.parse_args()
    if args.explore_only:
        from brdfz.runtime.model import NPRuntime

        lib, _ = library100(os.path.join(CACHE, "lib100.brdfz"), NPRuntime())
        res = explore_timing(lib, os.path.join(CACHE, "site"))
        path = os.path.join(RESULTS, args.name + "-explore.json")
        runs = json.load(open(path)) if os.path.exists(path) else []
        runs.append(res)
        with open(path, "w") as f:
            json.dump(runs, f, indent=1)
        print(json.dumps(res))
        return

    from brdfz.archive import read_archive
    from brdfz.edit.explore import _exposure
    from brdfz.edit.render import PointSphere
    from brdfz.edit.space import space_of_runtime
    from brdfz.runtime.model import NPRuntime

    parts = set(args.parts.split(","))
    out_json = os.path.join(RESULTS, args.name + ".json")
    res = {}
    if os.path.exists(out_json):
        if not args.force:
            raise SystemExit(f"{out_json} exists (-f to update it)")
        with open(out_json) as f:
            res = json.load(f)
    strips = os.path.join(RESULTS, args.name)
    os.makedirs(strips, exist_ok=True)
    runtime = NPRuntime()
    space = space_of_runtime(runtime)
    t0 = time.perf_counter()
    arc = read_archive(inputs_library(args.reencode, not args.no_refine))
    t_enc = time.perf_counter() - t0
    scene = PointSphere()
    exposure = _exposure([scene.render(space.entry_brdf(e)) for e in arc.latents()], scene.mask)
    cmd = "python benchmarks/latent_editing.py --name " + args.name + (" --no-refine" if args.no_refine else "") \
        + (f" --brightness-weight {args.brightness_weight:g}" if args.brightness_weight is not None else "")
    res.update({"name": args.name, "model": runtime.name, "command": cmd,
                "inputs": {"library": os.path.relpath(os.path.join(CACHE, os.path.basename(
                    inputs_library(False, not args.no_refine))), REPO), "refine": not args.no_refine,
                    "entries": arc.names(), "seconds": round(t_enc, 1)}})
    if "blends" in parts:
        res["smoothness"] = smoothness(arc, space, scene, exposure, strips)
    if "pairs" in parts:
        res["all_pairs"] = all_pairs(arc, space)
    if "released" in parts:
        res["released_pairs"] = released_pairs(space)
    if "geodesic" in parts:
        res["geodesic"] = geodesic_part(arc, space, scene, exposure, strips)
    which = [w for w, ps in (("chosen", ("appearance", "appearance-chosen")), ("all", ("appearance",)),
                             ("released", ("appearance-released",))) if parts & set(ps)]
    if which:
        prev = res.get("appearance", {})
        new = appearance_part(arc, space, scene, exposure, strips, which, brightness_weight=args.brightness_weight)
        if "appearance" not in parts and "appearance-chosen" not in parts and prev:  # keep the other half
            new = {**prev, "released_pairs": new["released_pairs"],
                   "seconds_per_path_released": new["seconds_per_path"]}
        res["appearance"] = new
    if "diagnostics" in parts:
        res["diagnostics"] = diagnostics(arc, space)
    if "traits" in parts:
        rows = trait_table(arc, space)
        res["traits"] = {"amount": AMOUNT, "rows": rows, "agree": sum(r["agrees"] for r in rows), "total": len(rows)}
    if "sweep" in parts:
        res["trait_sweep"] = trait_sweep(arc, space)
    if "neighbours" in parts or "explore" in parts:
        lib, check = library100(os.path.join(CACHE, "lib100.brdfz"), runtime)
        res["library100"] = check
    if "neighbours" in parts:
        res["neighbours"] = neighbour_quality(read_archive(lib), space, scene)
    if "explore" in parts:
        site = os.path.join(CACHE, "site")
        res["explore"] = explore_timing(lib, site)
        from brdfz.edit.browser import unavailable, visit

        why = unavailable()
        if why is None:
            seen = visit(site, "gold-metallic-paint", args.screenshot, blend_step=2)
            res["screenshot"] = {"path": os.path.relpath(args.screenshot, REPO), "neighbours": seen["neighbours"]}
        else:
            res["screenshot"] = {"skipped": why}
    with open(out_json, "w") as f:
        json.dump(res, f, indent=1)
    with open(os.path.join(RESULTS, args.name + ".md"), "w") as f:
        f.write(markdown(res))
    print(markdown(res))


if __name__ == "__main__":
    main()
