"""``brdfz bench --renderer mitsuba`` per file, with the project renderer's PSNR of the same encodings.

For each input file this runs exactly ``brdfz bench FILE --renderer mitsuba ... --json DIR/NAME.json``
(the CLI, in this process, so the models load once for all files), with one addition: every image
the Mitsuba bench renders (reference and reconstructions) is also rendered by the project renderer
(``brdfz.bench.render.LitSphere``: 512 median-cut lights, MERL floor lookup, the same resolution),
so each method row of the JSON gets ``project_psnr`` for the very entry that Mitsuba scored (no
second encoding, whose result could differ). The project reference of an RGL file is, as in the
project bench, the file's table at the MERL bin centres. With ``--table-reference`` each method row
also gets ``mitsuba_table_ref_psnr``: its Mitsuba image against Mitsuba's render of that same
table (the project's reference, through the plugin, seed 0), i.e. Mitsuba scoring against the
project renderer's reference, which separates the choice of reference from the choice of renderer.

    python benchmarks/mitsuba_bench_rgl.py /work/shared/data/rgl/*.bsdf --outdir DIR -- \\
        --renderer mitsuba --spp 64 --envmap default --envmap grace.exr --envmap uffizi.exr \\
        --methods brdfz-latent,brdfz-mainnet
    python benchmarks/mitsuba_bench_rgl.py --merge DIR OUT.json     # the per-file reports as {"reports": [...]}
then ``benchmarks/mitsuba_bench_compare.py OUT.json --project rows --out REPORT.md``.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def _patch(table_reference=False):
    """Wrap brdfz.mitsuba.bench's scenes: each render also goes through the project renderer."""
    import brdfz.mitsuba.bench as mb
    from brdfz.bench.render import LitSphere, psnr

    log: list = []  # (material, env, psnr, psnr against Mitsuba's table reference) per reconstruction

    class Both(mb.MitsubaSphere):
        def __init__(self, envmap, resolution, *args, **kw):
            super().__init__(envmap, resolution, *args, **kw)
            self.project = LitSphere(envmap, resolution)
            self.project_ref = None
            self.material = None

        def render_reference(self, material, flat):
            self.material = material.name
            self.project_ref = self.project.render(flat)
            ref = super().render_reference(material, flat)
            self.table_ref = self._render(self._table_bsdf(flat), self.seed) if table_reference else None
            return ref

        def render(self, table, reference_valid=None):
            img = self.project.render(table, reference_valid)
            out = super().render(table, reference_valid)
            log.append((self.material, self.envmap.name, psnr(self.project_ref, img, self.project.sphere.mask),
                        psnr(self.table_ref, out, self.sphere.mask) if self.table_ref is not None else None))
            return out

    def scenes(envmaps, resolution, spp=mb.DEFAULT_SPP, variant=None, log=None):
        return [Both(env, resolution, spp, 0, variant, log) for env in envmaps]

    mb.mitsuba_scenes = scenes
    return log


def merge(folder, out):
    import glob

    reps = []
    for p in sorted(glob.glob(os.path.join(folder, "*.json"))):
        with open(p) as f:
            reps.append(json.load(f))
    with open(out, "w") as f:
        json.dump({"reports": reps}, f, indent=1)
    print(f"{out}: {len(reps)} reports, {sum(r['wall_s'] for r in reps):.1f} s in all, load average "
          f"{min(float(x[0]) for r in reps for x in r['loadavg_before_after']):.2f}-"
          f"{max(float(x[0]) for r in reps for x in r['loadavg_before_after']):.2f}", file=sys.stderr)


def main():
    if sys.argv[1:2] == ["--merge"]:
        return merge(sys.argv[2], sys.argv[3])
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("files", nargs="+")
    ap.add_argument("--outdir", required=True)
    ap.add_argument("--table-reference", action="store_true", help="also score against Mitsuba's table reference")
    argv = sys.argv[1:]
    cut = argv.index("--") if "--" in argv else len(argv)
    a = ap.parse_args(argv[:cut])
    bargs = argv[cut + 1:]  # after --: the brdfz bench options
    os.makedirs(a.outdir, exist_ok=True)
    log = _patch(a.table_reference)
    from brdfz.cli.main import cli

    for path in a.files:
        name = os.path.splitext(os.path.basename(path))[0]
        out = os.path.join(a.outdir, name + ".json")
        if os.path.exists(out):
            print(f"{name}: {out} exists, skipped", file=sys.stderr, flush=True)
            continue
        del log[:]
        argv = ["bench", path] + bargs + ["--json", out + ".tmp", "-f", "-q"]
        sys.argv = ["brdfz"] + argv  # the command recorded in the report
        t0 = time.time()
        with open("/proc/loadavg") as f:
            load0 = f.read().split()[:3]
        cli.main(args=argv, prog_name="brdfz", standalone_mode=False)
        with open("/proc/loadavg") as f:
            load1 = f.read().split()[:3]
        with open(out + ".tmp") as f:
            rep = json.load(f)
        rows = [r for r in rep["results"] if r["method"] not in ("noise-floor", "reference-table") and "error" not in r]
        envs = [e["name"] for e in rep["protocol"]["envmaps"]]
        if len(log) != len(rows) * len(envs):
            raise SystemExit(f"{name}: {len(log)} project renders for {len(rows)} rows x {len(envs)} environments")
        for i, r in enumerate(rows):
            part = log[i * len(envs):(i + 1) * len(envs)]
            assert all(x[0] == r["material"] for x in part) and [x[1] for x in part] == envs
            r["project_psnr"] = {e: round(float(v), 4) if np.isfinite(v) else None for _, e, v, _ in part}
            if a.table_reference:
                r["mitsuba_table_ref_psnr"] = {e: round(float(v), 4) if np.isfinite(v) else None
                                               for _, e, _, v in part}
        rep["command_wrapper"] = "python benchmarks/mitsuba_bench_rgl.py (project_psnr: the same entries " \
                                 "through brdfz.bench.render.LitSphere, 512 lights)"
        rep["wall_s"] = round(time.time() - t0, 1)
        rep["loadavg_before_after"] = [load0, load1]
        with open(out, "w") as f:
            json.dump(rep, f, indent=1)
        os.remove(out + ".tmp")
        summ = " ".join(f"{r['method']} " + "/".join(f"{r['psnr'][e]:.2f}|{r['project_psnr'][e]:.2f}" for e in envs)
                        for r in rows)
        print(f"{name}: {rep['wall_s']} s load {' '.join(load0)} -> {' '.join(load1)}  {summ}", file=sys.stderr,
              flush=True)


if __name__ == "__main__":
    sys.exit(main())
