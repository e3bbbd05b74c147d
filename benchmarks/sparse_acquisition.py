#!/usr/bin/env python
"""Measure less: reconstructions from 20 to 1,000 measured directions, planned against random, with
Nielsen et al. 2015's PCA from its own optimal samples as the peer.

    python benchmarks/sparse_acquisition.py --nbrdf 8 --rgl 5 --out benchmarks/results/DATE-sparse.json

For each material (NBRDF tables: ``brdfz.corpus.nbrdf``; RGL files: ``../shared/data/rgl``) and
each count N:
- ``planned``: ``brdfz plan N`` (the shipped plan), its directions measured on the material (the
  NBRDF network, or the RGL file's own interpolation, at exactly those directions), written as the
  CSV a user would write and encoded by ``brdfz.encode`` as ``brdfz encode measured.csv`` does;
- ``planned-loo`` (with ``--loo``): the same with a plan and prior learned without the material
  (benchmarks/learn_plan.py --exclude): what the plan gives a material it has never seen;
- ``random``: N direction pairs drawn uniformly over the two hemispheres (solid angle; both polar
  angles at most the plan's 80 degrees; seeded), measured and encoded the same way;
- ``nielsen-pca``: Nielsen, Jensen & Ramamoorthi 2015. PCA of the log-relative mapped tables
  (``brdfz.bench.pca``'s mapping) of the 151 released materials' tables minus the material under
  test (their tables: the shipped decode of the released latents), the N MERL bins chosen by the
  conditioning of the basis restricted to them (pivoted QR for the first K_PLAN, then greedily the
  bins that keep the condition number lowest), and the coefficients by least squares on k
  components; the best k of (5, 10, 20) per N over the materials is reported (an upper bound on
  the peer);
- ``full``: ``brdfz encode`` of the whole input (the table, or the RGL file): the full-data entry.
Every reconstruction is the decoded MERL table, scored as ``brdfz bench`` scores methods: spheres
rendered by ``brdfz.bench.render`` under the three report environments (default, Grace, Uffizi),
128x128, 512 lights, PSNR against the reference table.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

import brdfz  # noqa: E402
from brdfz.bench.envmap import report_envmaps  # noqa: E402
from brdfz.bench.material import BenchOptions  # noqa: E402
from brdfz.bench.render import LitSphere, lookup_values, psnr  # noqa: E402
from brdfz.bench.runner import machine_info  # noqa: E402
from brdfz.brdf import MERL_SHAPE, merl_geometric_mask, merl_grid_angles  # noqa: E402
from brdfz.corpus.cache import cache_dir  # noqa: E402
from brdfz.formats.samples import format_rows  # noqa: E402
from brdfz.geometry import cos_terms, dirs_to_rusinkiewicz  # noqa: E402
from brdfz.plan import ANGLE_COLUMNS, MAX_THETA_DEG, plan_rows  # noqa: E402

COUNTS = (20, 50, 100, 400, 1000)
# Materials used while developing the sparse encoder (loss, noise level, starts): never benchmarked.
DEV_NBRDF = ("aluminium", "blue-rubber", "gold-metallic-paint3", "pink-plastic", "ss440", "white-fabric2")
DEV_RGL = ("cardboard_rgb", "chm_light_blue_rgb")
PCA_K = (5, 10, 20)
K_PLAN = 20
PCA_CANDIDATES = 4000
KMAX = 20


def log(msg):
    print(msg, file=sys.stderr, flush=True)


def spread(names, n):
    names = sorted(names)
    if n >= len(names):
        return names
    return [names[int(round(i))] for i in np.linspace(0, len(names) - 1, n)]


# -- measurements ------------------------------------------------------------------------------

def random_rows(n: int, seed: int) -> np.ndarray:
    """n (theta_i, phi_i, theta_o, phi_o) degree rows, uniform in solid angle, thetas <= 80."""
    rng = np.random.default_rng(seed)
    cmin = np.cos(np.radians(MAX_THETA_DEG))
    ct = rng.uniform(cmin, 1, (n, 2))
    ph = rng.uniform(0, 360, (n, 2))
    return np.stack([np.degrees(np.arccos(ct[:, 0])), ph[:, 0], np.degrees(np.arccos(ct[:, 1])), ph[:, 1]], 1)


def measured_csv(rows: np.ndarray, sampler) -> bytes:
    """The CSV a user would write: the directions and r, g, b measured there (as the file says)."""
    from brdfz.formats.samples import angles_to_vectors

    wi, wo = angles_to_vectors(*np.radians(rows).T)
    th, td, pd = dirs_to_rusinkiewicz(wi, wo)
    rgb = np.clip(np.nan_to_num(sampler(th, td, pd), nan=0.0, posinf=0.0), 0, None)
    vals = np.concatenate([rows, np.array([[float(f"{v:.7g}") for v in r] for r in rgb])], axis=1)
    return format_rows(list(ANGLE_COLUMNS) + ["r", "g", "b"], vals).encode()


# -- Nielsen et al. 2015 -----------------------------------------------------------------------

def reference_columns(log=log):
    """(Nv, 3 M) float32 memmap of rho' = rho cosMap of the released materials' decoded tables
    (brdfz.bench.pca.table_columns), and their names. Cached in .cache/brdfz/sparse."""
    from brdfz.bench.pca import table_columns
    from brdfz.corpus.reference import find_reference, is_epfl
    from brdfz.runtime.model import NPRuntime

    with np.load(find_reference()) as z:
        names = [str(v) for v in z["names"]]
        latents = z["latents"][:, 0].astype(np.float32)
    nv = int(merl_geometric_mask().sum())
    path = os.path.join(cache_dir("sparse"), f"reference-columns-{len(names)}.f32")
    done = path + ".done"
    if os.path.isfile(done):
        return np.memmap(path, np.float32, "r", shape=(nv, 3 * len(names))), names
    rt = NPRuntime()
    x = np.memmap(path, np.float32, "w+", shape=(nv, 3 * len(names)))
    t0 = time.perf_counter()
    for m, (name, z) in enumerate(zip(names, latents)):
        table = rt.decode_table(z, name=name, mean_cos_input=is_epfl(name))
        x[:, 3 * m:3 * m + 3] = table_columns(table)
        if (m + 1) % 10 == 0:
            log(f"reference tables {m + 1}/{len(names)} ({time.perf_counter() - t0:.0f} s)")
    x.flush()
    del x
    open(done, "w").close()
    return np.memmap(path, np.float32, "r", shape=(nv, 3 * len(names))), names


def fit_pca(cols, keep_cols, kmax=KMAX, chunk=1 << 16):
    """brdfz.bench.pca's basis (median, mean, components) of the kept columns, two passes in chunks."""
    from brdfz.bench.pca import OFFSET, PcaBasis

    nv = cols.shape[0]
    median = np.empty(nv, np.float32)
    mean = np.empty(nv, np.float32)
    gram = np.zeros((keep_cols.size, keep_cols.size))

    def mapped(s):
        blk = np.asarray(cols[s:s + chunk][:, keep_cols], np.float32)
        if not np.isfinite(blk).all():
            blk = np.where(np.isfinite(blk), blk, np.nanmedian(blk, axis=1, keepdims=True))
        med = np.clip(np.median(blk, axis=1), 0, None)
        blk = np.log((np.clip(blk, 0, None) + OFFSET) / (med[:, None] + OFFSET))
        mu = blk.mean(axis=1, dtype=np.float64).astype(np.float32)
        return med, mu, blk - mu[:, None]

    for s in range(0, nv, chunk):
        med, mu, blk = mapped(s)
        median[s:s + chunk], mean[s:s + chunk] = med, mu
        b = blk.astype(np.float64)
        gram += b.T @ b
    evals, evecs = np.linalg.eigh(gram)
    order = np.argsort(evals)[::-1][:kmax]
    sv = np.sqrt(np.clip(evals[order], 0, None))
    v = evecs[:, order] / np.where(sv > 0, sv, 1)
    comps = np.empty((kmax, nv), np.float32)
    for s in range(0, nv, chunk):
        comps[:, s:s + chunk] = (mapped(s)[2].astype(np.float64) @ v).T
    return PcaBasis(median, mean, comps, sv, [])


def nielsen_bins(basis, n_max: int, candidates: np.ndarray, k: int = K_PLAN) -> np.ndarray:
    """Positions (into the valid bins) of n_max MERL bins chosen by the conditioning of Q_k on them:
    the first k by QR with column pivoting of Q_k^T (a greedy volume maximization), then greedily
    the candidate that keeps cond(Q_S^T Q_S) lowest (10 at a time past 50 rows, 50 past 400), among
    PCA_CANDIDATES bins."""
    from numpy.linalg import eigvalsh

    q = basis.components[:k, candidates].T.astype(np.float64)  # (C, k)
    chosen: list = []
    # pivoted QR (Businger-Golub) of q^T, by hand: the row of largest residual norm, then deflate
    r = q.copy()
    for _ in range(k):
        c = int(np.argmax(np.einsum("ij,ij->i", r, r)))
        chosen.append(c)
        v = r[c] / np.linalg.norm(r[c])
        r -= np.outer(r @ v, v)
        r[chosen] = 0
    g = q[chosen].T @ q[chosen]
    avail = np.ones(q.shape[0], bool)
    avail[chosen] = False
    while len(chosen) < n_max:
        step = 1 if len(chosen) < 50 else (10 if len(chosen) < 400 else 50)
        step = min(step, n_max - len(chosen))
        idx = np.flatnonzero(avail)
        cand = q[idx]
        ev = eigvalsh(g[None] + cand[:, :, None] * cand[:, None, :])
        cond = ev[:, -1] / np.maximum(ev[:, 0], 1e-300)
        pick = idx[np.argsort(cond, kind="stable")[:step]]
        for c in pick:
            chosen.append(int(c))
            g += np.outer(q[c], q[c])
            avail[c] = False
    return candidates[np.asarray(chosen)]


def pca_reconstruct(basis, pos, values, k: int, name: str):
    """Least squares on k components from rho (n, 3) at valid-bin positions ``pos``."""
    from brdfz.bench.pca import OFFSET, _geometry

    cosmap = _geometry()["cosmap"][pos]
    rho_p = np.clip(values, 0, None) * cosmap[:, None]
    med = basis.median[pos].astype(np.float64)[:, None]
    m = np.log((rho_p + OFFSET) / (med + OFFSET)) - basis.mean[pos].astype(np.float64)[:, None]
    q = basis.components[:k, pos].astype(np.float64).T  # (n, k)
    coeffs = np.linalg.lstsq(q, m, rcond=None)[0].T  # (3, k)
    return basis.reconstruct(coeffs, name)


def pca_candidates(seed: int = 0) -> np.ndarray:
    """Valid-bin positions whose centre has both polar angles <= 80 degrees (a seeded subset)."""
    mask = merl_geometric_mask()
    ci, co = cos_terms(*(g[mask] for g in merl_grid_angles()))
    cmin = np.cos(np.radians(MAX_THETA_DEG))
    ok = np.flatnonzero((ci >= cmin) & (co >= cmin))
    rng = np.random.default_rng(seed)
    return np.sort(rng.choice(ok, size=min(PCA_CANDIDATES, ok.size), replace=False))


# -- the run -----------------------------------------------------------------------------------

class Scorer:
    def __init__(self, reference, scenes):
        self.valid = reference.valid
        self.scenes = scenes
        flat = lookup_values(reference)
        self.images = [s.render(flat) for s in scenes]

    def psnrs(self, table):
        flat = lookup_values(table, self.valid)
        return {s.envmap.name: round(psnr(r, s.render(flat), s.sphere.mask), 3)
                for r, s in zip(self.images, self.scenes)}


def encode_decode(data_or_path, filename=None, **kw):
    t = time.perf_counter()
    entry = brdfz.encode(data_or_path, filename=filename, **kw)
    enc_s = time.perf_counter() - t
    return entry, entry.merl_table(), enc_s


def loo_runtime_folder(name: str, log=log) -> str:
    """A copy of the shipped model folder whose sparse.json was learned without ``name``."""
    import shutil

    from learn_plan import cached_jacobians, learn, reference_latents
    from brdfz.runtime.model import NPRuntime

    rt = NPRuntime()
    folder = os.path.join(cache_dir("sparse", "loo"), name)
    target = os.path.join(folder, "sparse.json")
    if os.path.isfile(target):
        return folder
    os.makedirs(folder, exist_ok=True)
    for f in os.listdir(rt.folder):
        if f != "sparse.json":
            shutil.copy(os.path.join(rt.folder, f), folder)
    names, latents = reference_latents()
    data = learn(rt, names, latents, [name], jac_cache=cached_jacobians(rt, names, latents))
    with open(target + ".tmp", "w") as f:
        json.dump(data, f)
    os.replace(target + ".tmp", target)
    return folder


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--nbrdf", type=int, default=8, help="NBRDF tables (spread over the names, dev ones left out)")
    ap.add_argument("--rgl", type=int, default=5, help="RGL files (likewise)")
    ap.add_argument("--only", default=None, help="comma-separated material names instead")
    ap.add_argument("--counts", default=",".join(map(str, COUNTS)))
    ap.add_argument("--seed", type=int, default=0, help="random directions' seed")
    ap.add_argument("--no-pca", action="store_true")
    ap.add_argument("--pca-only", action="store_true", help="only the Nielsen peer (to merge with a --no-pca run)")
    ap.add_argument("--loo", action="store_true", help="also plans/priors learned without the material")
    ap.add_argument("--no-shipped", action="store_true",
                    help="skip the shipped plan (learned with every training material) when --loo is given")
    ap.add_argument("--resolution", type=int, default=BenchOptions.resolution)
    ap.add_argument("--lights", type=int, default=BenchOptions.n_lights)
    ap.add_argument("--out", default=None)
    ap.add_argument("--merge", nargs="+", default=None, metavar="JSON",
                    help="combine the rows of earlier runs (e.g. a --no-pca and a --pca-only run) into --out")
    args = ap.parse_args()
    if args.merge:
        return merge(args.merge, args.out)
    counts = [int(c) for c in args.counts.split(",")]
    from brdfz.bench.paths import shared_path
    from brdfz.corpus.nbrdf import NbrdfFits
    from brdfz.formats.rgl import RglBsdf
    from brdfz.runtime.model import NPRuntime

    rt = NPRuntime()
    fits = NbrdfFits()
    rgl_dir = shared_path("data", "rgl")
    rgl_names = sorted(f[:-5] for f in os.listdir(rgl_dir) if f.endswith(".bsdf")) if rgl_dir else []
    if args.only:
        mats = args.only.split(",")
    else:
        mats = spread([n for n in fits.names if n not in DEV_NBRDF], args.nbrdf) + \
            spread([n for n in rgl_names if n not in DEV_RGL], args.rgl)
    envs = report_envmaps()
    scenes = [LitSphere(e, args.resolution, args.lights) for e in envs]
    env_names = [e.name for e in envs]
    cols = None
    if not args.no_pca:
        cols, ref_names = reference_columns()
        cand = pca_candidates()
    rows_out = []
    t_all = time.perf_counter()
    for mi, name in enumerate(mats):
        t_mat = time.perf_counter()
        is_rgl = name in rgl_names
        if is_rgl:
            path = os.path.join(rgl_dir, name + ".bsdf")
            bsdf = RglBsdf.from_file(path)
            ref = bsdf.to_merl_table()
            sampler = bsdf.eval_rusinkiewicz
            full_src = path
        else:
            ref = fits.table(name)
            sampler = lambda a, b, c, _n=name: fits.eval_fr(_n, a, b, c)  # noqa: E731
            full_src = ref
        ref.name = name
        scorer = Scorer(ref, scenes)

        def record(method, n, table, enc_s=None, **extra):
            ps = scorer.psnrs(table)
            row = {"material": name, "set": "rgl" if is_rgl else "nbrdf", "method": method, "n": n, "psnr": ps,
                   "psnr_mean": round(float(np.mean(list(ps.values()))), 3), **extra}
            if enc_s is not None:
                row["encode_s"] = round(enc_s, 3)
            rows_out.append(row)
            log(f"[{mi + 1}/{len(mats)}] {name:26s} {method:12s} {str(n):>5s} "
                + " ".join(f"{v:6.2f}" for v in ps.values()) + (f"  enc {enc_s:.2f} s" if enc_s else ""))

        loo = loo_runtime_folder(name) if args.loo and not args.pca_only else None
        if not args.pca_only:
            _, table, enc_s = encode_decode(full_src, name=name)
            record("full", "all", table, enc_s)
        for n in ([] if args.pca_only else counts):
            if not (args.no_shipped and loo is not None):
                cols_, rows = plan_rows(n, rt)
                e, table, enc_s = encode_decode(measured_csv(rows, sampler), filename=f"{name}-plan{n}.csv", name=name)
                record("planned", n, table, enc_s)
            if loo is not None:
                loo_rt = NPRuntime(loo)
                e, table, enc_s = encode_decode(measured_csv(plan_rows(n, loo_rt)[1], sampler),
                                                filename=f"{name}-loo{n}.csv", name=name, model=loo)
                record("planned-loo", n, table, enc_s)
            e, table, enc_s = encode_decode(measured_csv(random_rows(n, args.seed + n), sampler),
                                            filename=f"{name}-random{n}.csv", name=name)
            record("random", n, table, enc_s)
        if cols is not None:
            keep = np.array([c for c in range(cols.shape[1]) if ref_names[c // 3] != name])
            t = time.perf_counter()
            basis = fit_pca(cols, keep)
            pos_all = nielsen_bins(basis, max(counts), cand)
            log(f"  PCA basis and Nielsen bins: {time.perf_counter() - t:.0f} s")
            mask = merl_geometric_mask()
            ang = [g[mask] for g in merl_grid_angles()]
            for n in counts:
                pos = pos_all[:n]
                vals = np.clip(np.nan_to_num(sampler(*(a[pos] for a in ang)), nan=0.0, posinf=0.0), 0, None)
                for k in PCA_K:
                    if k <= n:
                        record(f"nielsen-pca-k{k}", n, pca_reconstruct(basis, pos, vals, k, name))
        log(f"  {name}: {time.perf_counter() - t_mat:.0f} s")
        save(args, mats, counts, env_names, rows_out, t_all, final=False)
    save(args, mats, counts, env_names, rows_out, t_all, final=True)


def save(args, mats, counts, env_names, rows_out, t_all, final):
    """Write --out (after every material, so that a stopped run keeps what it measured)."""
    summary = summarize(rows_out, env_names)
    out = {"date": datetime.date.today().isoformat(), "machine": machine_info(),
           "command": "python benchmarks/sparse_acquisition.py " + " ".join(sys.argv[1:]),
           "protocol": {"renderer": "brdfz.bench.render (median-cut lights, MERL floor lookup)",
                        "resolution": args.resolution, "lights": args.lights, "envmaps": env_names,
                        "psnr": "linear HDR, sphere pixels, peak = max of the reference image",
                        "random": "uniform in solid angle over both hemispheres, polar angles <= 80 deg, "
                                  "seed = --seed + N"},
           "materials": mats, "done": sorted({r["material"] for r in rows_out}), "counts": counts,
           "rows": rows_out, "summary": summary, "seconds": round(time.perf_counter() - t_all, 1)}
    text = json.dumps(out, indent=1)
    if args.out:
        with open(args.out + ".tmp", "w") as f:
            f.write(text + "\n")
        os.replace(args.out + ".tmp", args.out)
    if final:
        print(json.dumps(summary, indent=1))


def merge(paths, out_path):
    runs = [json.load(open(p)) for p in paths]
    rows = [r for run in runs for r in run["rows"]]
    env_names = runs[0]["protocol"]["envmaps"]
    out = dict(runs[0], rows=rows, summary=summarize(rows, env_names),
               materials=[m for run in runs for m in run["materials"]],
               done=sorted({r["material"] for r in rows}),
               command=" && ".join(run["command"] for run in runs),
               seconds=round(sum(run["seconds"] for run in runs), 1), merged_from=len(runs))
    if out_path:
        with open(out_path, "w") as f:
            f.write(json.dumps(out, indent=1) + "\n")
        with open(os.path.splitext(out_path)[0] + ".md", "w") as f:
            f.write(markdown(out))
    print(json.dumps(out["summary"], indent=1))


LABELS = {"planned-loo": "`brdfz plan` (learned without the material)", "planned": "`brdfz plan` (shipped)",
          "random": "random directions", "nielsen-pca": "Nielsen et al. 2015 (PCA, its own bins; best k)"}


def markdown(out) -> str:
    """Mean PSNR (the three environments' mean) per set, method and count, as a Markdown table."""
    counts = [str(c) for c in out["counts"]]
    lines = [f"`{out['command']}`", "", f"Materials: {len(out['done'])}; {out['machine']['cpu']}.", ""]
    for st, block in out["summary"].items():
        full = block.get("full", {}).get("all")
        n_mat = full["materials"] if full else "?"
        lines += [f"**{st}** ({n_mat} materials; the full-data latent entry: "
                  f"{full['mean']:.2f} dB)" if full else f"**{st}**", "",
                  "| directions | " + " | ".join(counts) + " |", "|---|" + "---:|" * len(counts)]
        for key in ("planned-loo", "planned", "random", "nielsen-pca"):
            if key in block:
                lines.append(f"| {LABELS[key]} | " + " | ".join(
                    f"{block[key][c]['mean']:.2f}" if c in block[key] else "" for c in counts) + " |")
        lines.append("")
    return "\n".join(lines)


def summarize(rows, env_names):
    """Mean PSNR per set, method and count (the best PCA k per count as ``nielsen-pca``)."""
    out = {}
    for st in sorted({r["set"] for r in rows}):
        rs = [r for r in rows if r["set"] == st]
        block = {}
        for method in dict.fromkeys(r["method"] for r in rs):
            for n in dict.fromkeys(r["n"] for r in rs if r["method"] == method):
                sel = [r for r in rs if r["method"] == method and r["n"] == n]
                block.setdefault(method, {})[str(n)] = {
                    "materials": len(sel),
                    **{e: round(float(np.mean([r["psnr"][e] for r in sel])), 2) for e in env_names},
                    "mean": round(float(np.mean([r["psnr_mean"] for r in sel])), 2),
                    **({"encode_s": round(float(np.mean([r["encode_s"] for r in sel])), 2)}
                       if all("encode_s" in r for r in sel) else {})}
        best = {}
        for key, per_n in block.items():
            if key.startswith("nielsen-pca-k"):
                for n, v in per_n.items():
                    if n not in best or v["mean"] > best[n]["mean"]:
                        best[n] = dict(v, k=int(key.rsplit("k", 1)[1]))
        if best:
            block["nielsen-pca"] = best
        out[st] = block
    return out


if __name__ == "__main__":
    main()
