"""Material previews: each BRDF of a file rendered by Mitsuba as a sphere under an environment map."""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ..errors import BrdfzError


@dataclass
class Preview:
    name: str
    image: np.ndarray  # (H, W, 3) float32 linear RGB
    seconds: float
    kind: str


def entry_names(path: str) -> list[str | None]:
    """The BRDF entries of an archive in file order ([None] for a MERL table)."""
    from ..render.material import _is_archive, brdf_entries

    if not _is_archive(path):
        return [None]
    from ..archive import read_archive

    names = [e.name for e in brdf_entries(read_archive(path))]
    if not names:
        raise BrdfzError("archive holds no BRDF entry", path)
    return names


def render_preview(path: str, name: str | None, env, resolution: int = 256, spp: int = 64, seed: int = 0,
                   sampling: str = "tabulated") -> Preview:
    """One BRDF of ``path`` (``name``: its entry; None for a MERL table) under the Envmap ``env``, in
    the current variant (``set_variant`` first). The same seed gives the same pixels whatever the
    thread count, so a library rendered by several workers looks as it does rendered here."""
    from . import plugin
    from .scene import render_scene, sphere_scene

    t0 = time.perf_counter()
    bsdf = {"type": "brdfz", "filename": path, "sampling": sampling}
    if name:
        bsdf["entry"] = name
    brdf, _ = plugin.load_material(path, name, "linear", sampling)
    img = render_scene(sphere_scene(bsdf, env.pixels, resolution, spp, seed), seed=seed)
    return Preview(name or brdf.name, img, time.perf_counter() - t0, brdf.kind)


def preview_line(i: int, n: int, p: Preview, resolution: int, spp: int, variant: str) -> str:
    return f"[{i + 1}/{n}] {p.name}: {p.kind}, {resolution}x{resolution}, {spp} spp, {variant}: {p.seconds:.2f} s"


def render_previews(path: str, entries=None, envmap="default", resolution: int = 256, spp: int = 64,
                    seed: int = 0, sampling: str = "tabulated", variant: str | None = None,
                    log=None) -> tuple[str, list[Preview]]:
    """Render every BRDF of ``path`` (or the named ``entries``); returns (variant used, previews)."""
    from . import set_variant
    from ..bench.envmap import load_envmap

    log = log or (lambda msg: None)
    names = list(entries) if entries else entry_names(path)
    env = load_envmap(envmap) if isinstance(envmap, str) else envmap
    used = set_variant(variant, log)
    out = []
    for i, name in enumerate(names):
        p = render_preview(path, name, env, resolution, spp, seed, sampling)
        log(preview_line(i, len(names), p, resolution, spp, used))
        out.append(p)
    return used, out


def contact_sheet(previews: list[Preview], columns: int | None = None, gap: int = 4) -> np.ndarray:
    """Previews side by side in a grid (linear RGB; gaps black)."""
    n = len(previews)
    cols = columns or int(np.ceil(np.sqrt(n)))
    rows = int(np.ceil(n / cols))
    h, w = previews[0].image.shape[:2]
    sheet = np.zeros((rows * h + (rows - 1) * gap, cols * w + (cols - 1) * gap, 3), np.float32)
    for i, p in enumerate(previews):
        r, c = divmod(i, cols)
        sheet[r * (h + gap):r * (h + gap) + h, c * (w + gap):c * (w + gap) + w] = p.image
    return sheet


def write_image(path: str, img: np.ndarray, force: bool = False, exposure: float | None = None) -> None:
    """EXR keeps linear HDR; PNG is tone-mapped (auto exposure on the image, sRGB)."""
    from ..bench.exr import write_exr
    from ..bench.png import auto_exposure, tonemap, write_png

    lower = path.lower()
    if lower.endswith(".exr"):
        write_exr(path, np.asarray(img, np.float32), force=force)
    elif lower.endswith(".png"):
        img = np.asarray(img, np.float64)
        write_png(path, tonemap(img, exposure if exposure is not None else auto_exposure(img)), force=force)
    else:
        raise BrdfzError("output must end in .png or .exr", path)
