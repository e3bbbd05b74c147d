"""``brdfz bench --renderer mitsuba``: the bench's comparison with Mitsuba 3 as the renderer, path-traced
as a user renders a material.

Each environment becomes one :class:`MitsubaSphere`, a drop-in for the project renderer's
``LitSphere`` in ``brdfz.bench.runner``: a unit sphere seen in perspective from 4 units with a 30
degree field (its silhouette, hence grazing angles, in the frame), path-traced with max_depth 2
(``brdfz.mitsuba.scene.pathtraced_scene``): every pixel is the BSDF's own importance sampling
combined with the environment's by MIS. Every image is the mean of ``SEEDS`` renders with
different seeds, each ``spp`` samples per pixel.

* Reference of an RGL ``.bsdf`` input: Mitsuba's own ``measured`` plugin reading the original
  file; no brdfz code is in that path.
* Reference of a MERL table: the table through the ``brdfz`` plugin (linear interpolation).
* brdfz entries are rendered through the ``brdfz`` plugin on the entry itself (a mainNet
  evaluates its network per sample, with the sampler built from it), as a user renders them; the
  other methods through their decoded tables (which is how such a table is rendered).
* Noise floor: the reference rendered again with other seeds, against the reference: what Monte
  Carlo noise alone costs in PSNR. It is reported as the pseudo-method ``noise-floor``.
* For an RGL input, ``reference-table``: the file's MERL table (the official reader's
  interpolation at the bin centres) through the plugin, against ``measured``: the error of the
  table form alone, which every method scored on that table starts from.

Tables and entries are written to a temporary folder for the plugin to read and removed at exit.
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
DEFAULT_SPP = 128
SEEDS = 2  # renders per image, each with its own seed: the mean is the image


class _Mask:
    def __init__(self, mask):
        self.mask = mask


class MitsubaSphere:
    """One environment rendered by Mitsuba: the interface of ``brdfz.bench.render.LitSphere``."""

    def __init__(self, envmap, resolution: int, spp: int = DEFAULT_SPP, seed: int = 0, variant: str | None = None,
                 log=None):
        from . import set_variant
        from .scene import pathtraced_mask

        self.envmap = envmap
        self.resolution, self.spp, self.seed = int(resolution), int(spp), int(seed)
        self.variant = set_variant(variant, log)
        self.sphere = _Mask(pathtraced_mask(self.resolution))
        self.lights = ()  # Mitsuba samples the map itself: no median-cut lights
        self.n_terms = 0
        self.noise_floor: dict = {}
        self.reference_table: dict = {}

    def _render(self, bsdf: dict, seed: int) -> np.ndarray:
        """The mean of ``SEEDS`` path-traced renders, seeds ``seed``, ``seed + 1``, ..."""
        from .scene import pathtraced_scene, render_scene

        imgs = [render_scene(pathtraced_scene(bsdf, self.envmap.pixels, self.resolution, self.spp, s), seed=s)
                for s in range(seed, seed + SEEDS)]
        img = np.mean([i.astype(np.float64) for i in imgs], axis=0)
        return np.where(self.sphere.mask[..., None], img, 0.0)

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

    def render_entry(self, entry) -> np.ndarray:
        """An archive entry through the ``brdfz`` plugin, as a user renders it."""
        from ..archive import Archive

        data = Archive([entry]).to_bytes()
        path = os.path.join(_TABLE_DIR.name, hashlib.sha256(data).hexdigest()[:24] + ".brdfz")
        if not os.path.exists(path):
            with open(path, "wb") as f:
                f.write(data)
        return self._render({"type": "brdfz", "filename": path}, self.seed)

    def render_reference(self, material, flat) -> np.ndarray:
        """The reference (the reconstructions' seed) and, for the noise floor, the same with another seed."""
        from ..bench.render import psnr

        if material.source == "rgl" and material.path:
            bsdf = {"type": "measured", "filename": os.path.abspath(material.path)}
        else:
            bsdf = self._table_bsdf(flat)
        ref = self._render(bsdf, self.seed)
        again = self._render(bsdf, self.seed + SEEDS)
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
