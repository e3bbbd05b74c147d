"""The ``reference-table`` row of ``brdfz bench --renderer mitsuba`` alone, for RGL files.

Mitsuba's ``measured`` plugin on the file against the bench's own reference table (the file
tabulated at the MERL bin centres) through the brdfz plugin, same scene, seed and spp as the
bench (``brdfz.mitsuba.bench``), plus the noise floor. Writes a bench-shaped JSON (``results``
rows only) that ``benchmarks/mitsuba_bench_compare.py`` merges with bench reports.

    python benchmarks/experiments/mitsuba_reference_table.py FILE.bsdf ... --envmap default --out OUT.json
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("files", nargs="+")
    ap.add_argument("--envmap", action="append", default=None)
    ap.add_argument("--resolution", type=int, default=128)
    ap.add_argument("--spp", type=int, default=64)
    ap.add_argument("--out", required=True)
    a = ap.parse_args()
    from brdfz.bench.envmap import load_envmap
    from brdfz.bench.render import lookup_values
    from brdfz.bench.runner import collect_materials
    from brdfz.mitsuba.bench import mitsuba_scenes, pseudo_rows

    envs = [load_envmap(e) for e in (a.envmap or ["default"])]
    scenes = mitsuba_scenes(envs, a.resolution, a.spp)
    results = []
    for mat in collect_materials(a.files):
        flat = lookup_values(mat.load())
        for sc in scenes:
            sc.render_reference(mat, flat)
        rows = pseudo_rows(mat.name, scenes)
        results += rows
        print(json.dumps(rows), file=sys.stderr)
    with open(a.out, "w") as f:
        json.dump({"command": " ".join(["python"] + sys.argv), "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
                   "protocol": {"renderer": f"mitsuba {scenes[0].variant}, {a.spp} spp",
                                "envmaps": [{"name": e.name} for e in envs]},
                   "results": results}, f, indent=1)


if __name__ == "__main__":
    main()
