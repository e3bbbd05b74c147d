"""Wall time of ``brdfz render`` (a fresh process each time: imports, model loading, JIT, render, PNG).

Each target's first run starts from an empty render cache (``brdfz.render.cache``, in a temporary
$BRDFZ_CACHE): a latent entry's table is decoded; the later runs find it there. Dr.Jit's own
kernel cache (~/.drjit) is left as it is: warm after the first render of a kind of entry.

    python benchmarks/mitsuba_render_time.py LIB.brdfz:ENTRY ... --repeats 3 --out benchmarks/results/NAME.json
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("targets", nargs="+", help="ARCHIVE:ENTRY")
    ap.add_argument("--resolution", type=int, default=256)
    ap.add_argument("--spp", type=int, default=64)
    ap.add_argument("--variant", default="llvm_ad_rgb")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--out", required=True)
    a = ap.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as d:
        for ti, target in enumerate(a.targets):
            path, entry = target.rsplit(":", 1)
            times = []
            env = dict(os.environ, BRDFZ_CACHE=os.path.join(d, f"cache-{ti}"))
            for r in range(a.repeats):
                out = os.path.join(d, f"{ti}-{entry}-{r}.png")
                cmd = [sys.executable, "-m", "brdfz.cli.main", "render", path, "--entry", entry, "-o", out,
                       "--resolution", str(a.resolution), "--spp", str(a.spp), "--variant", a.variant]
                t0 = time.perf_counter()
                p = subprocess.run(cmd, capture_output=True, text=True, env=env)
                dt = time.perf_counter() - t0
                if p.returncode:
                    sys.exit(f"{' '.join(cmd)} failed: {p.stderr.strip()}")
                times.append(round(dt, 3))
                print(f"{target}: {dt:.2f} s  ({p.stderr.strip().splitlines()[0]})", file=sys.stderr)
            rows.append({"archive": os.path.basename(path), "entry": entry, "wall_s": times,
                         "first_s": times[0], "median_later_s": sorted(times[1:])[len(times[1:]) // 2] if
                         len(times) > 1 else None, "stderr": p.stderr.strip()})
    with open(a.out, "w") as f:
        json.dump({"command": " ".join(["python"] + sys.argv), "resolution": a.resolution, "spp": a.spp,
                   "variant": a.variant, "cpu_count": os.cpu_count(), "load_average_after": os.getloadavg(),
                   "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), "rows": rows}, f, indent=1)
    print(f"wrote {a.out}", file=sys.stderr)


if __name__ == "__main__":
    main()
