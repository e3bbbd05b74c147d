"""Side by side: ``brdfz bench --renderer mitsuba`` reports against the project renderer's report.

Reads one or more Mitsuba bench JSON files (e.g. one per material, or one holding
``{"reports": [...]}``) and one project-renderer bench
JSON of the same materials and methods (or, with ``--project rows``, the ``project_psnr`` that
``benchmarks/mitsuba_bench_rgl.py`` wrote into each row: the project renderer on the very entries
Mitsuba scored); writes a markdown table per material and method: Mitsuba PSNR with its noise
floor, project-renderer PSNR, per environment, then the means over the materials both cover and
where the two renderers disagree (ranking of the methods per material and environment, the
differences Mitsuba - project, the pairs below Mitsuba's noise floor). The table RMSE of both
reports is printed too: equal values show that both benches scored the same encoded entries.
``--check FILE:COLUMN=METHOD`` compares the rows' project PSNRs with a committed project-renderer
result (a bench report's method COLUMN, or a ``rows`` report's ``psnr`` column COLUMN).

    python benchmarks/mitsuba_bench_compare.py MITSUBA.json... --project PROJECT.json --out REPORT.md
    python benchmarks/mitsuba_bench_compare.py DIR/*.json --project rows \
        --check RESULT.json:brdfz=brdfz-latent --out REPORT.md
"""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np


def load_rows(paths):
    rows, meta = {}, None
    for p in paths:
        with open(p) as f:
            data = json.load(f)
        for rep in data.get("reports", [data]):  # a bench report, or {"reports": [report, ...]}
            meta = meta or rep
            for r in rep["results"]:
                if "error" not in r:
                    rows[(r["material"], r["method"])] = r
    return rows, meta


def load_check(spec, envs):
    """{(material, method): {env: psnr}} of a committed project-renderer result, FILE:COLUMN=METHOD."""
    path, _, cols = spec.rpartition(":")
    col, _, method = cols.partition("=")
    with open(path) as f:
        data = json.load(f)
    out = {}
    if "rows" in data:  # e.g. benchmarks/latent_released.py: row["psnr"][column] = [per env]
        names = data.get("envs", envs)
        for r in data["rows"]:
            if col in r.get("psnr", {}):
                out[(r["name"], method)] = dict(zip(names, r["psnr"][col]))
    else:
        for rep in data.get("reports", [data]):
            for r in rep["results"]:
                if r.get("method") == col and "error" not in r:
                    out[(r["material"], method)] = r["psnr"]
    return path, out


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("mitsuba", nargs="+")
    ap.add_argument("--project", required=True, help="a project-renderer bench JSON, or 'rows': the rows' project_psnr")
    ap.add_argument("--check", action="append", default=[], metavar="FILE:COLUMN=METHOD")
    ap.add_argument("--out", required=True)
    a = ap.parse_args()
    mrows, mmeta = load_rows(a.mitsuba)
    envs = [e["name"] for e in mmeta["protocol"]["envmaps"]]
    if a.project == "rows":
        prows = {k: dict(r, psnr=r["project_psnr"]) for k, r in mrows.items() if "project_psnr" in r}
    else:
        prows, _ = load_rows([a.project])
    pseudo = ("noise-floor", "reference-table")
    methods = [m for m in dict.fromkeys(k[1] for k in mrows) if m not in pseudo]
    materials = sorted({k[0] for k in mrows if k[1] not in pseudo and k in prows})
    out = [f"# brdfz bench: Mitsuba renderer against the project renderer ({len(materials)} materials)", "",
           f"- Mitsuba: {mmeta['protocol'].get('renderer', '')}; command: `{mmeta['command']}` (per file)",
           f"- Project renderer: " + ("the same entries through `brdfz.bench.render.LitSphere` "
                                      "(`project_psnr` of each row, benchmarks/mitsuba_bench_rgl.py)"
                                      if a.project == "rows" else f"`{a.project}`"),
           f"- Cells: Mitsuba PSNR / project-renderer PSNR, dB; rows `noise-floor` (Mitsuba's reference "
           f"against itself with another seed) and `reference-table` (the project's reference table through the "
           f"plugin against Mitsuba's reference, where the report has it); `rmse`: table RMSE in the Mitsuba "
           f"report / the project report", ""]
    out.append("| material | method | " + " | ".join(envs) + " | rmse |")
    out.append("|---|---|" + "---:|" * len(envs) + "---:|")
    sums = {m: {e: ([], []) for e in envs} for m in list(pseudo) + methods}
    for mat in materials:
        for m in pseudo:
            row = mrows.get((mat, m))
            if row:
                vals = [row["psnr"].get(e) for e in envs]
                for e, v in zip(envs, vals):
                    sums[m][e][0].append(v)
                out.append(f"| {mat} | {m} | " + " | ".join(f"{v:.2f}" for v in vals) + " | |")
        for m in methods:
            if (mat, m) not in mrows or (mat, m) not in prows:
                continue
            mr, pr = mrows[(mat, m)], prows[(mat, m)]
            cells = []
            for e in envs:
                mv, pv = mr["psnr"].get(e), pr["psnr"].get(e)
                cells.append(f"{mv:.2f} / {pv:.2f}")
                sums[m][e][0].append(mv)
                sums[m][e][1].append(pv)
            out.append(f"| {mat} | {m} | " + " | ".join(cells) + f" | {mr['table_rmse']:.4f} / {pr['table_rmse']:.4f} |")
    out += ["", "**Means** over the materials above:", "",
            "| method | " + " | ".join(envs) + " |", "|---|" + "---:|" * len(envs)]
    for m in list(pseudo) + methods:
        cells = []
        for e in envs:
            mv, pv = sums[m][e]
            n = f" (n={len(mv)})" if m in pseudo else ""
            cells.append((f"{np.mean(mv):.2f}" + (f" / {np.mean(pv):.2f}" if pv else "") + n) if mv else "")
        if any(cells):
            out.append(f"| {m} | " + " | ".join(cells) + " |")
    if len(methods) == 2 and all(sums[m][e][1] for m in methods for e in envs):
        a_, b_ = methods
        out.append(f"| {a_} - {b_} | " + " | ".join(
            f"{np.mean(sums[a_][e][0]) - np.mean(sums[b_][e][0]):+.2f} / "
            f"{np.mean(sums[a_][e][1]) - np.mean(sums[b_][e][1]):+.2f}" for e in envs) + " |")
    out += disagreements(mrows, prows, materials, methods, envs)
    for spec in a.check:
        path, crows = load_check(spec, envs)
        d = [abs(prows[k]["psnr"][e] - crows[k][e]) for k in crows if k in prows and k[0] in materials
             for e in envs if e in crows[k]]
        n_keys = len({k for k in crows if k in prows and k[0] in materials})
        out += ["", f"Check against `{path}` ({spec.rpartition(':')[2]}): {n_keys} entries, {len(d)} values, "
                    f"largest |project PSNR here - there| = {max(d) if d else float('nan'):.4f} dB"]
    with open(a.out, "w") as f:
        f.write("\n".join(out) + "\n")
    print("\n".join(out))


def disagreements(mrows, prows, materials, methods, envs):
    """Where the renderers disagree: ranking, signed differences, pairs under the noise floor."""
    out = ["", "**Where the renderers disagree** (per material and environment):", ""]
    pairs = [(mat, e) for mat in materials for e in envs
             if all((mat, m) in mrows and (mat, m) in prows for m in methods)]
    if len(methods) >= 2:
        same = sum(1 for mat, e in pairs
                   if np.argsort([-mrows[(mat, m)]["psnr"][e] for m in methods]).tolist()
                   == np.argsort([-prows[(mat, m)]["psnr"][e] for m in methods]).tolist())
        out.append(f"- same ranking of {', '.join(methods)}: {same} of {len(pairs)} pairs")
        for m in methods:
            best = sum(1 for mat, e in pairs
                       if max(methods, key=lambda x: mrows[(mat, x)]["psnr"][e]) == m)
            bestp = sum(1 for mat, e in pairs
                        if max(methods, key=lambda x: prows[(mat, x)]["psnr"][e]) == m)
            out.append(f"- {m} ahead: Mitsuba {best}, project {bestp} of {len(pairs)}")
        diff_rank = [(mat, e) for mat, e in pairs
                     if np.argsort([-mrows[(mat, m)]["psnr"][e] for m in methods]).tolist()
                     != np.argsort([-prows[(mat, m)]["psnr"][e] for m in methods]).tolist()]
        if diff_rank:
            out.append("- ranked differently: " + ", ".join(f"{mat} ({e})" for mat, e in diff_rank))
    for m in methods:
        d = [(mrows[(mat, m)]["psnr"][e] - prows[(mat, m)]["psnr"][e], mat, e) for mat, e in pairs]
        v = np.array([x[0] for x in d])
        lo, hi = min(d), max(d)
        floor = [(mat, e) for mat, e in pairs
                 if (mat, "noise-floor") in mrows and mrows[(mat, m)]["psnr"][e] < mrows[(mat, "noise-floor")]["psnr"][e]]
        reft = [(mat, e) for mat, e in pairs if (mat, "reference-table") in mrows
                and mrows[(mat, m)]["psnr"][e] > mrows[(mat, "reference-table")]["psnr"][e]]
        out.append(f"- {m}: Mitsuba - project mean {v.mean():+.2f} dB, median {np.median(v):+.2f}, "
                   f"lower in {int((v < 0).sum())} of {len(v)}; most lower {lo[0]:+.2f} ({lo[1]}, {lo[2]}), "
                   f"most higher {hi[0]:+.2f} ({hi[1]}, {hi[2]}); below Mitsuba's noise floor in {len(floor)}, "
                   f"above the reference-table row in {len(reft)}")
    tpairs = [(mat, e) for mat, e in pairs if all("mitsuba_table_ref_psnr" in mrows[(mat, m)] for m in methods)]
    if tpairs:  # Mitsuba scored against the project's reference (its table through the plugin)
        def rank(rows, key, mat, e):
            return np.argsort([-rows[(mat, m)][key][e] for m in methods]).tolist()

        n_mats = len({mat for mat, _ in tpairs})
        out += ["", f"Mitsuba against the project's reference (the file's MERL table through the plugin, seed 0; "
                    f"`mitsuba_table_ref_psnr`, {n_mats} materials, {len(tpairs)} pairs):", ""]
        if len(methods) >= 2:
            same_p = sum(rank(mrows, "mitsuba_table_ref_psnr", mat, e) == rank(prows, "psnr", mat, e)
                         for mat, e in tpairs)
            same_m = sum(rank(mrows, "mitsuba_table_ref_psnr", mat, e) == rank(mrows, "psnr", mat, e)
                         for mat, e in tpairs)
            out.append(f"- same ranking as the project renderer: {same_p} of {len(tpairs)}; as Mitsuba against "
                       f"the original file: {same_m} of {len(tpairs)}")
        for m in methods:
            t = np.array([mrows[(mat, m)]["mitsuba_table_ref_psnr"][e] for mat, e in tpairs])
            pj = np.array([prows[(mat, m)]["psnr"][e] for mat, e in tpairs])
            fi = np.array([mrows[(mat, m)]["psnr"][e] for mat, e in tpairs])
            out.append(f"- {m}: mean {t.mean():.2f} dB (against the file: {fi.mean():.2f}, project renderer: "
                       f"{pj.mean():.2f}); against the table - project: mean {np.mean(t - pj):+.2f}, "
                       f"range {np.min(t - pj):+.2f} .. {np.max(t - pj):+.2f}")
    return out


if __name__ == "__main__":
    sys.exit(main())
