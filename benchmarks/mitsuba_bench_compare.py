"""Side by side: ``brdfz bench --renderer mitsuba`` reports against the project renderer's report.

Reads one or more Mitsuba bench JSON files (e.g. one per material, or one holding
``{"reports": [...]}``) and one project-renderer bench
JSON of the same materials and methods; writes a markdown table per material and method: Mitsuba
PSNR with its noise floor, project-renderer PSNR, per environment, then the means over the
materials both cover. The table RMSE of both reports is printed too: equal values show that both
benches scored the same encoded entries.

    python benchmarks/mitsuba_bench_compare.py MITSUBA.json... --project PROJECT.json --out REPORT.md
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


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("mitsuba", nargs="+")
    ap.add_argument("--project", required=True)
    ap.add_argument("--out", required=True)
    a = ap.parse_args()
    mrows, mmeta = load_rows(a.mitsuba)
    prows, _ = load_rows([a.project])
    envs = [e["name"] for e in mmeta["protocol"]["envmaps"]]
    pseudo = ("noise-floor", "reference-table")
    methods = [m for m in dict.fromkeys(k[1] for k in mrows) if m not in pseudo]
    materials = sorted({k[0] for k in mrows if k[1] not in pseudo and k in prows})
    out = [f"# brdfz bench: Mitsuba renderer against the project renderer ({len(materials)} materials)", "",
           f"- Mitsuba: {mmeta['protocol'].get('renderer', '')}; command: `{mmeta['command']}` (per file)",
           f"- Project renderer: `{a.project}`",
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
    with open(a.out, "w") as f:
        f.write("\n".join(out) + "\n")
    print("\n".join(out))


if __name__ == "__main__":
    sys.exit(main())
