"""``brdfz explore``: a static site (open index.html from disk) to look at a library's materials.

The page maps the latent entries of one model in 2-D (the first two principal components of their
latents; the paper's Fig. 20), each as a small rendered sphere framed in the colour of its energy
(maximum directional albedo, ``albedo``); mainNet entries (no latent) sit in a strip below the map.
Clicking an entry opens it live (``brdfz.edit.viewer``): a WebGL2 sphere of the entry lit by the
environment or a point light, the incidence-plane polar plot and the (theta_h, theta_d)
slice, alone or against a second entry, its nearest entries (latent distance, or rendering PSNR
for mainNet entries) and a slider that blends it with a neighbour through precomputed steps of the
latent interpolation.

Computed here, once: the thumbnails (point evaluations of each decoder: 48 x 48 under 8 lights,
about 9,700 points), the blend steps (32 x 32: about 4,300), the albedo quadrature (2,304 points)
and what the page evaluates live: a latent's decoded values on the page's feature grid (9,600
decoder points, float16) or a mainNet entry's own network (2,259 weights, which the page evaluates
itself). The data sit in index.html (one
JSON block, with the page's script and shaders), the images in thumbs/ and steps/.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from dataclasses import dataclass
from importlib import resources

import numpy as np

from ..errors import BrdfzError, OutputExistsError
from .albedo import directional_albedo
from .mix import blend
from .neighbours import nearest
from .render import THUMB_LIGHTS, THUMB_RESOLUTION, PointSphere, rendering_psnr, thumbnail_png
from .viewer import (
    DECODED_GRID, FINE_FACTOR, LIVE_GRID, LIVE_LIGHTS, LIVE_RESOLUTION, entry_view, grid_b64, live_lights, packed_b64,
    point_lights, post_values,
)

MARKER = ".brdfz-explorer"
STEP_RESOLUTION = 32
LUMA = np.array([0.2126, 0.7152, 0.0722])


@dataclass
class ExploreSettings:
    neighbours: int = 6  # shown per entry
    pair_neighbours: int = 2  # interpolations precomputed from each entry to its nearest ones
    steps: int = 3  # intermediate steps of each interpolation (t = 1/(steps+1), ...)
    resolution: int = THUMB_RESOLUTION
    lights: int = THUMB_LIGHTS
    step_resolution: int = STEP_RESOLUTION  # blend steps: smaller spheres (4,300 points each)
    live_lights: int = LIVE_LIGHTS  # median-cut lights of the live view (a power of two)
    live_resolution: int = LIVE_RESOLUTION
    live_fine: bool = True  # then add up FINE_FACTOR times the lights while the page is idle


def pca_2d(Z: np.ndarray):
    """First two principal components of the rows of Z: (coordinates (N, 2), explained ratio (2,)).

    Signs fixed so that each component's largest-magnitude loading is positive (deterministic).
    """
    Z = np.asarray(Z, np.float64)
    C = Z - Z.mean(axis=0)
    if Z.shape[0] < 2 or not np.any(C):
        return np.zeros((Z.shape[0], 2)), np.zeros(2)
    _, s, vt = np.linalg.svd(C, full_matrices=False)
    vt = vt[:2]
    for i in range(vt.shape[0]):
        if vt[i, np.argmax(np.abs(vt[i]))] < 0:
            vt[i] = -vt[i]
    xy = C @ vt.T
    if xy.shape[1] < 2:
        xy = np.concatenate([xy, np.zeros((xy.shape[0], 2 - xy.shape[1]))], axis=1)
    var = s ** 2
    ratio = var[:2] / var.sum() if var.sum() > 0 else np.zeros(2)
    return xy, np.pad(ratio, (0, 2 - ratio.size))


def library_entries(archive, path: str | None = None):
    """(entries shown, skipped [(name, why)]): the latent entries of the model most of the
    library's latents use, and every mainNet entry, in archive order. ``path``: for the error."""
    from ..archive import LatentEntry, MainnetEntry, ModelEntry
    from .space import model_key, model_label

    lat = [e for e in archive.entries if isinstance(e, LatentEntry)]
    if not lat and not any(isinstance(e, MainnetEntry) for e in archive.entries):
        raise BrdfzError("holds no latent or mainnet entry: nothing to explore", path)
    best = None
    if lat:
        counts: dict = {}
        for e in lat:
            counts[model_key(e)] = counts.get(model_key(e), 0) + 1
        best = max(counts, key=lambda h: (counts[h], h))
    keep = [e for e in archive.entries
            if isinstance(e, MainnetEntry) or (isinstance(e, LatentEntry) and model_key(e) == best)]
    skipped = [(e.name, f"{e.kind} entry (not a BRDF)") for e in archive.entries
               if not isinstance(e, (LatentEntry, MainnetEntry, ModelEntry))]
    skipped += [(e.name, f"latent of another model ({model_label(e)})") for e in lat if model_key(e) != best]
    return keep, skipped


def library_latents(archive):
    """The latent entries shown on the map, and the entries skipped (compatibility name)."""
    keep, skipped = library_entries(archive)
    return [e for e in keep if e.kind == "latent"], skipped


def _interp_pairs(Z: np.ndarray, k: int):
    pairs = []
    seen = set()
    for i in range(Z.shape[0]):
        idx, _ = nearest(Z[i], Z, k, exclude=i)
        for j in idx:
            key = (min(i, j), max(i, j))
            if key not in seen:
                seen.add(key)
                pairs.append(key)
    return pairs


def _exposure(images, mask) -> float:
    means = [float(np.mean(im[mask] @ LUMA)) for im in images]
    means = [m for m in means if m > 0]
    return 0.25 / float(np.median(means)) if means else 1.0


def build_site_data(entries, space, settings: ExploreSettings, envmap=None, progress=None, library="",
                    archive=None):
    """(data for the page, {relative path: PNG bytes}). ``space``: the latents' model (None when
    there is no latent entry)."""
    from ..bench.envmap import default_envmap

    envmap = envmap or default_envmap()
    n = len(entries)
    lat = [i for i, e in enumerate(entries) if e.kind == "latent"]
    Z = np.stack([np.asarray(entries[i].z, np.float64) for i in lat]) if lat else np.zeros((0, 7))
    xy, ratio = pca_2d(Z) if lat else (np.zeros((0, 2)), np.zeros(2))
    scene = PointSphere(envmap, settings.resolution, settings.lights)
    step_scene = PointSphere(envmap, settings.step_resolution, settings.lights)
    images, albedo, nets, fidelity = [], [], [], {}
    for i, e in enumerate(entries):
        net = entry_view(e, archive, space)
        brdf = space.entry_brdf(e) if e.kind == "latent" else net.brdf
        images.append(scene.render(brdf))
        if e.kind == "latent":  # what the page shows (the decoded grid) against the decoder per pixel
            fidelity[i] = rendering_psnr(images[-1], scene.render(net.brdf), scene.mask)
        albedo.append(directional_albedo(brdf))
        nets.append(net)
        if progress:
            progress(1)
    exposure = _exposure(images, scene.mask)
    files = {f"thumbs/{i:04d}.png": thumbnail_png(im, exposure) for i, im in enumerate(images)}
    steps_t = [(s + 1) / (settings.steps + 1) for s in range(settings.steps)]
    pairs = ([(lat[a], lat[b]) for a, b in _interp_pairs(Z, min(settings.pair_neighbours, len(lat) - 1))]
             if settings.steps > 0 and len(lat) > 1 else [])
    interps = {}
    for i, j in pairs:
        paths = []
        for s, t in enumerate(steps_t):
            z, corr, mc = blend([entries[i], entries[j]], [1 - t, t])
            p = f"steps/{i:04d}-{j:04d}-{s + 1}.png"
            files[p] = thumbnail_png(step_scene.render(space.brdf(z, mc, corr)), exposure)
            paths.append(p)
        interps[f"{i}-{j}"] = paths
        if progress:
            progress(1)
    items = []
    k_lat = min(settings.neighbours, len(lat) - 1)
    for i, e in enumerate(entries):
        if e.kind == "latent":
            li = lat.index(i)
            idx, dist = nearest(Z[li], Z, k_lat, exclude=li)
            neigh = [{"index": lat[int(j)], "distance": round(float(d), 5),
                      "psnr_db": round(float(rendering_psnr(images[i], images[lat[int(j)]], scene.mask)), 2)}
                     for j, d in zip(idx, dist)]
        else:  # no latent: the most alike spheres of the whole library
            ps = [(rendering_psnr(images[i], images[j], scene.mask), j) for j in range(n) if j != i]
            ps.sort(key=lambda v: (-v[0], v[1]))
            neigh = [{"index": j, "distance": None, "psnr_db": round(float(p), 2)}
                     for p, j in ps[:min(settings.neighbours, n - 1)]]
        a = albedo[i]
        item = {"name": e.name, "kind": e.kind, "albedo_max": round(a.max, 4),
                "albedo_mean": round(a.mean_luminance, 4), "thumb": f"thumbs/{i:04d}.png",
                "neighbours": neigh, "source_file": e.metadata.get("source_file", ""),
                "net_source": nets[i].source}
        if e.kind == "latent":
            item.update({"grid": grid_b64(nets[i]), "post": post_values(nets[i])})
        else:
            item["net"], item["groups"] = packed_b64(nets[i])
        if e.kind == "latent":
            li = lat.index(i)
            item.update({"x": round(float(xy[li, 0]), 5), "y": round(float(xy[li, 1]), 5),
                         "z": [round(float(v), 5) for v in e.z]})
            if i in fidelity:
                item["live_psnr_db"] = round(float(fidelity[i]), 2)
        items.append(item)
    live = {"resolution": settings.live_resolution, "environment": live_lights(envmap, settings.live_lights),
            "quick": live_lights(envmap, max(1, settings.live_lights // 4)), "grid": list(LIVE_GRID),
            "decoded_grid": list(DECODED_GRID),
            "fine": live_lights(envmap, min(1024, settings.live_lights * FINE_FACTOR)) if settings.live_fine else None,
            "point": point_lights(), "exposure": round(exposure, 6), "point_exposure": 1.0}
    data = {"library": os.path.basename(library), "model": space.name if space else "", "count": n,
            "pca_explained": [round(float(r), 4) for r in ratio], "steps_t": [round(t, 4) for t in steps_t],
            "interpolations": interps, "entries": items, "live": live,
            "render": {"resolution": settings.resolution, "lights": settings.lights,
                       "step_resolution": settings.step_resolution,
                       "envmap": getattr(envmap, "name", "default"), "exposure": round(exposure, 6)}}
    return data, files


def n_work_items(n_entries: int, settings: ExploreSettings, n_latents: int | None = None) -> int:
    n_latents = n_entries if n_latents is None else n_latents
    k = min(settings.pair_neighbours, max(n_latents - 1, 0)) if settings.steps > 0 else 0
    return n_entries + n_latents * k  # upper bound on the pairs


PAGE_ASSETS = {"{{SCRIPT}}": "explorer.js", "{{LIVE_FRAG}}": "live_frag.glsl",
               "{{TONEMAP_FRAG}}": "tonemap_frag.glsl", "{{QUAD_VERT}}": "quad_vert.glsl",
               "{{TABLE_FRAG}}": "table_frag.glsl"}


def page_html(data: dict) -> str:
    """index.html: the template with the data, the script and the shaders inlined (a page opened
    from disk may not fetch files, so everything it evaluates is in it)."""
    pkg = resources.files("brdfz.edit")
    page = pkg.joinpath("explorer.html").read_text(encoding="utf-8")
    blob = json.dumps(data, sort_keys=True, separators=(",", ":")).replace("</", "<\\/")
    title = f"brdfz explorer: {data['library'] or 'library'}"
    page = page.replace("{{TITLE}}", _html_escape(title))
    for key, name in PAGE_ASSETS.items():
        text = pkg.joinpath(name).read_text(encoding="utf-8")
        if "</script" in text.lower():
            raise BrdfzError(f"page asset {name} contains '</script'")
        page = page.replace(key, text)
    return page.replace("{{DATA}}", blob)


def _html_escape(s: str) -> str:
    return s.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;").replace('"', "&quot;")


def check_output_dir(out_dir: str, force: bool) -> None:
    """Refuse before any work: an existing folder needs -f, and must be empty or an explorer site."""
    if not os.path.exists(out_dir):
        return
    if not os.path.isdir(out_dir):
        raise BrdfzError("exists and is not a folder", out_dir)
    if not force:
        raise OutputExistsError("already exists; use -f to overwrite", out_dir)
    if os.listdir(out_dir) and not os.path.exists(os.path.join(out_dir, MARKER)):
        raise BrdfzError("is a non-empty folder that brdfz explore did not write; refusing to replace it", out_dir)


def write_site(out_dir: str, data: dict, files: dict, force: bool = False) -> int:
    """Write the site into a temporary sibling folder, fsync, then swap it in. Returns bytes written."""
    check_output_dir(out_dir, force)
    parent = os.path.dirname(os.path.abspath(out_dir))
    os.makedirs(parent, exist_ok=True)
    tmp = tempfile.mkdtemp(prefix="." + os.path.basename(os.path.abspath(out_dir)) + ".", dir=parent)
    total = 0
    try:
        contents = dict(files)
        contents["index.html"] = page_html(data).encode("utf-8")
        contents[MARKER] = b"written by brdfz explore; brdfz explore -f may replace this folder\n"
        for rel, blob in sorted(contents.items()):
            path = os.path.join(tmp, rel)
            os.makedirs(os.path.dirname(path), exist_ok=True)
            with open(path, "wb") as f:
                f.write(blob)
                f.flush()
                os.fsync(f.fileno())
            total += len(blob)
        os.chmod(tmp, 0o755)
        old = None
        if os.path.exists(out_dir):
            old = tempfile.mkdtemp(prefix=".old-explorer.", dir=parent)
            os.rename(out_dir, os.path.join(old, "site"))
        os.rename(tmp, out_dir)
        if old:
            shutil.rmtree(old, ignore_errors=True)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return total


def explore(archive, out_dir: str, settings: ExploreSettings | None = None, force: bool = False,
            envmap=None, progress=None, library: str = "", space=None):
    """Build and write the site of ``archive``. Returns (data, bytes written, skipped entries)."""
    from .space import space_for_entry

    settings = settings or ExploreSettings()
    check_output_dir(out_dir, force)
    entries, skipped = library_entries(archive, library or None)
    lat = [e for e in entries if e.kind == "latent"]
    if space is None and lat:
        space = space_for_entry(lat[0], archive)
    data, files = build_site_data(entries, space, settings, envmap, progress, library, archive)
    data["skipped"] = [{"name": n, "why": w} for n, w in skipped]
    size = write_site(out_dir, data, files, force)
    return data, size, skipped
