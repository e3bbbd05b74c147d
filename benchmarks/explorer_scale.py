"""The explorer at 100 entries: ``brdfz explore`` time, page size, first live frame in headless Chromium.

    python benchmarks/explorer_scale.py --name 2026-12-18-explorer-scale [--screenshot docs/explorer.png]

1. A 100-entry library (written to .cache/brdfz/explorer/lib100.brdfz): the released latents of the
   first 80 MERL materials of npbrdf_reference.npz (that model's own latents, as latent entries of
   the default model, which is the released one), and 20 mainnet entries: the hyperNet's mainNet for
   the latents of the next 20 MERL materials, stored as float16 (what ``brdfz encode --mode mainnet
   --finetune-steps 0`` stores; a mainnet entry's size and cost do not depend on its fine-tuning).
2. ``brdfz explore LIB -o SITE -f --json`` with the default settings, a fresh process with
   BRDFZ_THREADS=2: wall time, CPU time (user + system of the process) and the load average
   before and after (other people's jobs share this machine's 2 cores).
3. The site's size (every file) and index.html's.
4. The page in headless Chromium (software WebGL2: SwiftShader, ``brdfz.edit.browser``): the page
   opens on the first entry; the first live frame (the quick frame: half the pixels per side, the
   coarser median cut) and the first full frame, in ms since navigation started and since the
   page's script started (the first frame in 5 fresh browsers, with the part the browser's WebGL
   context start-up took); then 5 more entries opened one after the other (each: the network's
   grid evaluated on the GPU, a quick and a full frame), with each frame's time.

Writes benchmarks/results/NAME.json and NAME.md.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import subprocess
import sys
import time

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, REPO)

CACHE = os.path.join(REPO, ".cache", "brdfz", "explorer")
RESULTS = os.path.join(REPO, "benchmarks", "results")
N_LATENT, N_MAINNET = 80, 20
OPENED = 5
FIRST_FRAME_RUNS = 5  # the first frame in fresh browsers: its time varies with the browser's start-up


def cpu_model() -> str:
    try:
        out = subprocess.run(["lscpu"], capture_output=True, text=True, check=True).stdout
        return next(line.split(":", 1)[1].strip() for line in out.splitlines() if line.startswith("Model name"))
    except (OSError, subprocess.CalledProcessError, StopIteration):
        return platform.processor() or "unknown"


def build_library(path: str) -> dict:
    from brdfz.archive import Archive, LatentEntry, MainnetEntry, write_archive
    from brdfz.corpus.reference import ReferenceModel, is_epfl
    from brdfz.runtime.mainnet import hypernet_layers
    from brdfz.runtime.model import NPRuntime

    rt = NPRuntime()
    ref = ReferenceModel()
    names = [n for n in ref.names if not is_epfl(n)][:N_LATENT + N_MAINNET]
    meta = {"source_format": "merl", "description": "latent released with the model (npbrdf_reference.npz)"}
    ents = [LatentEntry(n, ref.latent(n), rt.sha256, rt.name, meta) for n in names[:N_LATENT]]
    ents += [MainnetEntry(f"{n}-mainnet", hypernet_layers(rt, ref.latent(n)), "float16",
                          {"description": "the hyperNet's mainNet of the released latent"})
             for n in names[N_LATENT:]]
    os.makedirs(os.path.dirname(path), exist_ok=True)
    write_archive(Archive(ents), path, force=True)
    return {"path": os.path.relpath(path, REPO), "latent_entries": N_LATENT, "mainnet_entries": N_MAINNET,
            "bytes": os.path.getsize(path)}


def explore_run(lib: str, site: str) -> dict:
    load0 = os.getloadavg()
    env = dict(os.environ, BRDFZ_THREADS="2")
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    out = subprocess.run([sys.executable, "-m", "brdfz.cli.main", "explore", lib, "-o", site, "-f", "--json"],
                         capture_output=True, text=True, env=env, cwd=REPO)
    wall = time.perf_counter() - t0
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    if out.returncode:
        raise SystemExit(f"brdfz explore failed: {out.stderr.strip()}")
    doc = json.loads(out.stdout)
    size = sum(os.path.getsize(os.path.join(d, f)) for d, _, fs in os.walk(site) for f in fs)
    return {"command": f"BRDFZ_THREADS=2 brdfz explore {os.path.relpath(lib, REPO)} -o {os.path.relpath(site, REPO)} -f",
            "wall_s": round(wall, 1), "reported_s": doc["seconds"],
            "cpu_s": round((r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime), 1),
            "entries": doc["entries"], "blends": doc["interpolations"], "site_bytes": size,
            "index_html_bytes": os.path.getsize(os.path.join(site, "index.html")),
            "loadavg_before": [round(x, 2) for x in load0], "loadavg_after": [round(x, 2) for x in os.getloadavg()]}


def first_frame(page) -> dict:
    """When the page's first live frame came, and how much of that was the browser's WebGL start-up
    (``getContext``: a cold SwiftShader start takes from 0.06 to over 1 s here, whatever the page)."""
    r = page.js("({nav: performance.getEntriesByType('navigation')[0].startTime, script: brdfzLive.scriptStartMs,"
                " first: brdfzLive.firstFrameMs, context: brdfzLive.marks.context, init: brdfzLive.marks.init})")
    return {"first_frame_ms_since_script_start": round(r["first"] - r["script"], 1),
            "webgl_context_ms": round(r["context"] - r["script"], 1),
            "after_context_ms": round(r["first"] - r["context"], 1),
            "script_start_ms_since_navigation": round(r["script"] - r["nav"], 1)}


def browser_run(site: str, screenshot: str | None) -> dict:
    from brdfz.edit.browser import ExplorerPage, unavailable

    why = unavailable()
    if why:
        return {"skipped": why}
    load0 = os.getloadavg()
    starts = []
    for _ in range(FIRST_FRAME_RUNS - 1):  # a fresh browser each time: the first frame only
        with ExplorerPage(site) as page:
            starts.append(first_frame(page))
    t0 = time.perf_counter()
    with ExplorerPage(site) as page:
        opened_s = time.perf_counter() - t0
        st = page.state()
        first = page.js("({script: brdfzLive.scriptStartMs, first: brdfzLive.firstFrameMs, log: brdfzLive.log.slice(),"
                        " marks: brdfzLive.marks,"
                        " renderer: brdfzLive.gl.getParameter(brdfzLive.gl.RENDERER)})")
        starts.append(first_frame(page))
        settled_at = page.js("performance.now()")
        names = page.js("E.map(e => e.name)")
        picks = [names[k] for k in range(10, len(names), max(1, len(names) // OPENED))][:OPENED]
        opened = []
        for name in picks:
            n0 = len(page.js("brdfzLive.log"))
            t = time.perf_counter()
            page.select(name)
            opened.append({"entry": name, "wall_ms": round(1000 * (time.perf_counter() - t)),
                           "frames": page.js(f"brdfzLive.log.slice({n0})")})
        if screenshot:
            page.select(names[0])
            page.page.screenshot(path=screenshot)
        errors = list(page.errors)
    since_script = sorted(r["first_frame_ms_since_script_start"] for r in starts)
    def median(kind):
        v = sorted(f["ms"] for o in opened for f in o["frames"] if f["lights"] == kind)
        return v[len(v) // 2] if v else None
    return {"renderer": first["renderer"], "error": st["error"], "console_errors": errors,
            "page_open_to_first_full_frame_s": round(opened_s, 2),
            "first_frame_ms_since_navigation": round(first["first"], 1),
            "script_start_ms_since_navigation": round(first["script"], 1),
            "first_frame_ms_since_script_start": round(first["first"] - first["script"], 1),
            "first_frame_runs": starts,
            "first_frame_ms_since_script_start_median": since_script[len(since_script) // 2],
            "first_frames": first["log"], "page_marks_ms_since_navigation": {k: round(v, 1) for k, v in first["marks"].items()}, "first_full_frame_ms_since_navigation": round(settled_at, 1),
            "opened": opened, "quick_frame_ms_median": median("quick"), "full_frame_ms_median": median("environment"),
            "fine_frames_ms_median": median("fine"),
            "resolution": st["drawn"]["resolution"], "loadavg_before": [round(x, 2) for x in load0],
            "loadavg_after": [round(x, 2) for x in os.getloadavg()],
            "screenshot": os.path.relpath(screenshot, REPO) if screenshot else None}


def markdown(res: dict) -> str:
    e, b = res["explore"], res["browser"]
    L = [f"# brdfz explore at 100 entries ({res['name']})", "",
         f"CPU: {res['cpu']}; `uptime` load before/after explore {e['loadavg_before']} / {e['loadavg_after']}.", "",
         f"    {res['command']}", "",
         f"- library: {res['library']['latent_entries']} latent + {res['library']['mainnet_entries']} mainnet entries",
         f"- `{e['command']}`: {e['wall_s']} s wall, {e['cpu_s']} s CPU, {e['blends']} blends",
         f"- site: {e['site_bytes'] / 1e6:.2f} MB in all, index.html {e['index_html_bytes'] / 1e6:.2f} MB"]
    if "skipped" in b:
        L.append(f"- browser: skipped ({b['skipped']})")
    else:
        L += [f"- browser ({b['renderer']}), load before/after {b['loadavg_before']} / {b['loadavg_after']}:",
              f"  - first live frame {b['first_frame_ms_since_navigation']} ms after navigation "
              f"({b['first_frame_ms_since_script_start']} ms after the page's script started); "
              f"frames: {b['first_frames']}",
              f"  - first live frame after the page's script started, {len(b['first_frame_runs'])} fresh browsers: "
              f"median {b['first_frame_ms_since_script_start_median']} ms; each (ms, of which the WebGL context "
              "start-up): " + ", ".join(f"{r['first_frame_ms_since_script_start']} ({r['webgl_context_ms']})"
                                       for r in b["first_frame_runs"]),
              f"  - {len(b['opened'])} more entries opened: quick frame median {b['quick_frame_ms_median']} ms, "
              f"full frame ({b['resolution']} px, the full light set) median {b['full_frame_ms_median']} ms, "
              f"the fine set's batches in all median {b['fine_frames_ms_median']} ms",
              f"  - console errors: {len(b['console_errors'])}"]
    return "\n".join(L) + "\n"


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--name", required=True)
    ap.add_argument("--screenshot", default=None, help="write a screenshot of the page here (docs/explorer.png)")
    ap.add_argument("-f", "--force", action="store_true")
    ap.add_argument("--browser-only", action="store_true",
                    help="keep NAME.json's library and explore results and the site; measure the page again")
    args = ap.parse_args()
    out = os.path.join(RESULTS, args.name + ".json")
    if os.path.exists(out) and not args.force:
        raise SystemExit(f"{out} exists (use -f)")
    if args.browser_only:
        with open(out) as f:
            res = json.load(f)
        site = os.path.join(CACHE, "site100")
        from brdfz.edit.explore import page_html
        import re
        with open(os.path.join(site, "index.html"), encoding="utf-8") as f:
            html = f.read()
        data = json.loads(re.search(r'<script id="data" type="application/json">(.*?)</script>', html, re.S).group(1))
        with open(os.path.join(site, "index.html"), "w", encoding="utf-8") as f:
            f.write(page_html(data))  # the current page code around the same data
        res["command"] = "python benchmarks/explorer_scale.py " + " ".join(sys.argv[1:])
        res["browser"] = browser_run(site, args.screenshot)
        with open(out, "w") as f:
            json.dump(res, f, indent=1)
        with open(os.path.join(RESULTS, args.name + ".md"), "w") as f:
            f.write(markdown(res))
        print(markdown(res))
        return
    lib = os.path.join(CACHE, "lib100.brdfz")
    site = os.path.join(CACHE, "site100")
    res = {"name": args.name, "cpu": cpu_model(), "command": "python benchmarks/explorer_scale.py " + " ".join(sys.argv[1:]),
           "library": build_library(lib)}
    res["explore"] = explore_run(lib, site)
    print(json.dumps(res["explore"]), flush=True)
    res["browser"] = browser_run(site, args.screenshot)
    os.makedirs(RESULTS, exist_ok=True)
    with open(out, "w") as f:
        json.dump(res, f, indent=1)
    with open(os.path.join(RESULTS, args.name + ".md"), "w") as f:
        f.write(markdown(res))
    print(markdown(res))


if __name__ == "__main__":
    main()
