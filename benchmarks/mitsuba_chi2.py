"""Mitsuba's chi-square test (``mitsuba.chi2``) of the brdfz BSDF's sample() against its pdf().

Every BRDF entry of the given archives, at incident elevations ``--theta`` (radians), with the
test's defaults (1,000,000 samples, 101 x 50 histogram cells, significance 0.01 after Sidak
correction) except ``--ires``: the points per cell at which it integrates pdf(). The tabulated
density is piecewise constant with small, sharp cells around the highlight, which 4 x 4 points
per cell (the default) misjudge; the script reports each ``--ires`` given.

Adapter: ``mitsuba.chi2.BSDFAdapter`` counts a sample whose *weight* is zero as no sample at all.
A network entry is exactly 0 over whole regions (ReLU), where the defensive cosine part of the
sampler still puts probability, so that adapter would drop valid samples that pdf() counts
(black-obsidian's mainNet: 10% of them). ``--adapter pdf`` (default) is the same adapter with a
sample valid when its pdf is positive, which is what sample() and pdf() promise each other;
``--adapter mitsuba`` runs Mitsuba's as is.

    python benchmarks/mitsuba_chi2.py LIB.brdfz ... --ires 4 --ires 16 --out benchmarks/results/NAME.json
"""

from __future__ import annotations

import argparse
import json
import os
import re
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def pdf_adapter(props, wi):
    """mitsuba.chi2.BSDFAdapter with samples valid where their pdf is positive (see the docstring)."""
    import drjit as dr
    import mitsuba as mi

    def context(n):
        si = dr.zeros(mi.SurfaceInteraction3f, n)
        si.wi = wi
        return si, mi.BSDFContext()

    def sample_func(sample, *args):
        bsdf = mi.load_dict(props)
        si, ctx = context(dr.width(sample))
        bs, _ = bsdf.sample(ctx, si, sample[0], mi.Vector2f([sample[1], sample[2]]))
        return bs.wo, dr.select(bs.pdf > 0, 1.0, 0.0)

    def pdf_func(wo, *args):
        bsdf = mi.load_dict(props)
        si, ctx = context(dr.width(wo))
        return bsdf.pdf(ctx, si, wo)

    return sample_func, pdf_func


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("inputs", nargs="+", help="archives (every BRDF entry) or MERL .binary tables")
    ap.add_argument("--theta", type=float, action="append", default=None)
    ap.add_argument("--ires", type=int, action="append", default=None)
    ap.add_argument("--adapter", choices=["pdf", "mitsuba"], default="pdf")
    ap.add_argument("--out", required=True)
    a = ap.parse_args()
    import brdfz.mitsuba as bm

    bm.set_variant("llvm_ad_rgb")
    import math

    from mitsuba.chi2 import BSDFAdapter, ChiSquareTest, SphericalDomain

    from brdfz.mitsuba.preview import entry_names

    rows = []
    for path in a.inputs:
        for name in entry_names(path):
            for ires in a.ires or [4]:
                for theta in a.theta or [0.2, 0.9, 1.4]:
                    props = {"type": "brdfz", "filename": path}
                    if name:
                        props["entry"] = name
                    wi = [math.sin(theta), 0.0, math.cos(theta)]
                    if a.adapter == "pdf":
                        sample, pdf = pdf_adapter(props, wi)
                    else:
                        sample, pdf = BSDFAdapter("brdfz", props, wi=wi)
                    test = ChiSquareTest(domain=SphericalDomain(), sample_func=sample, pdf_func=pdf,
                                         sample_dim=3, ires=ires)
                    ok = bool(test.run())
                    p = re.search(r"p-value = ([0-9.e+-]+)", test.messages)
                    s = re.search(r"PDF sum = ([0-9.]+)", test.messages)
                    h = re.search(r"Histogram sum = ([0-9.]+)", test.messages)
                    row = {"file": os.path.basename(path), "entry": name or os.path.basename(path), "theta_i": theta,
                           "ires": ires, "adapter": a.adapter, "passed": ok, "p_value": float(p.group(1)) if p else None,
                           "pdf_sum": float(s.group(1)) if s else None,
                           "histogram_sum": float(h.group(1)) if h else None}
                    rows.append(row)
                    print(json.dumps(row), file=sys.stderr)
    if os.path.exists("chi2_data.py"):  # the test's dump of its last failure
        os.remove("chi2_data.py")
    with open(a.out, "w") as f:
        json.dump({"command": " ".join(["python"] + sys.argv),
                   "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), "rows": rows}, f, indent=1)
    print(f"wrote {a.out}", file=sys.stderr)


if __name__ == "__main__":
    main()
