"""How closely exported shader code (brdfz export-shader) follows the float64 reference.

    python benchmarks/shader_agreement.py LIB.brdfz [LIB.brdfz ...] [--requantize] [--variants]

Every mainnet entry of the LIBs (with --requantize: its layers stored again in each of the five
dtypes) runs as GLSL in WebGL2 (headless Chromium) and as C (gcc), on the direction pairs of
brdfz.export.check.direction_pairs (random, wi close to wo, wi == wo, normal incidence, theta_h = 0,
grazing, below the horizon). Printed: the worst relative error |got - ref| / max(|ref|, 1e-3 1/sr)
per group (the tests' measure: below 1e-3 1/sr an absolute error), against the spec's reference
(float32 network) and against the same network in float64.

--variants also runs two other GLSL feature computations on the same entries, to show why the
spec uses the trig-free form with (wi - wo)/2: "wi-based" (the trig-free form with d rotated from
wi itself) and "acos" (the acos/atan2/sin/cos form of the spec's first pseudo-code).
"""

from __future__ import annotations

import argparse
import re
import sys
import time

import numpy as np

from brdfz.archive import MainnetEntry, read_archive
from brdfz.export import c_source, glsl_source
from brdfz.export.check import (
    WebGLEvaluator, all_pairs, direction_pairs, eval_c, reference_eval, relative_error, webgl_unavailable,
)

DTYPES = ("float32", "float16", "int8", "mixed", "mixed8")
FLOOR = 1e-3  # 1/sr

_ACOS_FEATURES = """vec4 {p}_features(vec3 wi, vec3 wo) {{
    vec3 h = normalize(wi + wo);
    float theta_h = acos(clamp(h.z, -1.0, 1.0));
    float phi_h = atan(h.y, h.x);
    float c = cos(-phi_h), s = sin(-phi_h);
    vec3 t = vec3(c * wi.x - s * wi.y, s * wi.x + c * wi.y, wi.z);
    c = cos(-theta_h); s = sin(-theta_h);
    vec3 d = vec3(c * t.x + s * t.z, t.y, -s * t.x + c * t.z);
    float theta_d = acos(clamp(d.z, -1.0, 1.0));
    float phi_d = atan(d.y, d.x);
    return vec4(sqrt(max(theta_h, 0.0) / 1.5707963267948966), theta_d / 1.5707963267948966,
                sin(2.0 * phi_d), cos(2.0 * phi_d));
}}
"""


def variant(src: str, name: str, prefix: str) -> str:
    if name == "trig-free":
        return src
    if name == "wi-based":  # d from wi itself: cancels where wi ~ wo, and wi == wo gives noise
        out = src.replace("vec3 p = 0.5 * (wi - wo);", "vec3 p = wi;")
        assert out != src
        return out
    if name == "acos":
        start = src.index(f"vec4 {prefix}_features(")
        end = src.index("\n}\n", start) + 3
        return src[:start] + _ACOS_FEATURES.format(p=prefix) + src[end:]
    raise ValueError(name)


def entries_of(paths, requantize: bool):
    out = []
    for path in paths:
        for e in read_archive(path).entries:
            if e.kind != "mainnet":
                continue
            if requantize:
                out += [MainnetEntry(f"{e.name}-{dt}", e.layers, dt).dequantized() for dt in DTYPES]
            else:
                out.append(e)
    return out


def report(label, groups, got, ref, floor):
    err = relative_error(got, ref, floor)
    cells, start = [], 0
    for name, (wi, _) in groups.items():
        cells.append(f"{err[start:start + len(wi)].max():.1e}")
        start += len(wi)
    print(f"  {label:30s} " + " ".join(f"{c:>9s}" for c in cells) + f"   worst {err.max():.2e}")
    return float(err.max())


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("libs", nargs="+")
    ap.add_argument("--requantize", action="store_true", help="store each entry again in every dtype")
    ap.add_argument("--variants", action="store_true", help="also run the wi-based and acos GLSL features")
    ap.add_argument("--no-glsl", action="store_true")
    args = ap.parse_args()
    groups = direction_pairs()
    wi, wo = all_pairs(groups)
    entries = entries_of(args.libs, args.requantize)
    print(f"{len(entries)} entries, {len(wi)} direction pairs; groups: " + ", ".join(
        f"{n} ({len(g[0])})" for n, g in groups.items()))
    print(f"{'':32s} " + " ".join(f"{re.sub(r'[^a-z]', '', n)[:9]:>9s}" for n in groups))
    t = time.time()
    c_results = eval_c({f"m{k}": c_source(e, f"m{k}") for k, e in enumerate(entries)}, wi, wo)
    c_time = time.time() - t
    glsl = None if args.no_glsl else webgl_unavailable()
    worst: dict[str, float] = {}

    def keep(key, v):
        worst[key] = max(worst.get(key, 0.0), v)

    ev = WebGLEvaluator() if glsl is None and not args.no_glsl else None
    try:
        t = time.time()
        for e, c in zip(entries, c_results):
            r32, r64 = reference_eval(e, wi, wo), reference_eval(e, wi, wo, "float64")
            print(f"{e.name} ({e.dtype}, {'-'.join(map(str, e.widths))}, f_r up to {r32.max():.3g} 1/sr)")
            keep("float32 network vs float64 network", report("float32 net vs float64 net", groups, r32, r64, FLOOR))
            keep("C vs float64 network", report("C vs float64 net", groups, c, r64, FLOOR))
            keep("C vs float32 network", report("C vs float32 net", groups, c, r32, FLOOR))
            if ev is None:
                continue
            for name in (("trig-free", "wi-based", "acos") if args.variants else ("trig-free",)):
                g = ev.eval({"m": variant(glsl_source(e, "m"), name, "m")}, wi, wo)[0]
                keep(f"GLSL {name} vs float32 network", report(f"GLSL {name} vs float32 net", groups, g, r32, FLOOR))
                if name == "trig-free":
                    keep("GLSL trig-free vs float64 network", report("GLSL trig-free vs float64 net", groups, g, r64, FLOOR))
        glsl_time = time.time() - t
    finally:
        if ev is not None:
            ev.close()
    print("\nworst over all entries (|got - ref| / max(|ref|, 1e-3 1/sr)):")
    for k, v in worst.items():
        print(f"  {k:40s} {v:.2e}")
    print(f"C: {c_time:.1f} s to compile and run; " + (f"GLSL: {glsl_time:.1f} s" if ev else f"GLSL skipped: {glsl}"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
