"""The benchmark loop: materials x methods, each decoded table rendered under every envmap."""

from __future__ import annotations

import datetime
import os
import platform
import sys
from dataclasses import dataclass

import numpy as np

from ..brdf import MerlTable
from ..errors import BrdfzError, FormatError
from .curves import curve_data, mean_psnr
from .envmap import Envmap
from .material import BenchOptions, MethodState, bench_material, build_scenes
from .methods import BenchContext, MethodUnavailable, build_method, expand_method_names, family_of

INPUT_EXTENSIONS = (".binary", ".bsdf")


@dataclass
class Material:
    name: str
    source: str  # "analytic" | "merl" | "rgl"
    path: str | None = None
    split: str = "user"  # held-out | train | rgl | analytic | user

    @property
    def epfl(self) -> bool:
        return self.source == "rgl" or self.name.endswith("_rgb")

    def load(self) -> MerlTable:
        if self.source == "analytic":
            from ..corpus.analytic import analytic_table

            table = analytic_table(self.name)
        elif self.source == "rgl":
            from ..formats.rgl import RglBsdf

            table = RglBsdf.from_file(self.path).to_merl_table()
        else:
            from ..formats.merl import read_merl

            table = read_merl(self.path)
        table.name = self.name
        table.meta["source"] = self.source
        table.meta["epfl"] = self.epfl
        if self.path:
            table.meta["path"] = self.path  # methods that encode from native samples (RGL) read it
        return table


_REF_NAMES: list | None = None


def _reference_names() -> list[str]:
    """Names of the reference materials (empty when the released model is not around)."""
    global _REF_NAMES
    if _REF_NAMES is None:
        from ..corpus.reference import find_reference

        _REF_NAMES = []
        path = find_reference()
        if path:
            try:
                with np.load(path) as z:
                    _REF_NAMES = [str(n) for n in z["names"]]
            except Exception:
                _REF_NAMES = []
    return _REF_NAMES


def split_of(name: str, source: str) -> str:
    """held-out | train | rgl (a real .bsdf) | analytic | user (a name that is no reference material)."""
    from ..corpus.split import HELD_OUT, RGL_MEASURED

    if source == "analytic":
        return "analytic"
    if name in HELD_OUT:
        return "held-out"
    if source == "rgl":
        return "rgl"
    if name in RGL_MEASURED or name in _reference_names():
        return "train"
    return "user"


def collect_materials(inputs, analytic_names=None, log=None, verbose: int = 0) -> list[Material]:
    """FILES or DIRS -> materials (dirs: their .binary/.bsdf files, sorted; others ignored).

    With no inputs: the embedded analytic corpus (all of it, or ``analytic_names``).
    """
    from ..corpus.analytic import ANALYTIC_MATERIALS

    log = log or (lambda msg: None)
    mats: list[Material] = []
    if not inputs:
        names = list(analytic_names or ANALYTIC_MATERIALS)
        unknown = [n for n in names if n not in ANALYTIC_MATERIALS]
        if unknown:
            raise BrdfzError(f"unknown analytic material(s): {', '.join(unknown)} "
                             f"(known: {', '.join(ANALYTIC_MATERIALS)})")
        return [Material(n, "analytic", None, "analytic") for n in names]
    if analytic_names:
        raise BrdfzError("--analytic selects embedded materials; it cannot be combined with FILES")
    files = []
    for p in inputs:
        if os.path.isdir(p):
            found = []
            for f in sorted(os.listdir(p)):
                fp = os.path.join(p, f)
                if os.path.isfile(fp) and f.lower().endswith(INPUT_EXTENSIONS):
                    found.append(fp)
                elif verbose:
                    log(f"ignoring {fp} (not a .binary or .bsdf file)")
            if not found:
                raise BrdfzError("folder holds no .binary or .bsdf file", p)
            files += found
        elif os.path.isfile(p):
            files.append(p)
        else:
            raise FormatError("no such file or folder", p)
    seen: dict[str, int] = {}
    for fp in files:
        name = os.path.splitext(os.path.basename(fp))[0]
        source = "rgl" if _is_rgl(fp) else "merl"
        if name in seen:
            seen[name] += 1
            name = f"{name}-{seen[name]}"
        else:
            seen[name] = 1
        mats.append(Material(name, source, fp, split_of(name, source)))
    return mats


def _is_rgl(path: str) -> bool:
    try:
        with open(path, "rb") as f:
            head = f.read(12)
    except OSError as e:
        raise FormatError(f"cannot read: {e.strerror}", path) from None
    return head.startswith(b"tensor_file\0")


def machine_info() -> dict:
    cpu = platform.processor() or ""
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return {"platform": platform.platform(), "cpu": cpu, "cpu_count": os.cpu_count(),
            "python": platform.python_version(), "numpy": np.__version__}


def run_bench(materials: list[Material], envmaps: list[Envmap], method_spec, ctx: BenchContext,
              options: BenchOptions | None = None, progress=None, command: str | None = None, jobs: int = 1,
              on_material=None) -> dict:
    """Run every method on every material; returns the report dict (JSON-ready, see ``report``).

    ``jobs`` > 1: the materials are benched in that many worker processes (``brdfz.batch.bench_job``),
    each with its own methods and scenes built from the same settings; the report is the same as
    with one job but for its timings. A material that cannot be loaded stops the run, with either.
    ``on_material()`` is called as each material is done (a progress bar).
    """
    from ..batch.workers import run_tasks

    options = options or BenchOptions()
    progress = progress or (lambda msg: None)
    names = expand_method_names(method_spec, ctx)
    ctx.materials = tuple(m.name for m in materials)
    notes: list[str] = []
    from .methods import load_methods

    notes += load_methods()
    states = []
    for n in names:
        st = MethodState(n)
        try:
            st.method = build_method(n, ctx)
        except MethodUnavailable as e:
            st.skipped = e.message
            progress(f"skipping {n}: {e.message}")
        states.append(st)
    progress(f"lighting: {len(envmaps)} environment(s), {options.n_lights} lights, "
             f"{options.resolution}x{options.resolution} sphere")
    if options.renderer == "mitsuba":
        from ..mitsuba.bench import PSEUDO_METHODS
    scenes = build_scenes(envmaps, options, progress)
    tasks = list(enumerate(materials))
    if jobs > 1:
        from ..batch.bench_job import BenchSpec, bench_job, start_worker

        for st in states:
            if st.method is not None:
                st.method.share()  # shared state built once here, read by every worker
        spec = BenchSpec([st.name for st in states if st.method is not None], ctx.pca_k, ctx.reference_path,
                         ctx.materials, ctx.verbose, {k: v for k, v in ctx.options.items() if not k.startswith("_")},
                         envmaps, options, len(materials))
        outcomes = run_tasks(bench_job, tasks, jobs, start_worker, (spec,))
    else:
        def here(task):
            i, mat = task
            return bench_material(mat, i, len(materials), states, scenes, options, progress)

        outcomes = run_tasks(here, tasks, 1)
    results = []
    waiting: dict = {}
    gone: dict = {}  # method -> the material index it became unavailable at
    following = 0
    for outcome in outcomes:
        waiting[outcome.index] = outcome
        if outcome.ok:
            for line in outcome.value.lines:
                progress(line)
        if on_material is not None:
            on_material()
        while following in waiting:  # in the materials' order, whatever order they finish in
            done = waiting.pop(following)
            if not done.ok:
                raise BrdfzError(done.error)
            run = done.value
            results += [r for r in run.rows if r["method"] not in gone]
            notes += [n for name, n in run.notes if name not in gone]
            for name, reason in run.unavailable.items():
                gone.setdefault(name, following)
                for st in states:
                    if st.name == name and st.skipped is None:
                        st.skipped, st.method = reason, None
            following += 1
    for st in states:
        if st.method is not None:
            for n in st.method.notes():
                if n not in notes:
                    notes.append(n)
    report = {
        "brdfz_bench": 1,
        "date": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
        "machine": machine_info(),
        "command": command or " ".join(["brdfz"] + sys.argv[1:]),
        "protocol": {
            "renderer": _renderer_text(options, scenes),
            "resolution": options.resolution, "lights_requested": options.n_lights,
            "camera": ("perspective from 4 units, fov 30 deg" if options.renderer == "mitsuba" else "orthographic")
                      + ", from azimuth 180 deg (world -X) towards +X; image up +Z, right -Y",
            "envmap_orientation": "equirectangular, row 0 = zenith (+Z), column 0 = azimuth 0 (+X), "
                                  "azimuth increasing with the column (a quarter in = +Y)",
            "psnr": "linear HDR, sphere pixels, 3 channels, peak = max of the reference image",
            "table_error": "RMSE of log(1 + f_r cos theta_i) over the reference's valid entries",
            "lookup": "MERL floor lookup (merl_index) of the decoded table, entries missing in the reference = 0",
            "envmaps": [{"name": sc.envmap.name, "source": sc.envmap.source, "sha256_16": sc.envmap.digest(),
                         "lights": len(sc.lights), "terms": sc.n_terms} for sc in scenes],
        },
        "methods": [{"name": st.name, "family": family_of(st.name),
                     "description": getattr(st.method, "description", ""),
                     "shared_bytes": int(getattr(st.method, "shared_bytes", 0))}
                    for st in states if st.method is not None],
        "skipped": [{"name": st.name, "reason": st.skipped} for st in states if st.skipped],
        "materials": [{"name": m.name, "source": m.source, "split": m.split, "path": m.path} for m in materials],
        "results": results,
        "summary": summarize(results, (list(PSEUDO_METHODS) if options.renderer == "mitsuba" else [])
                             + [st.name for st in states if st.skipped is None or
                                any(r["method"] == st.name for r in results)],
                             [sc.envmap.name for sc in scenes]),
        "summary_by_split": _by_split(materials, results, states, scenes),
        "notes": notes,
    }
    report["curves"] = curve_data(report)
    return report


def _renderer_text(options, scenes) -> str:
    if options.renderer != "mitsuba":
        return "project (median-cut lights, MERL floor lookup)"
    from ..mitsuba.bench import SEEDS

    return (f"mitsuba {scenes[0].variant if scenes else ''} (path, max_depth 2, {SEEDS} seeds x {options.spp} spp; "
            f"brdfz entries through the brdfz plugin; see brdfz/mitsuba/bench.py)")


def _by_split(materials, results, states, scenes) -> dict:
    """Means per split (held-out / train / rgl / ...) when the run mixes several."""
    splits = {}
    for m in materials:
        splits.setdefault(m.split, set()).add(m.name)
    if len(splits) < 2:
        return {}
    names = [st.name for st in states]
    envs = [sc.envmap.name for sc in scenes]
    return {sp: summarize([r for r in results if r["material"] in mats], names, envs)
            for sp, mats in splits.items()}


def summarize(results: list[dict], method_names: list[str], env_names: list[str]) -> list[dict]:
    out = []
    for name in method_names:
        rows = [r for r in results if r["method"] == name and "error" not in r]
        if not rows:
            continue
        ps = mean_psnr(rows, env_names)
        all_vals = [v for v in ps.values()]
        out.append({
            "method": name, "n": len(rows),
            "bytes": int(round(np.mean([r["bytes"] for r in rows]))),
            "shared_bytes": int(max(r["shared_bytes"] for r in rows)),
            "psnr": ps,
            "psnr_mean": None if any(v is None for v in all_vals) else round(float(np.mean(all_vals)), 4),
            "table_rmse": round(float(np.mean([r["table_rmse"] for r in rows])), 6),
            "encode_s": round(float(np.mean([r["encode_s"] for r in rows])), 4),
            "decode_s": round(float(np.mean([r["decode_s"] for r in rows])), 4),
        })
    return out
