"""One material of the bench: its reference rendered under every scene, and each method's decoded
table rendered and scored against it (PSNR per environment, table RMSE, timings).

``brdfz bench`` runs this in its own process or, with ``-j``, in worker processes
(``brdfz.batch.bench_job``); both build the scenes with :func:`build_scenes` from the same settings.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, field

import numpy as np

from ..errors import BrdfzError
from .envmap import Envmap
from .methods import MethodUnavailable
from .render import DEFAULT_LIGHTS, DEFAULT_RESOLUTION, LitSphere, lookup_values, psnr, table_rmse


@dataclass
class BenchOptions:
    resolution: int = DEFAULT_RESOLUTION
    n_lights: int = DEFAULT_LIGHTS
    images_dir: str | None = None
    force: bool = False
    renderer: str = "project"  # "project" (LitSphere) | "mitsuba" (brdfz.mitsuba.bench)
    spp: int = 128  # Mitsuba only: per seed


@dataclass
class MethodState:
    name: str
    method: object = None
    skipped: str | None = None
    notes: list = field(default_factory=list)


def image_paths(images_dir: str, material: str, env: str, method: str | None) -> list[str]:
    base = os.path.join(images_dir, f"{material}__{env}")
    if method is None:
        return [base + "__reference.exr"]
    return [base + f"__{method}.exr", base + f"__{method}.png"]


@dataclass
class MaterialRun:
    """What one material gave: its rows, the notes of methods that failed on it, and the methods
    found unavailable on it (the run skips them from that material on)."""

    rows: list = field(default_factory=list)
    notes: list = field(default_factory=list)  # (method name, note)
    unavailable: dict = field(default_factory=dict)  # method name -> reason
    lines: list = field(default_factory=list)  # progress lines a worker hands back


def build_scenes(envmaps: list[Envmap], options: BenchOptions, progress=None) -> list:
    """One scene per environment (its lights or Mitsuba sphere): the same from the same inputs."""
    if options.renderer == "mitsuba":
        from ..mitsuba.bench import mitsuba_scenes

        return mitsuba_scenes(envmaps, options.resolution, options.spp, log=progress)
    return [LitSphere(env, options.resolution, options.n_lights) for env in envmaps]


def bench_material(mat, index: int, total: int, states: list, scenes: list, options: BenchOptions,
                   progress) -> MaterialRun:
    """Every method of ``states`` on one material: its reference rendered under every scene, each
    method's decoded table rendered and scored against it. A method that turns out unavailable is
    dropped from ``states`` (``method = None``) for the materials this process runs next."""
    out = MaterialRun()
    t0 = time.perf_counter()
    ref = mat.load()
    load_s = time.perf_counter() - t0
    progress(f"[{index + 1}/{total}] {mat.name}: loaded in {load_s:.1f} s")
    ref_flat = lookup_values(ref)
    ref_imgs = [sc.render_reference(mat, ref_flat) if hasattr(sc, "render_reference") else sc.render(ref_flat)
                for sc in scenes]
    if options.renderer == "mitsuba":
        from ..mitsuba.bench import pseudo_rows

        out.rows += pseudo_rows(mat.name, scenes)
    if options.images_dir:
        from .exr import write_exr

        for sc, img in zip(scenes, ref_imgs):
            write_exr(image_paths(options.images_dir, mat.name, sc.envmap.name, None)[0],
                      img.astype(np.float32), force=options.force)
    for st in states:
        if st.method is None:
            continue
        m = st.method
        if not m.applies(ref):
            continue
        try:
            m.prepare(ref)
            t0 = time.perf_counter()
            enc = m.encode(ref)
            t1 = time.perf_counter()
            dec = m.decode(enc)
            t2 = time.perf_counter()
        except MethodUnavailable as e:
            st.skipped, st.method = e.message, None
            out.unavailable[st.name] = e.message
            progress(f"skipping {st.name}: {e.message}")
            continue
        except BrdfzError as e:
            msg = f"{st.name} failed on {mat.name}: {e}"
            out.notes.append((st.name, msg))
            progress(msg)
            out.rows.append({"material": mat.name, "method": st.name, "error": str(e)})
            continue
        flat = lookup_values(dec, ref.valid)
        entry = enc.payload if _is_entry(enc.payload) else None
        if options.renderer == "mitsuba" and entry is not None:
            imgs = [sc.render_entry(entry) for sc in scenes]  # the entry itself, as a user renders it
        else:
            imgs = [sc.render(flat) for sc in scenes]
        ps = {sc.envmap.name: _num(psnr(r, i, sc.sphere.mask)) for sc, r, i in zip(scenes, ref_imgs, imgs)}
        row = {
            "material": mat.name, "method": st.name, "bytes": int(enc.nbytes),
            "shared_bytes": int(getattr(m, "shared_bytes", 0)), "psnr": ps,
            "table_rmse": _num(table_rmse(ref, dec)),
            "encode_s": round(t1 - t0, 4), "decode_s": round(t2 - t1, 4),
            # fireflies: the brightest pixel over the reference's, per environment
            "peak_ratio": {sc.envmap.name: _num(float(i.max()) / max(float(r.max()), 1e-30))
                           for sc, r, i in zip(scenes, ref_imgs, imgs)},
        }
        if "energy" in enc.meta:
            row["energy"] = enc.meta["energy"]
        out.rows.append(row)
        progress(f"[{index + 1}/{total}] {mat.name}: {st.name:14s} "
                 + " ".join(f"{k} {_fmt_db(v)}" for k, v in ps.items())
                 + f"  rmse {row['table_rmse']:.4f}  enc {row['encode_s']:.2f} s dec {row['decode_s']:.2f} s")
        if options.images_dir:
            _write_images(options, mat.name, st.name, scenes, ref_imgs, imgs)
    return out


def _is_entry(payload) -> bool:
    from ..archive import LatentEntry, MainnetEntry

    return isinstance(payload, (LatentEntry, MainnetEntry))


def _num(x: float):
    """JSON-safe float: inf -> None (reported as 'inf' in text)."""
    x = float(x)
    return None if not np.isfinite(x) else round(x, 4)


def _fmt_db(v) -> str:
    return "inf" if v is None else f"{v:.2f}"


def _write_images(options, material, method, scenes, ref_imgs, imgs):
    from .exr import write_exr
    from .png import auto_exposure, error_map, side_by_side, tonemap, write_png

    for sc, r, i in zip(scenes, ref_imgs, imgs):
        exr_path, png_path = image_paths(options.images_dir, material, sc.envmap.name, method)
        write_exr(exr_path, i.astype(np.float32), force=options.force)
        ex = auto_exposure(r, sc.sphere.mask)
        write_png(png_path, side_by_side(tonemap(r, ex), tonemap(i, ex), error_map(r, i, sc.sphere.mask)),
                  force=options.force)
