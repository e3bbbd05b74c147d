"""The explorer's live view against what it shows, and the size of a latent's decoded grid.

    python benchmarks/explorer_live.py --name 2026-12-18-explorer-live [-f]

1. Entries of each kind, made with the real CLI (``brdfz encode``) into one library
   (.cache/brdfz/explorer/live.brdfz): latents (``--no-refine``: the encoder's latent) of an analytic
   table, of an NBRDF MERL table (../shared/data/nbrdf, ``brdfz.corpus.nbrdf``) and of two RGL files;
   mainnet entries (``--mode mainnet --finetune-steps 200``) of an analytic table, of the NBRDF
   table and of an RGL file.
2. ``brdfz explore`` with the default page settings (256 x 256 live sphere, 32 median-cut lights of
   the default environment); each entry opened in headless Chromium (software WebGL2), its full
   frame (the 32 lights; the fine set is switched off, so that the decoder per pixel stays
   affordable) read back as a float target (linear radiance, before the tone map) and compared
   (PSNR, peak = the reference's maximum, over the sphere) with ``brdfz.edit.viewer.render_live``
   of the same scene: the entry itself at every pixel for every light (``exact``: a latent's
   decoder, as ``brdfz decode`` gives it; a mainnet entry's network), and the page's model in
   numpy (``model``: a latent's decoded grid, a mainNet read through the page's network grid).
3. The network grid's size: each mainnet entry through 32 x 16 x 8, 48 x 24 x 12 (the page's) and
   64 x 32 x 16 feature grids against per-pixel evaluation, 128 x 128, 32 lights (numpy only).
4. The decoded grid's size: latent entries (the four above and the 80 released MERL latents of the
   100-entry library of ``explorer_scale.py``) through decoded grids of several sizes against their
   decoder per pixel, 64 x 64, 32 lights, with the bytes each puts in the page per latent; and the
   hyperNet's mainNet on the network grid (what the page showed for latents before).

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

from explorer_scale import CACHE as SCALE_CACHE, RESULTS, build_library, cpu_model  # noqa: E402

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
DECODED_SWEEP = ((32, 16, 8), (48, 20, 8), (40, 20, 10), (48, 16, 10), (40, 16, 12), (32, 20, 12), (48, 20, 10),
                 (48, 24, 12))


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


def grid_bytes(grid) -> int:
    """Bytes a decoded grid puts in the page: float16 RGB, base64."""
    return 4 * (int(np.prod(grid)) * 3 * 2) // 3


def main():
    from brdfz.archive import read_archive
    from brdfz.bench.envmap import default_envmap
    from brdfz.bench.render import psnr
    from brdfz.edit.browser import ExplorerPage
    from brdfz.edit.space import space_for_entry
    from brdfz.edit.viewer import (
        DECODED_GRID, LIVE_GRID, LIVE_LIGHTS, LIVE_RESOLUTION, GridNet, entry_decoder, entry_net, entry_view, live_lights,
        render_live,
    )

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
        page.js("LIVE.fine = null")
        for e in arc.entries:
            page.select(e.name)
            st = page.state()
            assert st["drawn"]["lights"] == "environment" and st["drawn"]["resolution"] == LIVE_RESOLUTION
            img = page.linear()
            inside = img[..., 3] > 0
            got = img[..., :3].astype(np.float64)
            view = entry_view(e, arc)
            exact = render_live(entry_decoder(e, arc) if e.kind == "latent" else view, lights, st["rotation"],
                                LIVE_RESOLUTION)
            model = render_live(view if e.kind == "latent" else GridNet(view), lights, st["rotation"], LIVE_RESOLUTION)
            rows.append({"entry": e.name, "kind": e.kind, "shown_by": view.source,
                         "psnr_vs_exact_db": round(psnr(exact, got, inside), 2),
                         "psnr_vs_model_db": round(psnr(model, got, inside), 2),
                         "model_vs_exact_db": round(psnr(exact, model, inside), 2),
                         "lights": st["drawn"]["n_lights"], "frame_ms": st["drawn"]["ms"]})
            print(rows[-1], flush=True)
        errors = list(page.errors)
    sweep = []
    for e in arc.entries:
        if e.kind != "mainnet":
            continue
        net = entry_view(e, arc)
        ref = render_live(net, lights, None, SWEEP_RESOLUTION)
        inside = np.any(ref != 0, axis=-1)
        sweep.append({"entry": e.name, "psnr_db": {"x".join(map(str, g)): round(psnr(
            ref, render_live(GridNet(net, g), lights, None, SWEEP_RESOLUTION), inside), 2) for g in SWEEP}})
        print(sweep[-1], flush=True)
    lib100 = os.path.join(SCALE_CACHE, "lib100.brdfz")
    if not os.path.exists(lib100):
        build_library(lib100)
    big = read_archive(lib100)
    merl = [e for e in big.entries if e.kind == "latent"]
    cases = [(arc, e) for e in arc.entries if e.kind == "latent"] + [(big, e) for e in merl]
    choice = []
    for a, e in cases:
        t = time.perf_counter()
        ref = render_live(entry_decoder(e, a), lights, None, CHOICE_RESOLUTION)
        inside = np.any(ref != 0, axis=-1)
        space = space_for_entry(e, a)
        res = {"x".join(map(str, g)): round(psnr(ref, render_live(entry_view(e, a, space, g), lights, None,
                                                                  CHOICE_RESOLUTION), inside), 2)
               for g in DECODED_SWEEP}
        old = round(psnr(ref, render_live(GridNet(entry_net(e, a)), lights, None, CHOICE_RESOLUTION), inside), 2)
        choice.append({"entry": e.name, "library": os.path.relpath(lib if a is arc else lib100, REPO),
                       "psnr_vs_decoder_db": res, "hypernet_mainnet_on_the_network_grid_db": old,
                       "seconds": round(time.perf_counter() - t, 1)})
        print(choice[-1], flush=True)
    sizes = {"x".join(map(str, g)): {"nodes": int(np.prod(g)), "bytes_per_latent": grid_bytes(g),
                                     "min_db": min(c["psnr_vs_decoder_db"]["x".join(map(str, g))] for c in choice),
                                     "p10_db": round(float(np.percentile([c["psnr_vs_decoder_db"]["x".join(map(str, g))]
                                                                             for c in choice], 10)), 2),
                                     "median_db": float(np.median([c["psnr_vs_decoder_db"]["x".join(map(str, g))]
                                                                   for c in choice]))}
             for g in DECODED_SWEEP}
    res = {"name": args.name, "cpu": cpu_model(), "command": "python benchmarks/explorer_live.py " + " ".join(sys.argv[1:]),
           "library": os.path.relpath(lib, REPO), "page": {"resolution": LIVE_RESOLUTION, "lights": LIVE_LIGHTS,
                                                           "network_grid": list(LIVE_GRID),
                                                           "decoded_grid": list(DECODED_GRID)},
           "live_vs_python": rows, "console_errors": errors, "network_grid_sweep": sweep,
           "decoded_grid_sweep": choice, "decoded_grid_sizes": sizes,
           "page_bytes_per_entry": {"mainnet_float32_base64": 4 * (571 * 4) * 4 // 3,
                                    "decoded_grid_float16_base64": grid_bytes(DECODED_GRID)},
           "loadavg_before": [round(x, 2) for x in load0], "loadavg_after": [round(x, 2) for x in os.getloadavg()]}
    with open(out, "w") as f:
        json.dump(res, f, indent=1)
    L = [f"# The explorer's live view against what it shows ({args.name})", "",
         f"CPU: {res['cpu']}; load before/after {res['loadavg_before']} / {res['loadavg_after']}.", "",
         f"    {res['command']}", "",
         f"Live view ({LIVE_RESOLUTION} px, the full frame's {LIVE_LIGHTS} lights) against the entry per pixel "
         "(exact: a latent's decoder, a mainnet entry's network) and against the page's model in numpy, PSNR dB:", "",
         "| entry | kind | shown by | live vs exact | live vs model | model vs exact | ms |",
         "|---|---|---|---|---|---|---|"]
    L += [f"| {r['entry']} | {r['kind']} | {r['shown_by']} | {r['psnr_vs_exact_db']} | {r['psnr_vs_model_db']} | "
          f"{r['model_vs_exact_db']} | {r['frame_ms']:.0f} |" for r in rows]
    L += ["", f"Network grid against per-pixel evaluation, mainnet entries ({SWEEP_RESOLUTION} px, {LIVE_LIGHTS} "
          "lights), PSNR dB:", "",
          "| entry | " + " | ".join(sweep[0]["psnr_db"]) + " |", "|---|" + "---|" * len(SWEEP)]
    L += [f"| {r['entry']} | " + " | ".join(str(v) for v in r["psnr_db"].values()) + " |" for r in sweep]
    keys = list(choice[0]["psnr_vs_decoder_db"])
    L += ["", f"Decoded grids against the decoder per pixel, latent entries ({CHOICE_RESOLUTION} px, {LIVE_LIGHTS} "
          "lights), PSNR dB; the last column is the hyperNet's mainNet on the network grid (what the page "
          "showed for latents before):", "",
          "| entry | " + " | ".join(keys) + " | hyperNet mainNet |", "|---|" + "---|" * (len(keys) + 1)]
    L += [f"| {c['entry']} | " + " | ".join(str(c["psnr_vs_decoder_db"][k]) for k in keys)
          + f" | {c['hypernet_mainnet_on_the_network_grid_db']} |" for c in choice]
    L += ["| **min** | " + " | ".join(f"**{sizes[k]['min_db']}**" for k in keys) + " | "
          + f"{min(c['hypernet_mainnet_on_the_network_grid_db'] for c in choice)} |",
          "| 10th percentile | " + " | ".join(f"{sizes[k]['p10_db']:.2f}" for k in keys) + " | "
          + f"{float(np.percentile([c['hypernet_mainnet_on_the_network_grid_db'] for c in choice], 10)):.2f} |",
          "| median | " + " | ".join(f"{sizes[k]['median_db']:.2f}" for k in keys) + " | "
          + f"{float(np.median([c['hypernet_mainnet_on_the_network_grid_db'] for c in choice])):.2f} |",
          "| KB per latent (base64 float16) | " + " | ".join(f"{sizes[k]['bytes_per_latent'] / 1e3:.1f}" for k in keys)
          + " | 12.2 |"]
    with open(os.path.join(RESULTS, args.name + ".md"), "w") as f:
        f.write("\n".join(L) + "\n")
    print("\n".join(L))


if __name__ == "__main__":
    main()
