"""``brdfz decode --format bsdf`` (RGL adaptive-parameterization files, brdfz/formats/rgl_write.py)
rendered by Mitsuba 3's own ``measured`` plugin, against the same entries through the ``brdfz`` plugin.

Scene: a unit sphere seen from 4 units (perspective, fov 30 degrees, 128 x 128, box filter), the
``uffizi.exr`` probe in the project's orientation (``brdfz.mitsuba.scene.envmap_emitter``), the
``path`` integrator with max_depth 2, 256 spp, llvm_ad_rgb. PSNR over the pixels whose centre lies
on the sphere, peak = the reference image's maximum there.

Per input (RGL files and NBRDF tables; each encoded as a latent and a mainnet entry, cached in --work):

* ``direct``: the input itself written as a .bsdf (an RGL file through brdfz's reader, an NBRDF
  table through ``TableBrdf``), against the input rendered the way the bench renders it (the RGL
  file by ``measured``, the table by the ``brdfz`` plugin);
* per entry: seconds to write the file (a latent entry's table decoded before); ``psnr_vs_plugin``:
  ``measured`` reading the written file against the ``brdfz`` plugin rendering the entry (the target
  is >= 40 dB); for RGL inputs the round trip: ``roundtrip_written`` = the written file against the
  ORIGINAL file (both by ``measured``) and ``roundtrip_plugin`` = the ``brdfz`` plugin against the
  original (the written file should lose at most 0.5 dB to the plugin);
* every comparison renders the reference with seed 0 and the other image with seed 1, so that
  their noise is independent (``measured`` against ``measured`` with one seed shares the sample
  stream and scores several dB too high: kept as ``*_same_seed``); the noise floors are each
  image against itself with the other seed. At 256 spp the floors are 37-44 dB, so the plain PSNRs
  are mostly noise: ``bias_psnr`` takes it out (``bias_psnr()``: the squared bias of the expected
  images, estimated from the two seeds of each side), which is what the 40 dB target is about;
* every ``measured`` load's log messages above Info (``load_warnings``: none expected);
* ``--spectral``: the entry also written with ``--spectral``, loaded in scalar_spectral and rendered
  in llvm_ad_spectral against the RGB file in llvm_ad_rgb (what RGB-to-spectrum plus spectral
  rendering of an RGB environment costs);
* ``--chi2 NAME``: Mitsuba's chi-square test (``brdfz.mitsuba.chi2``, 10^6 samples, ires 16 with
  128 x 128 points in the cells where the density varies, its ``measured_adapter``) of ``measured``
  on that input's written latent file, and on the original file as a control when it is an RGL file.

Writes OUT (JSON) and OUT with .md (the summary table; ``--summarize OUT.json ...`` writes it again).

    python benchmarks/rgl_write_roundtrip.py --rgl chm_light_blue_rgb acrylic_felt_green_rgb \
        vch_golden_yellow_rgb cc_ibiza_sunset_rgb --nbrdf gold-metallic-paint2 specular-blue-phenolic \
        --spectral --chi2 chm_light_blue_rgb --work /tmp/rgl-write \
        --out benchmarks/results/2026-12-24-rgl-write-roundtrip.json
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

RES, SPP, FOV, DISTANCE = 128, 256, 30.0, 4.0


def cpu_model() -> str:
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor()


def sphere_mask(res: int) -> np.ndarray:
    """Pixels whose centre ray hits the unit sphere seen from DISTANCE with FOV (square film)."""
    c = ((np.arange(res) + 0.5) / res * 2 - 1) * math.tan(math.radians(FOV / 2))
    r2 = c[None, :] ** 2 + c[:, None] ** 2
    return r2 / (1 + r2) < 1.0 / DISTANCE ** 2


def psnr(ref, img, mask) -> float:
    peak = float(ref[mask].max())
    mse = float(np.mean((ref[mask] - img[mask]) ** 2))
    return round(10 * math.log10(peak * peak / mse), 3) if mse > 0 else float("inf")


def bias_psnr(ref0, ref1, img0, img1, mask):
    """PSNR of the expected images (the noise taken out): with independent seeds
    MSE(ref0, img1) = bias^2 + var_ref + var_img, and MSE(x0, x1) = 2 var_x, so
    bias^2 = MSE(ref0, img1) - MSE(ref0, ref1) / 2 - MSE(img0, img1) / 2. None when that is not
    positive (no bias measurable above the noise)."""
    def mse(a, b):
        return float(np.mean((a[mask] - b[mask]) ** 2))

    b2 = mse(ref0, img1) - 0.5 * mse(ref0, ref1) - 0.5 * mse(img0, img1)
    peak = float(ref0[mask].max())
    return round(10 * math.log10(peak * peak / b2), 2) if b2 > 0 else None


class Renderer:
    def __init__(self, env_path: str, res: int, spp: int):
        from brdfz.bench.envmap import load_envmap

        self.env = load_envmap(env_path)
        self.res, self.spp = res, spp
        self.mask = sphere_mask(res)
        self.messages: list = []
        self._appender = None

    def use(self, variant: str):
        import brdfz.mitsuba as bm

        if variant.endswith("_rgb"):
            bm.set_variant(variant)  # registers the brdfz plugin with it
        else:
            bm.import_mitsuba().set_variant(variant)
        mi = bm.import_mitsuba()
        if self._appender is None:  # one logger for all variants
            outer = self

            class Capture(mi.Appender):
                def append(self, level, text):
                    if level > mi.LogLevel.Info:
                        outer.messages.append(f"{level.name}: {text.strip()}")

                def log_progress(self, *args):
                    pass

            self._appender = Capture()  # kept: the logger does not own the Python object
            mi.logger().add_appender(self._appender)
        return mi

    def scene(self, bsdf: dict, seed: int) -> dict:
        from brdfz.mitsuba.scene import envmap_emitter
        from brdfz.mitsuba.variants import import_mitsuba

        mi = import_mitsuba()
        T = mi.ScalarTransform4f
        return {
            "type": "scene",
            "integrator": {"type": "path", "max_depth": 2},
            "sensor": {"type": "perspective", "fov": FOV, "fov_axis": "x",
                       "to_world": T().look_at(origin=[-DISTANCE, 0, 0], target=[0, 0, 0], up=[0, 0, 1]),
                       "sampler": {"type": "independent", "sample_count": self.spp, "seed": seed},
                       "film": {"type": "hdrfilm", "width": self.res, "height": self.res,
                                "rfilter": {"type": "box"}, "pixel_format": "rgb"}},
            "sphere": {"type": "sphere", "bsdf": bsdf},
            "env": envmap_emitter(self.env.pixels),
        }

    def render(self, bsdf: dict, seed: int = 0):
        """(image (H, W, 3) float64, seconds, messages above Info while loading and rendering)."""
        from brdfz.mitsuba.scene import render_scene

        self.messages.clear()
        t0 = time.perf_counter()
        img = render_scene(self.scene(bsdf, seed), spp=self.spp, seed=seed).astype(np.float64)
        return img, round(time.perf_counter() - t0, 2), list(self.messages)


def encoded(path: str, name: str, mode: str, work: str) -> str:
    """The input encoded in ``mode`` (cached in ``work`` as NAME.MODE.brdfz)."""
    import brdfz

    out = os.path.join(work, f"{name}.{mode}.brdfz")
    if not os.path.exists(out):
        t0 = time.perf_counter()
        entry = brdfz.encode(path, mode=mode, name=name)
        arch = brdfz.Archive([entry])
        arch.save(out)
        print(f"encoded {name} ({mode}) in {time.perf_counter() - t0:.1f} s", file=sys.stderr)
    return out


def main():
    if sys.argv[1:2] == ["--summarize"]:  # the .md of an earlier run's JSON
        for path in sys.argv[2:]:
            with open(path) as f:
                print(write_summary(json.load(f), path))
        return
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--rgl", nargs="*", default=[], help="RGL file names (in --rgl-dir, without .bsdf)")
    ap.add_argument("--nbrdf", nargs="*", default=[], help="NBRDF material names")
    ap.add_argument("--modes", nargs="*", default=["latent", "mainnet"])
    ap.add_argument("--rgl-dir", default=os.path.join("..", "shared", "data", "rgl"))
    ap.add_argument("--envmap", default=os.path.join("..", "shared", "data", "envmaps", "uffizi.exr"))
    ap.add_argument("--res", type=int, default=RES)
    ap.add_argument("--spp", type=int, default=SPP)
    ap.add_argument("--resolution", default=None, help="--bsdf-resolution of the written files")
    ap.add_argument("--spectral", action="store_true")
    ap.add_argument("--chi2", action="append", default=[])
    ap.add_argument("--work", required=True, help="folder for encoded entries and written files (kept)")
    ap.add_argument("--out", required=True)
    a = ap.parse_args()
    os.makedirs(a.work, exist_ok=True)

    import brdfz
    from brdfz.formats.merl import read_merl
    from brdfz.formats.rgl import RglBsdf
    from brdfz.formats.rgl_write import entry_rgl_bytes, parse_resolution, rgl_bytes
    from brdfz.render.material import TableBrdf

    resolution = parse_resolution(a.resolution)
    inputs = [("rgl", n, os.path.abspath(os.path.join(a.rgl_dir, n + ".bsdf"))) for n in a.rgl]
    if a.nbrdf:
        from brdfz.corpus.nbrdf import materialize_nbrdf

        inputs += [("nbrdf", n, p) for n, p, _ in materialize_nbrdf(a.work, a.nbrdf)]
    r = Renderer(a.envmap, a.res, a.spp)
    r.use("llvm_ad_rgb")
    rows, spectral_jobs, chi2_jobs = [], [], []

    def write(path, data):
        with open(path, "wb") as f:
            f.write(data)

    for kind, name, path in inputs:
        row = {"input": name, "kind": kind, "entries": {}}
        # the input itself, and how the bench renders it
        t0 = time.perf_counter()
        if kind == "rgl":
            src = RglBsdf.from_file(path)
            direct = rgl_bytes(src.eval_fr, name, resolution)
            ref_bsdf = {"type": "measured", "filename": path}
        else:
            direct = rgl_bytes(TableBrdf(read_merl(path), "merl").eval, name, resolution)
            ref_bsdf = {"type": "brdfz", "filename": path}
        direct_s = round(time.perf_counter() - t0, 2)
        direct_path = os.path.join(a.work, f"{name}.direct.bsdf")
        write(direct_path, direct)
        ref, ref_s, ref_msgs = r.render(ref_bsdf, 0)
        ref1, _, _ = r.render(ref_bsdf, 1)
        img, img_s, msgs = r.render({"type": "measured", "filename": direct_path}, 0)
        img1, _, _ = r.render({"type": "measured", "filename": direct_path}, 1)
        row["reference"] = {"bsdf": ref_bsdf["type"], "render_s": ref_s, "noise_floor": psnr(ref, ref1, r.mask),
                            "load_warnings": ref_msgs}
        row["direct"] = {"write_s": direct_s, "psnr": psnr(ref, img1, r.mask),
                         "psnr_same_seed": psnr(ref, img, r.mask),
                         "bias_psnr": bias_psnr(ref, ref1, img, img1, r.mask), "render_s": img_s,
                         "load_warnings": msgs}
        print(name, "direct", row["direct"], "floor", row["reference"]["noise_floor"], file=sys.stderr)
        for mode in a.modes:
            arch_path = encoded(path, name, mode, a.work)
            entry = brdfz.open(arch_path)[name]
            if entry.kind == "latent":
                entry.merl_table()  # decoded once, outside the write timing (the plugin decodes it too)
            t0 = time.perf_counter()
            data = entry_rgl_bytes(entry, resolution)
            write_s = round(time.perf_counter() - t0, 2)
            out = os.path.join(a.work, f"{name}.{mode}.bsdf")
            write(out, data)
            plug = {"type": "brdfz", "filename": arch_path, "entry": name}
            p0, p_s, _ = r.render(plug, 0)
            p1, _, _ = r.render(plug, 1)
            m0, m_s, m_msgs = r.render({"type": "measured", "filename": out}, 0)
            m1, _, _ = r.render({"type": "measured", "filename": out}, 1)
            e = {"kind": entry.kind, "write_s": write_s, "bytes": len(data),
                 "psnr_vs_plugin": psnr(p0, m1, r.mask), "psnr_vs_plugin_same_seed": psnr(p0, m0, r.mask),
                 "bias_psnr_vs_plugin": bias_psnr(p0, p1, m0, m1, r.mask),
                 "plugin_noise_floor": psnr(p0, p1, r.mask), "measured_noise_floor": psnr(m0, m1, r.mask),
                 "render_s": {"plugin": p_s, "measured": m_s}, "load_warnings": m_msgs}
            if kind == "rgl":
                # against the original rendered with seed 0, both with seed 1: independent noise (with
                # the same seed, measured against measured shares its sample stream and scores high)
                e["roundtrip_written"] = psnr(ref, m1, r.mask)
                e["roundtrip_plugin"] = psnr(ref, p1, r.mask)
                e["roundtrip_written_minus_plugin"] = round(e["roundtrip_written"] - e["roundtrip_plugin"], 3)
                e["roundtrip_same_seed"] = {"written": psnr(ref, m0, r.mask), "plugin": psnr(ref, p0, r.mask)}
                e["roundtrip_bias_psnr"] = {"written": bias_psnr(ref, ref1, m0, m1, r.mask),
                                            "plugin": bias_psnr(ref, ref1, p0, p1, r.mask)}
            row["entries"][mode] = e
            print(name, mode, json.dumps(e), file=sys.stderr)
            if a.spectral:
                spec = os.path.join(a.work, f"{name}.{mode}_spec.bsdf")
                t0 = time.perf_counter()
                write(spec, entry_rgl_bytes(entry, resolution, spectral=True))
                e["spectral_write_s"] = round(time.perf_counter() - t0, 2)
                spectral_jobs.append((e, spec, m0))
            if name in a.chi2 and mode == "latent":
                chi2_jobs.append((name, f"{name} written ({mode})", out))
                if kind == "rgl":
                    chi2_jobs.append((name, f"{name} original (control)", path))
        rows.append(row)

    chi2_rows = []
    if chi2_jobs:
        from brdfz.mitsuba.chi2 import measured_adapter, run_chi2

        for name, label, path in chi2_jobs:
            for theta in (0.2, 0.9, 1.4):
                wi = [math.sin(theta), 0.0, math.cos(theta)]
                sample, pdf = measured_adapter({"type": "measured", "filename": path}, wi)
                t0 = time.perf_counter()
                test = run_chi2(sample, pdf, ires=16, ires_fine=128)
                c = {"case": label, "theta_i": theta, "passed": test.passed,
                     "p_value": _find(r"p-value = ([0-9.e+-]+)", test.messages),
                     "pdf_sum": _find(r"PDF sum = ([0-9.]+)", test.messages),
                     "histogram_sum": _find(r"Histogram sum = ([0-9.]+)", test.messages),
                     "seconds": round(time.perf_counter() - t0, 1)}
                chi2_rows.append(c)
                print("chi2", json.dumps(c), file=sys.stderr)

    if spectral_jobs:
        mi = r.use("scalar_spectral")
        for e, spec, _ in spectral_jobs:
            r.messages.clear()
            mi.load_dict({"type": "measured", "filename": spec})
            e["spectral_load_warnings_scalar"] = list(r.messages)
        r.use("llvm_ad_spectral")
        for e, spec, m0 in spectral_jobs:
            s0, s_s, s_msgs = r.render({"type": "measured", "filename": spec}, 0)
            e["spectral_psnr_vs_rgb_file"] = psnr(m0, s0, r.mask)
            e["spectral_render_s"] = s_s
            e["spectral_load_warnings"] = s_msgs

    result = {"command": " ".join(["python"] + sys.argv), "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
              "cpu": cpu_model(), "cores": os.cpu_count(), "load_average": os.getloadavg(),
              "scene": {"res": a.res, "spp": a.spp, "integrator": "path max_depth 2", "fov": FOV,
                        "distance": DISTANCE, "envmap": os.path.basename(a.envmap), "variant": "llvm_ad_rgb"},
              "resolution": str(resolution), "rows": rows, "chi2": chi2_rows}
    os.makedirs(os.path.dirname(os.path.abspath(a.out)), exist_ok=True)
    with open(a.out, "w") as f:
        json.dump(result, f, indent=1)
    table = write_summary(result, a.out)
    print(f"wrote {a.out}", file=sys.stderr)
    print(table)


def _find(pattern, text):
    import re

    m = re.search(pattern, text or "")
    return float(m.group(1)) if m else None


def summary(result) -> str:
    """Markdown: per entry the PSNR against the brdfz plugin (and with the noise taken out), the
    noise floors, and for RGL inputs the round trip against the original file."""
    def f(v):
        return "-" if v is None else f"{v:.1f}"

    lines = ["| input | direct: dB (bias only) | entry | write s | vs plugin: dB (bias only) | noise floors: "
             "plugin, measured | round trip vs original, written / plugin: dB (bias only) |",
             "|---|---|---|---|---|---|---|"]
    for row in result["rows"]:
        d = row["direct"]
        for mode, e in row["entries"].items():
            rt = "-"
            if "roundtrip_written" in e:
                b = e["roundtrip_bias_psnr"]
                rt = (f"{f(e['roundtrip_written'])} / {f(e['roundtrip_plugin'])} "
                      f"({f(b['written'])} / {f(b['plugin'])})")
            lines.append(f"| {row['input']} | {f(d['psnr'])} ({f(d['bias_psnr'])}) | {mode} | {e['write_s']} | "
                         f"{f(e['psnr_vs_plugin'])} ({f(e['bias_psnr_vs_plugin'])}) | "
                         f"{f(e['plugin_noise_floor'])}, {f(e['measured_noise_floor'])} | {rt} |")
    if result.get("chi2"):
        lines.append("")
    for c in result.get("chi2", []):
        lines.append(f"- chi2 {c['case']}, theta_i {c['theta_i']}: {'passed' if c['passed'] else 'FAILED'} "
                     f"(p = {c['p_value']})")
    spec = [(row["input"], mode, e["spectral_psnr_vs_rgb_file"]) for row in result["rows"]
            for mode, e in row["entries"].items() if "spectral_psnr_vs_rgb_file" in e]
    if spec:
        lines += ["", "spectral file (llvm_ad_spectral) against the RGB file (llvm_ad_rgb), dB: "
                  + ", ".join(f"{n} {m} {v:.1f}" for n, m, v in spec)]
    return "\n".join(lines)


def write_summary(result, out: str) -> str:
    table = summary(result)
    with open(os.path.splitext(out)[0] + ".md", "w") as f:
        f.write(f"`{result['command']}`\n\n{result['date']}, {result['cpu']}, {result['cores']} cores "
                f"(load average {result['load_average'][0]:.1f}), resolution {result['resolution']}, "
                f"{result['scene']['spp']} spp\n\n{table}\n")
    return table

if __name__ == "__main__":
    main()
