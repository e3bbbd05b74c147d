"""``brdfz bench --renderer mitsuba``: the bench's comparison with Mitsuba 3 as the renderer.

Each environment becomes one :class:`MitsubaSphere`, a drop-in for the project renderer's
``LitSphere`` in ``brdfz.bench.runner``: the same sphere, camera and environment orientation
(``brdfz.mitsuba.scene``), rendered by Mitsuba's ``direct`` integrator with ``spp`` samples per
pixel and a fixed seed.

* Reference of an RGL ``.bsdf`` input: Mitsuba's own ``measured`` plugin reading the original
  file; no brdfz code is in that path.
* Reference of a MERL table (and of every reconstruction): the table through the ``brdfz``
  plugin's tabulated mode (linear interpolation), with the same sampler settings.
* Same scene, camera, spp and seed for the reference and every reconstruction (with a table
  reference the sample streams are then correlated, and part of the noise cancels in the
  difference). Noise floor: the reference rendered again with another seed, against the
  reference: what Monte Carlo noise alone costs in PSNR. A reconstruction whose PSNR is well
  below it differs visibly from the reference; near or above it, the difference is within the
  noise. It is reported as the pseudo-method ``noise-floor`` next to every method.
* For an RGL input, ``reference-table``: the project renderer's reference (the file tabulated at
  the MERL bin centres) through the plugin, against Mitsuba's ``measured`` reference: the part of
  every method's error that comes from scoring tables against the original file.

Reconstructions are compared through their decoded tables (as in the project renderer), so a
method's figure includes the table lookup but no per-method renderer difference. Tables are written
to a temporary folder as MERL files for the plugin to read (one file per distinct table, shared by
the environments) and removed at exit.
"""

from __future__ import annotations

import hashlib
import os
import tempfile

import numpy as np

from ..brdf import MerlTable, merl_geometric_mask

NOISE_FLOOR = "noise-floor"
REFERENCE_TABLE = "reference-table"
PSEUDO_METHODS = (NOISE_FLOOR, REFERENCE_TABLE)
_TABLE_DIR = tempfile.TemporaryDirectory(prefix="brdfz-mitsuba-bench-")  # removed at exit
DEFAULT_SPP = 64


class _Mask:
    def __init__(self, mask):
        self.mask = mask


class MitsubaSphere:
    """One environment rendered by Mitsuba: the interface of ``brdfz.bench.render.LitSphere``."""

    def __init__(self, envmap, resolution: int, spp: int = DEFAULT_SPP, seed: int = 0, variant: str | None = None,
                 log=None):
        from . import set_variant
        from .scene import sphere_mask

        self.envmap = envmap
        self.resolution, self.spp, self.seed = int(resolution), int(spp), int(seed)
        self.variant = set_variant(variant, log)
        self.sphere = _Mask(sphere_mask(self.resolution))
        self.lights = ()  # Mitsuba samples the map itself: no median-cut lights
        self.n_terms = 0
        self.noise_floor: dict = {}
        self.reference_table: dict = {}

    def _render(self, bsdf: dict, seed: int) -> np.ndarray:
        from .scene import render_scene, sphere_scene

        img = render_scene(sphere_scene(bsdf, self.envmap.pixels, self.resolution, self.spp, seed), seed=seed)
        return np.where(self.sphere.mask[..., None], img.astype(np.float64), 0.0)

    def _table_bsdf(self, table) -> dict:
        from ..formats.merl import write_merl

        if isinstance(table, np.ndarray):  # the runner's flat lookup array: 0 where missing
            rgb = table.reshape(90, 90, 180, 3).copy()
            rgb[~merl_geometric_mask()] = np.nan
            table = MerlTable.from_rgb(rgb)
        # One file per distinct table, shared by the environments' scenes: the plugin then loads
        # (and builds the sampler of) each table once, not once per environment.
        digest = hashlib.sha256(np.ascontiguousarray(table.stored).tobytes()).hexdigest()[:24]
        path = os.path.join(_TABLE_DIR.name, f"{digest}.binary")
        if not os.path.exists(path):
            for old in os.listdir(_TABLE_DIR.name):  # keep only the current few tables on disk
                if len(os.listdir(_TABLE_DIR.name)) < 4:
                    break
                os.remove(os.path.join(_TABLE_DIR.name, old))
            write_merl(table, path, force=True)
        return {"type": "brdfz", "filename": path}

    def render(self, table, reference_valid=None) -> np.ndarray:
        """A table (MerlTable or the runner's flat f_r array) through the brdfz plugin's tabulated mode."""
        return self._render(self._table_bsdf(table), self.seed)

    def render_reference(self, material, flat) -> np.ndarray:
        """The reference (the reconstructions' seed) and, for the noise floor, the same with another seed."""
        from ..bench.render import psnr

        if material.source == "rgl" and material.path:
            bsdf = {"type": "measured", "filename": os.path.abspath(material.path)}
        else:
            bsdf = self._table_bsdf(flat)
        ref = self._render(bsdf, self.seed)
        again = self._render(bsdf, self.seed + 1)
        self.noise_floor[material.name] = psnr(ref, again, self.sphere.mask)
        if bsdf["type"] == "measured":  # what the MERL-table form of the file alone costs
            table = self._render(self._table_bsdf(flat), self.seed)
            self.reference_table[material.name] = psnr(ref, table, self.sphere.mask)
        return ref


def mitsuba_scenes(envmaps, resolution: int, spp: int = DEFAULT_SPP, variant: str | None = None, log=None):
    return [MitsubaSphere(env, resolution, spp, 0, variant, log) for env in envmaps]


def _row(material_name: str, method: str, scenes, attr: str) -> dict:
    ps = {}
    for sc in scenes:
        v = getattr(sc, attr).get(material_name)
        ps[sc.envmap.name] = None if v is None or not np.isfinite(v) else round(float(v), 4)
    return {"material": material_name, "method": method, "bytes": 0, "shared_bytes": 0, "psnr": ps,
            "table_rmse": 0.0, "encode_s": 0.0, "decode_s": 0.0}


def pseudo_rows(material_name: str, scenes) -> list[dict]:
    """Rows next to the methods: ``noise-floor`` (the reference against itself with another seed)
    and, for an RGL input, ``reference-table`` (the bench's own reference, the file tabulated at
    the MERL bin centres, through the plugin: what any method scored on that table can reach)."""
    rows = [_row(material_name, NOISE_FLOOR, scenes, "noise_floor")]
    if any(material_name in sc.reference_table for sc in scenes):
        rows.append(_row(material_name, REFERENCE_TABLE, scenes, "reference_table"))
    return rows
