"""Mitsuba's chi-square test (``mitsuba.chi2``) of the brdfz BSDF's sample() against its pdf().

Every BRDF entry of the given archives (and MERL tables), at incident elevations ``--theta``
(radians), with the test's defaults (1,000,000 samples, 101 x 50 histogram cells, significance
0.01) except ``--ires``: the points per cell (per axis) at which it integrates pdf() with the
trapezoid rule (Mitsuba's default 4). The tabulated density is piecewise constant over small,
sharp half-vector cells around the highlight, which few points misjudge, most at grazing incidence
(``brdfz.mitsuba.chi2``); that module's ``ChunkedChiSquareTest`` runs the same test with pdf()
integrated in chunks, so that ``--ires 256`` fits in memory, and ``--ires-fine N`` integrates again
with N x N points the cells where pdf() varies enough for the first rule to be off by 0.1
standard deviations of the cell's count (an adaptive rule).

``--control roughconductor:ALPHA`` (repeatable) runs the same test on Mitsuba's own GGX
``roughconductor`` (analytic pdf, Mitsuba's adapter): whether a BSDF that is known to be right
passes at a given ``--ires``.

Adapter: ``mitsuba.chi2.BSDFAdapter`` counts a sample whose *weight* is zero as no sample at all.
A network entry is exactly 0 over whole regions (ReLU), where the defensive cosine part of the
sampler still puts probability, so that adapter would drop valid samples that pdf() counts
(black-obsidian's mainNet: 10% of them). ``--adapter pdf`` (default) is the same adapter with a
sample valid when its pdf is positive, which is what sample() and pdf() promise each other;
``--adapter mitsuba`` runs Mitsuba's as is.

    python benchmarks/mitsuba_chi2.py LIB.brdfz ... --ires 4 --ires 64 --ires 256 \
        --control roughconductor:0.01 --out benchmarks/results/NAME.json
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("inputs", nargs="*", help="archives (every BRDF entry) or MERL .binary tables")
    ap.add_argument("--theta", type=float, action="append", default=None)
    ap.add_argument("--ires", type=int, action="append", default=None)
    ap.add_argument("--ires-fine", type=int, default=None,
                    help="then this many points per axis in cells where pdf() varies (adaptive)")
    ap.add_argument("--adapter", choices=["pdf", "mitsuba"], default="pdf")
    ap.add_argument("--control", action="append", default=[], help="roughconductor:ALPHA (GGX)")
    ap.add_argument("--out", required=True)
    a = ap.parse_args()
    import brdfz.mitsuba as bm

    variant = bm.set_variant("llvm_ad_rgb")
    from mitsuba.chi2 import BSDFAdapter

    from brdfz.mitsuba.chi2 import pdf_adapter, run_chi2
    from brdfz.mitsuba.preview import entry_names

    cases = []  # (file, entry, props, kind)
    for path in a.inputs:
        for name in entry_names(path):
            props = {"type": "brdfz", "filename": path}
            if name:
                props["entry"] = name
            cases.append((os.path.basename(path), name or os.path.basename(path), props, "brdfz"))
    for c in a.control:
        kind, alpha = c.split(":")
        cases.append(("(control)", f"{kind} GGX alpha {alpha}",
                      {"type": kind, "alpha": float(alpha), "distribution": "ggx"}, "control"))
    rows = []
    for file, entry, props, kind in cases:
        for ires in a.ires or [4]:
            for theta in a.theta or [0.2, 0.9, 1.4]:
                wi = [math.sin(theta), 0.0, math.cos(theta)]
                if kind == "control" or a.adapter == "mitsuba":
                    sample, pdf = BSDFAdapter(props["type"], props, wi=wi)
                else:
                    sample, pdf = pdf_adapter(props, wi)
                t0 = time.perf_counter()
                test = run_chi2(sample, pdf, ires=ires, ires_fine=a.ires_fine)
                p = re.search(r"p-value = ([0-9.e+-]+)", test.messages)
                s = re.search(r"PDF sum = ([0-9.]+)", test.messages)
                h = re.search(r"Histogram sum = ([0-9.]+)", test.messages)
                row = {"file": file, "entry": entry, "theta_i": theta, "ires": ires,
                       "ires_fine": a.ires_fine, "refined_cells": test.refined_cells,
                       "adapter": "mitsuba" if kind == "control" else a.adapter, "passed": test.passed,
                       "p_value": float(p.group(1)) if p else None,
                       "pdf_sum": float(s.group(1)) if s else None,
                       "histogram_sum": float(h.group(1)) if h else None,
                       "seconds": round(time.perf_counter() - t0, 2)}
                rows.append(row)
                print(json.dumps(row), file=sys.stderr)
    with open(a.out, "w") as f:
        json.dump({"command": " ".join(["python"] + sys.argv), "variant": variant,
                   "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), "load_average": os.getloadavg(),
                   "rows": rows}, f, indent=1)
    print(f"wrote {a.out}", file=sys.stderr)


if __name__ == "__main__":
    main()
