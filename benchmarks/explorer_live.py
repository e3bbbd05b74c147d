"""The explorer's live view against the Python render of the same scene, and what latents are shown by.

    python benchmarks/explorer_live.py --name 2026-12-18-explorer-live [-f]

1. Entries of each kind, made with the real CLI (``brdfz encode``) into one library
   (.cache/brdfz/explorer/live.brdfz): latents (``--no-refine``: the encoder's latent) of an analytic
   table, of an NBRDF MERL table (../shared/data/nbrdf, ``brdfz.corpus.nbrdf``) and of two RGL files;
   mainnet entries (``--mode mainnet --finetune-steps 200``) of an analytic table, of the NBRDF
   table and of an RGL file.
2. ``brdfz explore`` with the default page settings (256 x 256 live sphere, 32 median-cut lights of
   the default environment); each entry opened in headless Chromium (software WebGL2), its float
   target read back (linear radiance, before the tone map) and compared (PSNR, peak = the
   reference's maximum, over the sphere) with ``brdfz.edit.viewer.render_live`` of the same scene:
   the entry's network evaluated at every pixel for every light in numpy (``exact``), and the same
   network read through the page's feature grid (``grid``: what the page computes, in float64).
3. The grid's size: each entry's network through 32 x 16 x 8, 48 x 24 x 12 (the page's) and
   64 x 32 x 16 feature grids against per-pixel evaluation, 128 x 128, 32 lights (numpy only).
4. Latent entries only, which representation looks closer to the entry's own decoder (the render of
   its decoded values, as ``brdfz decode`` gives them) in the same scene at 64 x 64: the hyperNet's
   mainNet (what the page shows; exact and through the grid) against the decoder's own values on
   the same 48 x 24 x 12 feature grid (the "decoded table as a reduced texture" alternative), with
   the bytes each would put in the page per entry.

Writes benchmarks/results/NAME.json and NAME.md.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

import numpy as np

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, REPO)
sys.path.insert(0, os.path.join(REPO, "benchmarks"))

from explorer_scale import RESULTS, cpu_model  # noqa: E402

CACHE = os.path.join(REPO, ".cache", "brdfz", "explorer")
RGL = os.path.join(REPO, "..", "shared", "data", "rgl")
ANALYTIC = "ggx-gold"
NBRDF = "specular-blue-phenolic"
RGL_LATENT = ("cardboard_rgb", "satin_purple_rgb")
RGL_MAINNET = "vch_golden_yellow_rgb"
FINETUNE = "200"
CHOICE_RESOLUTION = 64
SWEEP_RESOLUTION = 128
SWEEP = ((32, 16, 8), (48, 24, 12), (64, 32, 16))


def brdfz(*args):
    r = subprocess.run([sys.executable, "-m", "brdfz.cli.main", *map(str, args)], capture_output=True, text=True,
                       cwd=REPO)
    if r.returncode:
        raise SystemExit(f"brdfz {' '.join(map(str, args))}: {r.stderr.strip()}")
    return r.stdout


def make_library(folder: str) -> str:
    from brdfz.archive import Archive, read_archive, write_archive
    from brdfz.corpus.analytic import materialize_analytic
    from brdfz.corpus.nbrdf import materialize_nbrdf

    os.makedirs(folder, exist_ok=True)
    materialize_analytic(folder, names=[ANALYTIC])
    materialize_nbrdf(folder, names=[NBRDF])
    jobs = [(f"{ANALYTIC}.binary", "analytic-latent", []), (f"{NBRDF}.binary", "nbrdf-latent", [])]
    jobs += [(os.path.join(RGL, f"{n}.bsdf"), f"{n}-latent", []) for n in RGL_LATENT]
    mn = ["--mode", "mainnet", "--finetune-steps", FINETUNE]
    jobs += [(f"{ANALYTIC}.binary", "analytic-mainnet", mn), (f"{NBRDF}.binary", "nbrdf-mainnet", mn),
             (os.path.join(RGL, f"{RGL_MAINNET}.bsdf"), f"{RGL_MAINNET}-mainnet", mn)]
    entries = []
    for src, name, extra in jobs:
        src = src if os.path.isabs(src) else os.path.join(folder, src)
        out = os.path.join(folder, name + ".brdfz")
        if not os.path.exists(out):
            brdfz("encode", src, "-o", out, "--name", name, "-q", *(extra or ["--no-refine"]))
        entries.append(read_archive(out).entries[0])
    lib = os.path.join(folder, "live.brdfz")
    write_archive(Archive(entries), lib, force=True)
    return lib


class DecoderNet:
    """The latent entry as ``brdfz decode`` gives it: its model's decoder at every (wi, wo)."""

    def __init__(self, entry, archive):
        from brdfz.edit.space import entry_decoding, space_for_entry

        self.space = space_for_entry(entry, archive)
        self.z = entry.z
        self.correction, self.mean_cos = entry_decoding(entry)

    def fr(self, wi, wo):
        from brdfz.geometry import dirs_to_rusinkiewicz

        th, td, pd = dirs_to_rusinkiewicz(np.asarray(wi).reshape(-1, 3), np.asarray(wo).reshape(-1, 3))
        return self.space.fr(self.z, th, td, pd, self.mean_cos, self.correction)


def decoded_grid(entry, archive, net, grid):
    """GridNet whose table is the decoder's mapped output (not the hyperNet's) at the grid's nodes."""
    from brdfz.edit.viewer import GridNet

    g = GridNet(net, grid)
    dec = DecoderNet(entry, archive)
    nu, nv, nw = g.grid
    u, v, w = np.meshgrid(np.arange(nu) / (nu - 1), np.arange(nv) / (nv - 1), np.arange(nw) / nw, indexing="ij")
    th, td, pd = (np.pi / 2) * u.ravel() ** 2, (np.pi / 2) * v.ravel(), np.pi * w.ravel()
    y = np.empty((th.size, 3))
    for s in range(0, th.size, 8192):
        y[s:s + 8192] = dec.space._mapped(np.asarray(entry.z, np.float32), th[s:s + 8192], td[s:s + 8192],
                                          pd[s:s + 8192])
    g.table = y.reshape(nu, nv, nw, 3)
    return g


def main():
    from brdfz.archive import read_archive
    from brdfz.bench.envmap import default_envmap
    from brdfz.bench.render import psnr
    from brdfz.edit.browser import ExplorerPage
    from brdfz.edit.viewer import FINE_FACTOR, LIVE_GRID, LIVE_LIGHTS, LIVE_RESOLUTION, GridNet, entry_net, live_lights, render_live

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--name", required=True)
    ap.add_argument("-f", "--force", action="store_true")
    args = ap.parse_args()
    out = os.path.join(RESULTS, args.name + ".json")
    if os.path.exists(out) and not args.force:
        raise SystemExit(f"{out} exists (use -f)")
    lib = make_library(os.path.join(CACHE, "live"))
    site = os.path.join(CACHE, "site-live")
    brdfz("explore", lib, "-o", site, "-f", "-q")
    arc = read_archive(lib)
    lights = live_lights(default_envmap(), LIVE_LIGHTS)
    rows = []
    load0 = os.getloadavg()
    with ExplorerPage(site) as page:
        for e in arc.entries:
            page.select(e.name)
            st = page.state()
            img = page.linear()
            inside = img[..., 3] > 0
            net = entry_net(e, arc)
            got = img[..., :3].astype(np.float64)
            shown = live_lights(default_envmap(), LIVE_LIGHTS * (FINE_FACTOR if st["drawn"]["lights"] == "fine" else 1))
            exact = render_live(net, shown, st["rotation"], LIVE_RESOLUTION)
            grid = render_live(GridNet(net), shown, st["rotation"], LIVE_RESOLUTION)
            rows.append({"entry": e.name, "kind": e.kind, "shown_by": net.source,
                         "psnr_vs_exact_db": round(psnr(exact, got, inside), 2),
                         "psnr_vs_grid_db": round(psnr(grid, got, inside), 2),
                         "grid_vs_exact_db": round(psnr(exact, grid, inside), 2),
                         "lights": st["drawn"]["n_lights"], "frame_ms": st["drawn"]["ms"]})
            print(rows[-1], flush=True)
        errors = list(page.errors)
    sweep = []
    for e in arc.entries:
        net = entry_net(e, arc)
        ref = render_live(net, lights, None, SWEEP_RESOLUTION)
        inside = np.any(ref != 0, axis=-1)
        sweep.append({"entry": e.name, "psnr_db": {"x".join(map(str, g)): round(psnr(
            ref, render_live(GridNet(net, g), lights, None, SWEEP_RESOLUTION), inside), 2) for g in SWEEP}})
        print(sweep[-1], flush=True)
    choice = []
    for e in arc.entries:
        if e.kind != "latent":
            continue
        t = time.perf_counter()
        net = entry_net(e, arc)
        ref = render_live(DecoderNet(e, arc), lights, None, CHOICE_RESOLUTION)
        inside = np.any(ref != 0, axis=-1)
        cand = {"hypernet_mainnet_exact": net, "hypernet_mainnet_grid (the page)": GridNet(net),
                "decoded_grid_48x24x12": decoded_grid(e, arc, net, LIVE_GRID)}
        res = {k: round(psnr(ref, render_live(c, lights, None, CHOICE_RESOLUTION), inside), 2) for k, c in cand.items()}
        choice.append({"entry": e.name, "psnr_vs_decoder_db": res, "seconds": round(time.perf_counter() - t, 1)})
        print(choice[-1], flush=True)
    nu, nv, nw = LIVE_GRID
    res = {"name": args.name, "cpu": cpu_model(), "command": "python benchmarks/explorer_live.py " + " ".join(sys.argv[1:]),
           "library": os.path.relpath(lib, REPO), "page": {"resolution": LIVE_RESOLUTION, "lights": LIVE_LIGHTS,
                                                           "grid": list(LIVE_GRID)},
           "live_vs_python": rows, "console_errors": errors, "grid_sweep": sweep, "latent_representation": choice,
           "page_bytes_per_entry": {"mainnet_float32_base64": 4 * (571 * 4) * 4 // 3,
                                    "decoded_grid_float16_base64": nu * nv * nw * 3 * 2 * 4 // 3},
           "loadavg_before": [round(x, 2) for x in load0], "loadavg_after": [round(x, 2) for x in os.getloadavg()]}
    with open(out, "w") as f:
        json.dump(res, f, indent=1)
    L = [f"# The explorer's live view against Python ({args.name})", "",
         f"CPU: {res['cpu']}; load before/after {res['loadavg_before']} / {res['loadavg_after']}.", "",
         f"    {res['command']}", "",
         "| entry | kind | shown by | lights | live vs exact (dB) | live vs grid (dB) | grid vs exact (dB) | ms |",
         "|---|---|---|---|---|---|---|---|"]
    L += [f"| {r['entry']} | {r['kind']} | {r['shown_by']} | {r['lights']} | {r['psnr_vs_exact_db']} | {r['psnr_vs_grid_db']} | "
          f"{r['grid_vs_exact_db']} | {r['frame_ms']:.0f} |" for r in rows]
    L += ["", f"Feature grid against per-pixel evaluation ({SWEEP_RESOLUTION} px, {LIVE_LIGHTS} lights), PSNR dB:", "",
          "| entry | " + " | ".join(sweep[0]["psnr_db"]) + " |", "|---|" + "---|" * len(SWEEP)]
    L += [f"| {r['entry']} | " + " | ".join(str(v) for v in r["psnr_db"].values()) + " |" for r in sweep]
    L += ["", f"Latent entries against their decoder ({CHOICE_RESOLUTION} px, same lights), PSNR dB:", "",
          "| entry | " + " | ".join(choice[0]["psnr_vs_decoder_db"]) + " |", "|---|" + "---|" * len(choice[0]["psnr_vs_decoder_db"])]
    L += [f"| {c['entry']} | " + " | ".join(str(v) for v in c["psnr_vs_decoder_db"].values()) + " |" for c in choice]
    with open(os.path.join(RESULTS, args.name + ".md"), "w") as f:
        f.write("\n".join(L) + "\n")
    print("\n".join(L))


if __name__ == "__main__":
    main()
