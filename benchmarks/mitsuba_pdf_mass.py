"""Does the Dr.Jit pdf() of the tabulated sampler integrate to what sample() draws? (no quadrature of wo)

The chi-square test integrates pdf() over outgoing directions with a trapezoid rule, whose error
at grazing incidence is what this script removes: it integrates in the sampler's own half-vector
cells instead. For incident elevation theta_i, every cell (a, b) of the slice sample() uses is
probed at ``--points`` stratified-jittered half vectors h, drawn as sample() draws them (uniform in
solid angle within the cell); wo = reflect(wi, h). Then

    mass  = sum over cells of P_cell x (fraction of the cell's h with wo above the horizon)
          = the probability that a table sample is valid (sample() returns it with pdf > 0)
    integral = sum over probes of pdf_table(wo) x 4 (wi . h) x Omega_cell / points

(the change of variables wo -> h has Jacobian 4 |wi . h|), for pdf_table the table part of the
plugin's Dr.Jit pdf() (its cosine share subtracted) and of the numpy reference. If pdf() is the
density of sample(), integral = mass up to the probes' rounding; the script also counts the probes
where the Dr.Jit pdf differs from the cell's exact density P_cell / (Omega_cell 4 wi.h) by more
than 1% (float32 rounding of h across a cell edge).

    python benchmarks/mitsuba_pdf_mass.py LIB.brdfz ... --theta 1.4 --theta 1.5 --out benchmarks/results/NAME.json
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def check(path, entry, theta, points, seed=0):
    import drjit as dr
    import mitsuba as mi

    from brdfz.mitsuba import plugin

    brdf, smp = plugin.load_material(path, entry, "linear", "tabulated")
    props = {"type": "brdfz", "filename": path}
    if entry:
        props["entry"] = entry
    bsdf = mi.load_dict(props)
    S = smp.settings
    t = int(smp.slice_of(np.array([theta]))[0])
    wi = np.array([math.sin(theta), 0.0, math.cos(theta)])
    rng = np.random.default_rng(seed)
    k = int(round(math.sqrt(points)))
    a = np.repeat(np.arange(S.n_u), S.n_v * k * k)
    b = np.tile(np.repeat(np.arange(S.n_v), k * k), S.n_u)
    j = np.tile(np.arange(k * k), S.n_u * S.n_v)
    fx = (j // k + rng.random(a.size)) / k
    fy = (j % k + rng.random(a.size)) / k
    s_h = smp.row_s[a] + fx * (smp.row_s[a + 1] - smp.row_s[a])
    th = 2 * np.arcsin(np.sqrt(s_h))
    ph = (b + fy) / S.n_v * 2 * np.pi - np.pi
    h = np.stack([np.sin(th) * np.cos(ph), np.sin(th) * np.sin(ph), np.cos(th)], 1)
    d = h @ wi
    wo = 2 * d[:, None] * h - wi
    P = smp.cell_mass[t, a, b]
    valid = (wo[:, 2] > 0) & (d > 0)
    n = k * k
    mass = float(np.sum(P[valid]) / n)
    jac = smp.cell_solid_angle[a] * 4 * d
    np_tab = smp._table_pdf(np.broadcast_to(wi, wo.shape), wo)
    si = dr.zeros(mi.SurfaceInteraction3f, wo.shape[0])
    si.wi = mi.Vector3f(*[np.full(wo.shape[0], x, np.float32) for x in wi])
    full = np.array(bsdf.pdf(mi.BSDFContext(), si, mi.Vector3f(wo.T.astype(np.float32))), np.float64)
    dr_tab = (full - S.cosine_mix * np.clip(wo[:, 2], 0, None) / np.pi) / (1 - S.cosine_mix)
    ratio = np.where(valid & (P > 0), dr_tab * jac / np.where(P > 0, P, 1.0), 1.0)
    off = np.abs(ratio - 1) > 0.01
    return {"theta_i": theta, "slice": t, "probes": int(valid.sum()),
            "table_mass_valid": mass,
            "integral_numpy_pdf": float(np.sum(np.where(valid, np_tab * jac, 0)) / n),
            "integral_drjit_pdf": float(np.sum(np.where(valid, dr_tab * jac, 0)) / n),
            "probes_off_by_1pct": int(off.sum()), "mass_of_probes_off": float(np.sum(P[off]) / n),
            # what the chi-square histogram sum should be: the cosine share is always valid
            "expected_histogram_sum": (1 - S.cosine_mix) * mass + S.cosine_mix}


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("inputs", nargs="+")
    ap.add_argument("--theta", type=float, action="append", default=None)
    ap.add_argument("--points", type=int, default=64, help="probes per cell (a square number)")
    ap.add_argument("--out", required=True)
    a = ap.parse_args()
    import brdfz.mitsuba as bm

    variant = bm.set_variant("llvm_ad_rgb")
    from brdfz.mitsuba.preview import entry_names

    rows = []
    for path in a.inputs:
        for name in entry_names(path):
            for theta in a.theta or [0.2, 0.9, 1.4, 1.5]:
                r = dict(file=os.path.basename(path), entry=name or os.path.basename(path),
                         **check(path, name, theta, a.points))
                rows.append(r)
                print(json.dumps(r), file=sys.stderr)
    with open(a.out, "w") as f:
        json.dump({"command": " ".join(["python"] + sys.argv), "variant": variant,
                   "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), "rows": rows}, f, indent=1)
    print(f"wrote {a.out}", file=sys.stderr)


if __name__ == "__main__":
    main()
