"""Independent MERL-like tables: NBRDF fits of 40 MERL materials (Sztrajman et al. 2021).

``../shared/data/nbrdf/merl_nbrdf_shared.npz`` holds one small MLP per material, fitted to the
measured MERL data by a different method than the NP model. Tables made from it are the closest
thing to real MERL measurements available here, and they do not come from the released NP model,
so that model (or anything trained to copy it) gets no self-consistency advantage on them.

Evaluation (the data folder's README): x = (sin th, 0, cos th, sin td cos pd, sin td sin pd, cos td),
two ReLU layers, then f = max(expm1(a @ w2 + b2), 0), f_r in 1/sr with MERL's colour scales applied.
"""

from __future__ import annotations

import os

import numpy as np

from ..brdf import MerlTable
from ..errors import BrdfzError

NBRDF_ENV = "BRDFZ_NBRDF"
DEFAULT_LOCATIONS = ("../shared/data/nbrdf/merl_nbrdf_shared.npz",)


def find_nbrdf(path: str | None = None) -> str | None:
    from .reference import find_data_file

    return find_data_file(path, NBRDF_ENV, DEFAULT_LOCATIONS)


class NbrdfFits:
    """The 40 per-material NBRDF networks, evaluated in float64."""

    def __init__(self, path: str | None = None):
        found = find_nbrdf(path)
        if found is None:
            raise BrdfzError("NBRDF fits merl_nbrdf_shared.npz not found (set $BRDFZ_NBRDF or keep ../shared)")
        self.path = found
        with np.load(found) as z:
            self.arrays = {k: z[k] for k in z.files}
        self.names = [str(n) for n in self.arrays["names"]]

    def eval_fr(self, name: str, theta_h, theta_d, phi_d) -> np.ndarray:
        if name not in self.names:
            raise BrdfzError(f"unknown NBRDF material {name!r}")
        k = self.names.index(name)
        a = self.arrays
        th, td, pd = (np.asarray(v, np.float64) for v in (theta_h, theta_d, phi_d))
        x = np.stack([np.sin(th), np.zeros_like(th), np.cos(th), np.sin(td) * np.cos(pd),
                      np.sin(td) * np.sin(pd), np.cos(td)], axis=-1)
        h = np.maximum(x @ a["w0"][k].astype(np.float64) + a["b0"][k], 0)
        h = np.maximum(h @ a["w1"][k].astype(np.float64) + a["b1"][k], 0)
        return np.maximum(np.expm1(h @ a["w2"][k].astype(np.float64) + a["b2"][k]), 0)

    def table(self, name: str) -> MerlTable:
        return MerlTable.from_function(lambda a, b, c: self.eval_fr(name, a, b, c), name=name)


def materialize_nbrdf(out_dir: str, names=None, fits: NbrdfFits | None = None, force: bool = False):
    """Write the NBRDF tables as MERL ``.binary`` files; existing ones are kept unless ``force``."""
    import time

    from ..formats.merl import write_merl

    fits = fits or NbrdfFits()
    unknown = [n for n in (names or []) if n not in fits.names]
    if unknown:
        raise BrdfzError(f"unknown NBRDF material(s): {', '.join(unknown)}")
    done = []
    for name in names or fits.names:
        path = os.path.join(out_dir, f"{name}.binary")
        if os.path.exists(path) and not force:
            done.append((name, path, None))
            continue
        t0 = time.perf_counter()
        write_merl(fits.table(name), path, force=True)
        done.append((name, path, time.perf_counter() - t0))
    return done
