"""Scenes for brdfz materials in Mitsuba: a sphere under an environment map, seen like the bench sees it.

Geometry (the project's own bench protocol, benchmarks/PROTOCOL.md): a unit sphere at the origin,
an orthographic camera on world -X looking towards +X with image up = world +Z, the sphere filling
the frame; the environment is an equirectangular map in the project's orientation (row 0 = zenith
+Z, column 0 = azimuth 0 = +X, a quarter of the width in = +Y). Mitsuba's ``envmap`` plugin maps
directions the other way round (Y up, azimuth clockwise), so the map is mirrored left-right and
rotated by ``ENVMAP_TO_WORLD``; ``tests/test_render_mitsuba.py`` checks the result against
``brdfz.bench.render.mirror_image`` with a mirror sphere.

Integrator: ``direct`` (one emitter sample and one BSDF sample per pixel sample, combined by
multiple importance sampling): on a convex sphere lit only by the environment that is the whole
light transport, and it exercises the BSDF's sample / eval / pdf.
"""

from __future__ import annotations

import numpy as np

from .variants import import_mitsuba

# Mitsuba envmap local frame -> world, after mirroring the map's columns: local +Y (Mitsuba's up)
# -> world +Z, local -Z (Mitsuba's u = 0) -> world +X, local +X -> world -Y.
ENVMAP_TO_WORLD = [[0, 0, -1, 0], [-1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 0, 1]]


def envmap_emitter(pixels: np.ndarray) -> dict:
    """A Mitsuba envmap dict for (H, W, 3) linear RGB pixels in the project's orientation."""
    mi = import_mitsuba()
    img = np.ascontiguousarray(np.asarray(pixels, np.float32)[:, ::-1, :3])
    return {"type": "envmap", "bitmap": mi.Bitmap(img), "to_world": mi.ScalarTransform4f(ENVMAP_TO_WORLD)}


def sphere_scene(bsdf: dict, pixels: np.ndarray, resolution: int = 128, spp: int = 64, seed: int = 0,
                 width: int | None = None) -> dict:
    """The bench's view: orthographic camera on -X, unit sphere, environment ``pixels``."""
    mi = import_mitsuba()
    T = mi.ScalarTransform4f
    return {
        "type": "scene",
        "integrator": {"type": "direct", "emitter_samples": 1, "bsdf_samples": 1},
        "sensor": {
            "type": "orthographic",
            "to_world": T().look_at(origin=[-3.0, 0.0, 0.0], target=[0.0, 0.0, 0.0], up=[0.0, 0.0, 1.0]),
            "sampler": {"type": "independent", "sample_count": int(spp), "seed": int(seed)},
            "film": {"type": "hdrfilm", "width": int(width or resolution), "height": int(resolution),
                     "rfilter": {"type": "box"}, "pixel_format": "rgb"},
        },
        "sphere": {"type": "sphere", "bsdf": bsdf},
        "env": envmap_emitter(pixels),
    }


def render_scene(scene_dict: dict, spp: int | None = None, seed: int = 0) -> np.ndarray:
    """Render a scene dict -> (H, W, 3) float32 linear RGB."""
    mi = import_mitsuba()
    scene = mi.load_dict(scene_dict)
    img = mi.render(scene, spp=spp or 0, seed=seed)
    return np.array(img, dtype=np.float32)[..., :3]


def sphere_mask(resolution: int, interior: bool = False) -> np.ndarray:
    """Pixels whose centre lies on the sphere (the bench's own mask); ``interior``: pixels that lie
    on it whole (no background inside their box filter, so their noise is the material's alone)."""
    c = (np.arange(resolution) + 0.5) / resolution * 2 - 1
    if interior:
        c = np.abs(c) + 1.0 / resolution  # the pixel's farthest corner
    return c[None, :] ** 2 + c[:, None] ** 2 < 1.0


def pathtraced_scene(bsdf: dict, pixels: np.ndarray, resolution: int = 128, spp: int = 256, seed: int = 0,
                     distance: float = 4.0, fov: float = 30.0, max_depth: int = 2) -> dict:
    """A user's view of a material: a unit sphere seen in perspective from ``distance`` units with
    a ``fov`` degree field, the silhouette inside the frame, lit by the environment and
    path-traced (``max_depth`` 2: one bounce, so every pixel is the BSDF's own importance sampling
    combined with the emitter's by MIS). Grazing angles are reached on every silhouette, which the
    bench's orthographic pixel-centre view undersamples. Same orientation as :func:`sphere_scene`."""
    mi = import_mitsuba()
    T = mi.ScalarTransform4f
    return {
        "type": "scene",
        "integrator": {"type": "path", "max_depth": int(max_depth)},
        "sensor": {
            "type": "perspective", "fov": float(fov),
            "to_world": T().look_at(origin=[-float(distance), 0.0, 0.0], target=[0.0, 0.0, 0.0], up=[0.0, 0.0, 1.0]),
            "sampler": {"type": "independent", "sample_count": int(spp), "seed": int(seed)},
            "film": {"type": "hdrfilm", "width": int(resolution), "height": int(resolution),
                     "rfilter": {"type": "box"}, "pixel_format": "rgb"},
        },
        "sphere": {"type": "sphere", "bsdf": bsdf},
        "env": envmap_emitter(pixels),
    }


def pathtraced_mask(resolution: int, distance: float = 4.0, fov: float = 30.0) -> np.ndarray:
    """Pixels whose centre sees the sphere in :func:`pathtraced_scene`'s camera."""
    t = np.tan(np.radians(fov) / 2)
    c = ((np.arange(resolution) + 0.5) / resolution * 2 - 1) * t
    # a ray (1, x, y) from the camera hits the unit sphere at distance d when its angle to the
    # axis is below asin(1 / d)
    return (c[None, :] ** 2 + c[:, None] ** 2) / (1 + c[None, :] ** 2 + c[:, None] ** 2) < 1.0 / distance ** 2
