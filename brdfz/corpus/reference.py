"""The paper's released NP model (``npbrdf_reference.npz``) as a continuous stand-in for MERL tables.

The MERL and RGL databases are not redistributed with brdfz; the released model of Zheng et al.
encodes 100 MERL and 51 EPFL materials and can be evaluated anywhere. ``materialize`` writes its
tables as ordinary MERL ``.binary`` files so that every later step consumes what a user with the
real database would have.

Conventions of the released model (measured, see shared docs): network input
x = (0.5 cos 2phi_d + 0.5, 0.5 sin 2phi_d + 0.5, theta_h/(pi/2), theta_d/(pi/2)); output y -> 0.15 y ->
expm1 four times; EPFL materials decode to f_r * (cos theta_i + cos theta_o)/2.
"""

from __future__ import annotations

import os

import numpy as np

from ..brdf import MerlTable
from ..errors import BrdfzError
from ..geometry import cos_terms, mean_cosine

REFERENCE_ENV = "BRDFZ_REFERENCE"
DEFAULT_LOCATIONS = ("../shared/data/npbrdf/npbrdf_reference.npz",)


def find_data_file(path: str | None, env: str, locations) -> str | None:
    """A data file: an explicit path, $ENV, or one of ``locations`` relative to cwd or the repository."""
    candidates = [path] if path else []
    if os.environ.get(env):
        candidates.append(os.environ[env])
    repo = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    for rel in locations:
        candidates += [rel, os.path.join(repo, rel)]
    for c in candidates:
        if c and os.path.isfile(c):
            return c
    return None


def find_reference(path: str | None = None) -> str | None:
    """The reference npz: explicit path, $BRDFZ_REFERENCE, or ../shared relative to cwd/repo."""
    return find_data_file(path, REFERENCE_ENV, DEFAULT_LOCATIONS)


def is_epfl(name: str) -> bool:
    return name.endswith("_rgb")


def paper_features(theta_h, theta_d, phi_d) -> np.ndarray:
    """The released model's input mapping, (N, 4) float32."""
    return np.stack(
        [0.5 * np.cos(2 * phi_d) + 0.5, 0.5 * np.sin(2 * phi_d) + 0.5,
         theta_h / (np.pi / 2), theta_d / (np.pi / 2)], axis=-1,
    ).astype(np.float32)


def paper_unmap(y: np.ndarray) -> np.ndarray:
    v = 0.15 * y.astype(np.float64)
    for _ in range(4):
        v = np.expm1(v)
    return v


def paper_map(f: np.ndarray) -> np.ndarray:
    v = np.asarray(f, dtype=np.float64)
    for _ in range(4):
        v = np.log1p(v)
    return v / 0.15


class ReferenceModel:
    """The released encoder/decoder in numpy float32 (dense layers y = relu(x @ w + b))."""

    def __init__(self, path: str | None = None):
        found = find_reference(path)
        if found is None:
            raise BrdfzError(
                "reference model npbrdf_reference.npz not found (set $BRDFZ_REFERENCE or keep ../shared)"
            )
        self.path = found
        with np.load(found) as z:
            self.arrays = {k: z[k] for k in z.files}
        self.names = [str(n) for n in self.arrays["names"]]
        self.latents = self.arrays["latents"].astype(np.float32)

    def latent(self, name: str) -> np.ndarray:
        if name not in self.names:
            raise BrdfzError(f"unknown reference material {name!r}")
        return self.latents[self.names.index(name), 0]

    def decode_mapped(self, x: np.ndarray, z: np.ndarray) -> np.ndarray:
        """Network output for features x (N, 4) and one latent z (7,); z folded into the first bias."""
        a = self.arrays
        w0 = a["dec.0.w"]
        h = x @ w0[:4] + (a["dec.0.b"] + z.astype(np.float32) @ w0[4:])
        np.maximum(h, 0, out=h)
        for i in range(1, 7):
            h = h @ a[f"dec.{i}.w"]
            h += a[f"dec.{i}.b"]
            np.maximum(h, 0, out=h)
        return h

    def eval_fr(self, name: str, theta_h, theta_d, phi_d, z: np.ndarray | None = None) -> np.ndarray:
        """f_r (N, 3) of a reference material (EPFL ones corrected for their cosine factor)."""
        z = self.latent(name) if z is None else z
        f = paper_unmap(self.decode_mapped(paper_features(theta_h, theta_d, phi_d), z))
        ci, co = cos_terms(theta_h, theta_d, phi_d)
        f[(ci <= 0) | (co <= 0)] = 0.0
        if is_epfl(name):
            f = f / mean_cosine(ci, co)[:, None]
        return f

    def table(self, name: str, progress=None, fraction: float = 1.0) -> MerlTable:
        """The MERL-grid table of a reference material (``fraction`` < 1: a random subset of bins)."""
        seed = int.from_bytes(name.encode()[:8].ljust(8, b"\0"), "little")
        return MerlTable.from_function(
            lambda a, b, c: self.eval_fr(name, a, b, c), name=name, chunk=1 << 16, progress=progress,
            fraction=fraction, seed=seed,
        )

    def encode_full_table(self, table: MerlTable) -> np.ndarray:
        """The released encoder on a full table (it expects every entry, missing ones as y = 0)."""
        from ..brdf import merl_grid_angles

        a = self.arrays
        th, td, pd = (g.ravel() for g in merl_grid_angles())
        rgb = table.stored.reshape(-1, 3) * np.array([1 / 1500, 1.15 / 1500, 1.66 / 1500])
        y = np.where(table.valid.reshape(-1, 1), paper_map(np.clip(rgb, 0, None)), 0.0).astype(np.float32)
        acc = np.zeros(64, dtype=np.float64)
        n = th.size
        for s in range(0, n, 1 << 16):
            sl = slice(s, s + (1 << 16))
            h = np.concatenate([paper_features(th[sl], td[sl], pd[sl]), y[sl]], axis=1)
            for i in range(3):
                h = np.maximum(h @ a[f"enc.{i}.w"] + a[f"enc.{i}.b"], 0)
            acc += h.sum(axis=0, dtype=np.float64)
        r = (acc / n).astype(np.float32)
        for i in range(3):
            r = np.maximum(r @ a[f"agg.{i}.w"] + a[f"agg.{i}.b"], 0)
        return r @ a["agg.mu.w"] + a["agg.mu.b"]


def materialize(names, out_dir: str, model: "ReferenceModel | None" = None, force: bool = False,
                log=None, fraction: float = 1.0):
    """Write MERL ``.binary`` tables of reference materials into ``out_dir``; skip existing ones.

    Returns a list of (name, path, seconds) where seconds is None for cached tables.
    """
    import time

    from ..formats.merl import write_merl

    model = model or ReferenceModel()
    done = []
    for name in names:
        path = os.path.join(out_dir, f"{name}.binary")
        if os.path.exists(path) and not force:
            done.append((name, path, None))
            continue
        t0 = time.perf_counter()
        write_merl(model.table(name, fraction=fraction), path, force=True)
        dt = time.perf_counter() - t0
        done.append((name, path, dt))
        if log:
            log(f"{name}: {dt:.1f} s")
    return done
