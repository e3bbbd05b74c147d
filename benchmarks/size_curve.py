"""Rendering PSNR against bytes per entry: brdfz's levels (``brdfz encode --level``), PCA at several
k, NPF, the released encoder's latent and the shipped mainnet default, per set and environment.

Per input (NBRDF tables by name from --nbrdf-dir, RGL files by name from the shared data): its
bench reference table (benchmarks/PROTOCOL.md: 128 x 128 sphere, 512 median-cut lights, default /
Grace / Uffizi) and, for each level, the entry ``brdfz encode --level`` makes (``brdfz.levels``:
bytes = the one-entry file with compact metadata; PSNR of its decoded table), with the level's
CHECK score and encode time. PCA (Nielsen et al. 2015, ``brdfz.bench.pca``) at each --pca-k: its
basis fitted on the NBRDF tables *not* evaluated here (3k float32 per BRDF; the basis, (k + 2) x
1,096,216 float32, is shared data). The other baselines come from the shipped results files when
--reuse-results is given (the released encoder's latent, NPF's 3,264 bytes and the mixed8 mainnet
of ``brdfz encode --mode mainnet``, each measured there by the same protocol), else they are left
out. Writes the rows and per-set means as JSON and the curves as SVG (no matplotlib needed) with
the writer of ``brdfz bench --curves`` (``brdfz.bench.curves``). What this script adds to the bench's
``--methods brdfz-level,pca,npf,paper-np`` curves: each level's CHECK score and CPU time, what
``--target-psnr`` would store, a PCA basis fitted on the NBRDF tables left out, and the baselines
reused from the results files.

    python benchmarks/size_curve.py --nbrdf aluminium,gray-plastic --rgl chm_light_blue_rgb \\
        --reuse-results --json benchmarks/results/size-curve.json --svg benchmarks/results/size-curve.svg
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
RESULTS = os.path.join(HERE, "results")
ENVS = ("default", "grace", "uffizi")
TARGETS = (35, 40, 45, 50, 55)  # --target-psnr values summarised (CHECK dB)


def _scenes():
    from brdfz.bench.envmap import report_envmaps
    from brdfz.bench.render import LitSphere

    return [LitSphere(env, 128, 512) for env in report_envmaps()]


def material_row(job):
    """One input: every level's bytes, PSNRs, CHECK score and seconds, and PCA's PSNRs."""
    set_name, name, path, levels, pca_path, ks = job
    from brdfz.bench.render import ReferenceScorer
    from brdfz.bench.runner import Material
    from brdfz.codec import EncodeSettings
    from brdfz.runtime.entry_table import decode_entry
    from brdfz.formats import load_observations
    from brdfz.levels import encode_level, entry_bytes, get_level, observations_table
    from brdfz.runtime.model import NPRuntime

    ref = Material(name, "rgl" if set_name == "rgl" else "merl", path).load()
    scorer = ReferenceScorer(ref, _scenes())
    obs = load_observations(path)
    rt = NPRuntime()
    row = {"name": name, "set": set_name, "levels": {}, "pca": {}}
    tiny = None  # (entry, wall s, cpu s): the small level starts from the tiny entry, and counts its time
    for lvn in levels:
        lv = get_level(lvn)
        t, c = time.perf_counter(), time.process_time()
        base = (0.0, 0.0)
        if lv.kind == "residual" and tiny is not None:
            entry, check, _ = encode_level(obs, lv, rt, EncodeSettings(level=lvn), path, name, tiny[0])
            base = tiny[1:]
        else:
            entry, check, _ = encode_level(obs, lv, rt, EncodeSettings(level=lvn), path, name)
        if lv.kind == "latent":
            tiny = (entry, time.perf_counter() - t, time.process_time() - c)
        row["levels"][lvn] = {"bytes": entry_bytes(entry), "shared_bytes": level_shared_bytes(lvn),
                              "psnr": scorer.psnrs(decode_entry(entry, runtime=rt)),
                              "check_psnr": round(check, 2), "wall_s": round(time.perf_counter() - t + base[0], 1),
                              "cpu_s": round(time.process_time() - c + base[1], 1)}
        print(f"{name} {lvn}: {row['levels'][lvn]}", file=sys.stderr, flush=True)
    if pca_path:
        from brdfz.bench.pca import PcaBasis

        basis = PcaBasis.load(pca_path)
        for k in ks:
            coeffs = basis.project(ref, k)
            row["pca"][str(k)] = {"bytes": 12 * k, "shared_bytes": basis.shared_bytes(k),
                                  "psnr": scorer.psnrs(basis.reconstruct(coeffs, name))}
    return row


def level_shared_bytes(level_name):
    """What a level's entries share: the latent level, the decoder; the mainNets, nothing."""
    from brdfz.levels import get_level
    from brdfz.runtime.model import NPRuntime

    return len(NPRuntime().decoder_bytes) if get_level(level_name).kind in ("latent", "residual") else 0


def fit_pca(nbrdf_dir, exclude, kmax, path):
    from brdfz.bench.pca import fit_basis
    from brdfz.formats.merl import read_merl

    names = sorted(os.path.splitext(f)[0] for f in os.listdir(nbrdf_dir) if f.endswith(".binary"))
    train = [n for n in names if n not in exclude]
    tables = (read_merl(os.path.join(nbrdf_dir, n + ".binary")) for n in train)
    basis = fit_basis(tables, train, kmax=kmax, n_tables=len(train))
    basis.save(path)
    return train


def reused(rows):
    """Per input: the released encoder's latent, NPF and ``brdfz encode --mode mainnet`` from the
    results files of docs/results.md (same protocol, same code; the mainnet is what the
    ``default`` level stores, measured by ``brdfz bench``, a cross-check of this script)."""
    lat = {}
    for f in ("2026-12-16-latent-released.json", "2026-12-16-latent-released-rgl.json"):
        with open(os.path.join(RESULTS, f)) as fh:
            lat.update({r["name"]: r for r in json.load(fh)["rows"]})
    mn = {}
    for f in ("2026-12-18d-mainnet-numpy.json",):
        with open(os.path.join(RESULTS, f)) as fh:
            mn.update({r["material"]: r for r in json.load(fh)["results"] if r["method"] == "brdfz-mainnet"})
    for r in rows:
        base = {}
        if r["name"] in lat:
            base["released-latent"] = {"bytes": 28, "shared_bytes": 3232012, "psnr": lat[r["name"]]["psnr"]["encoder"]}
            base["npf"] = {"bytes": 3264, "psnr": lat[r["name"]]["psnr"]["npf"]}
        if r["name"] in mn:
            base["mainnet-shipped"] = {"bytes": mn[r["name"]]["bytes"], "psnr": [mn[r["name"]]["psnr"][e] for e in ENVS]}
        r["baselines"] = base
    return rows


def series(rows):
    """Per set: {series name: [(label, mean bytes, [mean PSNR per env], shared bytes)]}."""
    out = {}
    for s in sorted({r["set"] for r in rows}):
        sel = [r for r in rows if r["set"] == s]
        d = {}

        def mean_point(label, items):
            items = [i for i in items if i is not None]
            if len(items) != len(sel):
                return None
            return {"label": label, "bytes": float(np.mean([i["bytes"] for i in items])),
                    "psnr": np.round(np.mean([i["psnr"] for i in items], axis=0), 3).tolist(),
                    "shared_bytes": items[0].get("shared_bytes", 0)}

        levels = [lv for lv in sel[0]["levels"]]
        shared = {lv: level_shared_bytes(lv) for lv in levels}

        def level_item(r, lv):
            item = r["levels"].get(lv)
            if item is None or "shared_bytes" in item:
                return item
            return dict(item, shared_bytes=shared[lv])  # a row written before levels carried it

        d["brdfz levels"] = [p for p in (mean_point(lv, [level_item(r, lv) for r in sel]) for lv in levels) if p]
        ks = list(sel[0]["pca"])
        d["PCA"] = [p for p in (mean_point(f"k={k}", [r["pca"].get(k) for r in sel]) for k in ks) if p]
        for b in ("released-latent", "npf", "mainnet-shipped"):
            p = mean_point(b, [r.get("baselines", {}).get(b) for r in sel])
            if p:
                d[b] = [p]
        out[s] = {"inputs": [r["name"] for r in sel], "series": d}
    return out


def target_summary(rows, targets):
    """What ``--target-psnr T`` stores for each input, from the levels' own entries (the same seeds
    give the same entries): the smallest level whose CHECK score reaches T, else the best-scoring
    one; how many inputs reach T on their CHECK renders, and the stored bytes and bench PSNRs."""
    out = {}
    for t in targets:
        chosen = []
        for r in rows:
            lv = r["levels"]
            hit = [n for n in lv if lv[n]["check_psnr"] >= t]
            n = hit[0] if hit else max(lv, key=lambda k: lv[k]["check_psnr"])
            chosen.append((r["name"], n, bool(hit), lv[n]["bytes"], lv[n]["psnr"]))
        out[str(t)] = {"reached": sum(c[2] for c in chosen), "inputs": len(chosen),
                       "mean_bytes": round(float(np.mean([c[3] for c in chosen])), 1),
                       "mean_psnr": np.round(np.mean([c[4] for c in chosen], axis=0), 3).tolist(),
                       "chosen": {c[0]: c[1] for c in chosen}}
    return out


# size_curve's series as families of the bench's curves (brdfz.bench.curves): the same colours
# and vocabulary as `brdfz bench --curves`, whose method families these points correspond to.
FAMILIES = {"brdfz levels": ("brdfz-level", "brdfz encode --level"),
            "PCA": ("pca", "PCA (basis fitted on the NBRDF tables not shown)"),
            "released-latent": ("released-latent", "the released encoder's latent (the paper's method)"),
            "npf": ("npf", "NPF"),
            "mainnet-shipped": ("brdfz-mainnet", "brdfz encode --mode mainnet (mixed8)")}


def as_curves(curves):
    """The per-set series of :func:`series` in the bench's curve format, drawn by its SVG writer."""
    from brdfz.bench.curves import X_LABEL, Y_LABEL, shared_text

    groups = []
    for s, c in curves.items():
        fams = []
        for name, pts in c["series"].items():
            family, title = FAMILIES.get(name, (name, name))
            points = [{"method": f"{family} {p['label']}", "label": p["label"], "bytes": p["bytes"],
                       "shared_bytes": p["shared_bytes"], "psnr": dict(zip(ENVS, p["psnr"])),
                       "n": len(c["inputs"])} for p in pts]
            fams.append({"family": family, "title": title, "points": points, "shared": shared_text(points)})
        groups.append({"name": s, "materials": c["inputs"], "families": fams})
    return {"x": X_LABEL, "y": Y_LABEL, "environments": list(ENVS), "groups": groups}


def svg(curves, path):
    """Panels set x environment, x = bytes per entry (log), y = mean rendering PSNR."""
    from brdfz.bench.curves import write_svg

    write_svg(as_curves(curves), path, force=True,
              title="brdfz levels, PCA, NPF and the released latent: benchmarks/PROTOCOL.md (128 x 128, 512 lights)")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--nbrdf", default="", help="comma-separated NBRDF table names")
    ap.add_argument("--nbrdf-dir", default=".cache/brdfz/nbrdf")
    ap.add_argument("--rgl", default="", help="comma-separated RGL file names")
    ap.add_argument("--levels", default="tiny,small,default,large,max")
    ap.add_argument("--pca-k", default="1,2,4,8,16,32,64,100", help="k values ('' = no PCA)")
    ap.add_argument("--reuse-results", action="store_true", help="baselines from the shipped results files")
    ap.add_argument("-j", "--jobs", type=int, default=1, help="inputs in parallel processes")
    ap.add_argument("--json", required=True)
    ap.add_argument("--svg", default=None)
    ap.add_argument("--from-json", action="store_true", help="only redraw --svg from --json")
    args = ap.parse_args(argv)
    if args.from_json:
        with open(args.json) as f:
            doc = json.load(f)
        doc["curves"] = series(doc["rows"])
        doc["target_psnr"] = target_summary(doc["rows"], TARGETS)
        with open(args.json, "w") as f:
            json.dump(doc, f, indent=1)
        if args.svg:
            svg(doc["curves"], args.svg)
        return
    from brdfz.bench.paths import shared_path

    nb = [n for n in args.nbrdf.split(",") if n]
    rg = [n for n in args.rgl.split(",") if n]
    ks = [int(k) for k in args.pca_k.split(",") if k]
    pca_path, train = None, []
    t0 = time.perf_counter()
    if ks:
        pca_path = "/tmp/brdfz-size-curve-pca.npz"
        train = fit_pca(args.nbrdf_dir, set(nb), max(ks), pca_path)
        ks = [k for k in ks if k <= 3 * len(train) - 1]
    rgl_dir = shared_path("data", "rgl")
    jobs = [("nbrdf", n, os.path.join(args.nbrdf_dir, n + ".binary"), args.levels.split(","), pca_path, ks) for n in nb]
    jobs += [("rgl", n, os.path.join(rgl_dir, n + ".bsdf"), args.levels.split(","), pca_path, ks) for n in rg]
    if args.jobs > 1:
        from concurrent.futures import ProcessPoolExecutor

        with ProcessPoolExecutor(args.jobs) as ex:
            rows = list(ex.map(material_row, jobs))
    else:
        rows = [material_row(j) for j in jobs]
    if args.reuse_results:
        rows = reused(rows)
    doc = {"command": " ".join(["python", "benchmarks/size_curve.py"] + (argv or sys.argv[1:])),
           "protocol": "benchmarks/PROTOCOL.md (128x128, 512 lights); bytes: one-entry .brdfz file, compact metadata",
           "environments": list(ENVS), "pca_training": train, "wall_s": round(time.perf_counter() - t0, 1),
           "load_average": os.getloadavg(), "rows": rows, "curves": series(rows),
           "target_psnr": target_summary(rows, TARGETS)}
    with open(args.json, "w") as f:
        json.dump(doc, f, indent=1)
    if args.svg:
        svg(doc["curves"], args.svg)
    for s, c in doc["curves"].items():
        print(s, c["inputs"])
        for name, pts in c["series"].items():
            for p in pts:
                print(f"  {name:16s} {p['label']:8s} {p['bytes']:9.0f} B  {p['psnr']}")


if __name__ == "__main__":
    main()
