"""Nielsen-style PCA baseline (Nielsen, Jensen, Ramamoorthi 2015, "On Optimal, Minimal BRDF Sampling").

Every channel of every training material is one column over the geometrically valid MERL bins
(bin centre above the horizon for both directions, ~1.1M entries). Mapping of a column rho:

    cosMap = clip(cos theta_i cos theta_o, 0.01, 1)            (at the bin centres)
    rho'   = rho * cosMap
    median = per-entry median of rho' over the training columns
    m      = ln((rho' + 0.001) / (median + 0.001)),  then the per-entry mean is subtracted.

The basis Q holds the first principal components of the mapped columns. They are computed
through the (columns x columns) Gram matrix, accumulated in float64 over row chunks: with
X = U S V^T, X^T X = V S^2 V^T and U_k = X V_k / s_k, so memory stays at the float32 column matrix
(~114 materials x 3 channels x 1.1M entries = 1.5 GB) plus a 342 x 342 matrix.

A BRDF is encoded per channel by least squares on the first k components over the entries it has
(optionally ridge-regularized by ``eta``): x = argmin |W (Q_k x - (m - mean))|^2 + eta |x|^2, and
decoded as rho = (exp(Q_k x + mean) (median + 0.001) - 0.001) / cosMap (clipped at 0).
Storage: 3k float32 per BRDF; shared, counted once: k components + median + mean, float32.

Training data: the cached reference training tables (``training_reference_names``), whatever part
of them is present; without any, the embedded analytic materials, leaving out the material being
encoded when it is one of them. The basis fitted on the reference split is cached as .npz in the
git-ignored cache folder (``.cache/brdfz/bench``); the small analytic bases are refitted in memory.
"""

from __future__ import annotations

import hashlib
import json
import os

import numpy as np

from ..brdf import MERL_SCALE, MERL_SHAPE, MerlTable, merl_geometric_mask, merl_grid_angles
from ..errors import BrdfzError
from ..geometry import cos_terms
from .methods import Encoded, Method, MethodUnavailable, register_method

COS_MIN = 0.01
OFFSET = 0.001
KMAX_STORED = 10
MAPPING_VERSION = "nielsen2015-v1"
_CHUNK = 1 << 16

_GEO: dict = {}


def _geometry():
    if not _GEO:
        mask = merl_geometric_mask()
        ci, co = cos_terms(*merl_grid_angles())
        _GEO["flat"] = np.flatnonzero(mask.ravel())
        _GEO["cosmap"] = np.clip(ci * co, COS_MIN, 1.0)[mask]
    return _GEO


def table_columns(table: MerlTable) -> np.ndarray:
    """(Nv, 3) float32 rho' = rho * cosMap over the geometric mask; NaN where the table lacks an entry."""
    geo = _geometry()
    stored = table.stored.reshape(-1, 3)[geo["flat"]]
    rho = stored * MERL_SCALE
    rho[~np.all(stored >= 0, axis=1)] = np.nan
    return (rho * geo["cosmap"][:, None]).astype(np.float32)


class PcaBasis:
    """median, mean (Nv,) and orthonormal components (K, Nv), float32, over the geometric mask."""

    def __init__(self, median, mean, components, singular_values, training):
        self.median = np.asarray(median, dtype=np.float32)
        self.mean = np.asarray(mean, dtype=np.float32)
        self.components = np.asarray(components, dtype=np.float32)
        self.singular_values = np.asarray(singular_values, dtype=np.float64)
        self.training = list(training)

    @property
    def kmax(self) -> int:
        return int(self.components.shape[0])

    @property
    def n_entries(self) -> int:
        return int(self.median.size)

    def shared_bytes(self, k: int) -> int:
        return (k + 2) * self.n_entries * 4

    def mapped(self, table: MerlTable):
        """(Nv, 3) mapped-and-centred values, and the (Nv, 3) mask of entries present."""
        cols = table_columns(table).astype(np.float64)
        have = np.isfinite(cols)
        med = self.median.astype(np.float64)[:, None]
        m = np.log((np.where(have, np.clip(cols, 0, None), 0.0) + OFFSET) / (med + OFFSET))
        m -= self.mean.astype(np.float64)[:, None]
        m[~have] = 0.0
        return m, have

    def project(self, table: MerlTable, k: int, eta: float = 0.0) -> np.ndarray:
        if k > self.kmax:
            raise BrdfzError(f"PCA basis holds {self.kmax} components, {k} requested")
        m, have = self.mapped(table)
        q = self.components[:k].astype(np.float64)  # (k, Nv)
        out = np.empty((3, k))
        for c in range(3):
            if have[:, c].all():
                a = q @ q.T
                b = q @ m[:, c]
            else:
                qw = q[:, have[:, c]]
                a = qw @ qw.T
                b = qw @ m[have[:, c], c]
            out[c] = np.linalg.solve(a + eta * np.eye(k), b)
        return out

    def reconstruct(self, coeffs: np.ndarray, name: str = "") -> MerlTable:
        coeffs = np.asarray(coeffs, dtype=np.float64)
        k = coeffs.shape[1]
        geo = _geometry()
        q = self.components[:k].astype(np.float64)
        m = coeffs @ q + self.mean.astype(np.float64)[None, :]  # (3, Nv)
        rho_p = np.exp(m) * (self.median.astype(np.float64)[None, :] + OFFSET) - OFFSET
        rho = np.clip(rho_p / geo["cosmap"][None, :], 0, None)
        rgb = np.full((int(np.prod(MERL_SHAPE)), 3), np.nan)
        rgb[geo["flat"]] = rho.T
        return MerlTable.from_rgb(rgb.reshape(MERL_SHAPE + (3,)), name=name)

    def save(self, path: str) -> None:
        import io

        from ..fileio import atomic_output

        buf = io.BytesIO()
        np.savez(buf, median=self.median, mean=self.mean, components=self.components,
                 singular_values=self.singular_values, training=np.array(json.dumps(self.training)))
        with atomic_output(path, force=True) as f:
            f.write(buf.getvalue())

    @classmethod
    def load(cls, path: str) -> "PcaBasis":
        with np.load(path) as z:
            return cls(z["median"], z["mean"], z["components"], z["singular_values"],
                       json.loads(str(z["training"])))


def fit_basis_from_columns(x: np.ndarray, training, kmax: int = KMAX_STORED) -> PcaBasis:
    """PCA of rho' columns ``x`` (Nv, C) float32 (NaN = missing). ``x`` is overwritten."""
    nv, ncol = x.shape
    if ncol < 2:
        raise BrdfzError("PCA needs at least two training columns")
    kmax = min(kmax, ncol - 1)
    median = np.empty(nv, np.float32)
    mean = np.empty(nv, np.float64)
    for s in range(0, nv, _CHUNK):
        blk = x[s:s + _CHUNK]
        if np.isnan(blk).any():
            med = np.nanmedian(blk, axis=1)
            med = np.where(np.isfinite(med), med, 0.0)
            blk[:] = np.where(np.isnan(blk), med[:, None], blk)
        else:
            med = np.median(blk, axis=1)
        med = np.clip(med, 0, None)
        median[s:s + _CHUNK] = med
        blk[:] = np.log((np.clip(blk, 0, None) + OFFSET) / (med[:, None] + OFFSET))
        mean[s:s + _CHUNK] = blk.mean(axis=1, dtype=np.float64)
        blk -= mean[s:s + _CHUNK, None].astype(np.float32)
    gram = np.zeros((ncol, ncol))
    for s in range(0, nv, _CHUNK):
        blk = x[s:s + _CHUNK].astype(np.float64)
        gram += blk.T @ blk
    evals, evecs = np.linalg.eigh(gram)
    order = np.argsort(evals)[::-1][:kmax]
    evals, v = np.clip(evals[order], 0, None), evecs[:, order]
    sv = np.sqrt(evals)
    comps = np.empty((kmax, nv), np.float32)
    for s in range(0, nv, _CHUNK):
        comps[:, s:s + _CHUNK] = ((x[s:s + _CHUNK].astype(np.float64) @ v) / np.where(sv > 0, sv, 1)).T
    # Deterministic signs: the largest-magnitude entry of each component is positive.
    for r in range(kmax):
        if comps[r, int(np.argmax(np.abs(comps[r])))] < 0:
            comps[r] *= -1
    return PcaBasis(median, mean.astype(np.float32), comps, sv, training)


def fit_basis(tables, training_names=None, kmax: int = KMAX_STORED, n_tables: int | None = None,
              log=None) -> PcaBasis:
    """Fit on an iterable of MerlTable (``n_tables`` preallocates the column matrix)."""
    nv = _geometry()["flat"].size
    names = []
    if n_tables is None:
        tables = list(tables)
        n_tables = len(tables)
    x = np.empty((nv, 3 * n_tables), np.float32)
    k = 0
    for t in tables:
        if k >= n_tables:
            break
        x[:, 3 * k:3 * k + 3] = table_columns(t)
        names.append(t.name)
        k += 1
        if log:
            log(f"PCA: loaded training table {k}/{n_tables} {t.name}")
    return fit_basis_from_columns(x[:, :3 * k], training_names or names, kmax)


# ---------------------------------------------------------------------------------------------
# Training sets and the cache


def reference_training_files(ctx) -> tuple[list[str], int]:
    """(cached .binary paths of the training split, size of the full split)."""
    from ..corpus.cache import cache_dir
    from ..corpus.split import HELD_OUT, RGL_MEASURED, training_reference_names

    folder = cache_dir("reference")
    try:
        names = training_reference_names(ctx.reference_model().names)
    except MethodUnavailable:
        names = sorted(os.path.splitext(f)[0] for f in os.listdir(folder) if f.endswith(".binary"))
        names = [n for n in names if n not in HELD_OUT and n not in RGL_MEASURED]
    paths = [os.path.join(folder, f"{n}.binary") for n in names]
    return [p for p in paths if os.path.isfile(p)], len(names)


def _key(parts) -> str:
    return hashlib.sha256(json.dumps([MAPPING_VERSION, KMAX_STORED] + list(parts)).encode()).hexdigest()[:16]


class PcaTrainer:
    """Provides the basis for each material: the reference training split or analytic leave-one-out."""

    def __init__(self, ctx):
        self.ctx = ctx
        self.mode = ctx.options.get("pca_train", "auto")
        self._bases: dict = {}
        self._analytic_cols: dict = {}
        self.note = ""
        self._ref_files: list[str] = []
        if self.mode in ("auto", "reference"):
            files, total = reference_training_files(ctx)
            if files:
                self._ref_files = files
                self.mode = "reference"
                self.note = (f"PCA basis fitted on the reference training split ({len(files)} tables)"
                             if len(files) == total else
                             f"PCA basis fitted on {len(files)} of the {total} reference training tables "
                             f"(only those are cached; `brdfz corpus materialize --all` caches the rest)")
            elif self.mode == "reference":
                raise MethodUnavailable("no cached reference training tables (brdfz corpus materialize --all)")
            else:
                self.mode = "analytic"
        if self.mode == "analytic":
            self.note = ("PCA basis fitted on the embedded analytic materials (no reference training tables), "
                         "leaving out the material being encoded")

    def _cache_path(self, key: str) -> str:
        from ..corpus.cache import cache_dir

        return os.path.join(cache_dir("bench"), f"pca-{key}.npz")

    def _cached(self, key, build, persist: bool = True):
        if key in self._bases:
            return self._bases[key]
        if not persist:
            self._bases[key] = build()
            return self._bases[key]
        path = self._cache_path(key)
        basis = None
        if os.path.isfile(path):
            try:
                basis = PcaBasis.load(path)
            except Exception:  # a damaged cache entry is rebuilt
                basis = None
        if basis is None:
            basis = build()
            try:
                basis.save(path)
            except OSError:
                pass
        self._bases[key] = basis
        return basis

    def basis_for(self, name: str) -> tuple[str, PcaBasis]:
        if self.mode == "reference":
            stats = [(os.path.basename(p), os.path.getsize(p), int(os.path.getmtime(p))) for p in self._ref_files]
            key = _key(["reference"] + stats)

            def build():
                from ..formats.merl import read_merl

                self.ctx.log(f"PCA: fitting the basis on {len(self._ref_files)} reference training tables "
                             f"(once; cached)")
                return fit_basis((read_merl(p) for p in self._ref_files), n_tables=len(self._ref_files),
                                 log=self.ctx.log if self.ctx.verbose > 1 else None)

            return key, self._cached(key, build)
        from ..corpus.analytic import ANALYTIC_MATERIALS

        train = [n for n in ANALYTIC_MATERIALS if n != name]
        key = _key(["analytic"] + train)

        def build():
            cols = [self._analytic_columns(n) for n in train]
            return fit_basis_from_columns(np.concatenate(cols, axis=1), train)

        return key, self._cached(key, build, persist=False)  # cheap to refit: kept in memory only

    def _analytic_columns(self, name):
        if name not in self._analytic_cols:
            from ..corpus.analytic import analytic_table

            self.ctx.log(f"PCA: tabulating analytic training material {name}")
            self._analytic_cols[name] = table_columns(analytic_table(name))
        return self._analytic_cols[name]


class PcaMethod(Method):
    description = "Nielsen-style PCA: log-relative mapping, cosine weighting, median reference"

    def __init__(self, ctx, k: int, trainer: PcaTrainer | None = None, eta: float = 0.0):
        if k < 1:
            raise BrdfzError("PCA needs k >= 1")
        self.name = f"pca-k{k}"
        self.k = k
        self.eta = eta
        self.trainer = trainer or PcaTrainer(ctx)
        if k > KMAX_STORED:
            raise MethodUnavailable(f"PCA bases keep {KMAX_STORED} components; k = {k} is not available")
        self._last_key = None
        n_entries = _geometry()["flat"].size
        self.shared_bytes = (k + 2) * n_entries * 4

    def fit(self, train_tables) -> None:
        """Fit a fixed basis on ``train_tables`` (library use; the bench uses the trainer)."""
        basis = fit_basis(train_tables)
        self.trainer = None
        self._fixed = basis

    def _basis(self, name):
        if getattr(self, "_fixed", None) is not None:
            return "fixed", self._fixed
        return self.trainer.basis_for(name)

    def share(self) -> None:
        # The reference split's basis is the same for every material and cached on disk: fit it
        # once here, and workers load it. Leave-one-out analytic bases are small, refitted in each.
        if self.trainer is not None and self.trainer.mode == "reference":
            self.trainer.basis_for("")

    def prepare(self, table: MerlTable) -> None:
        self._basis(table.name)

    def encode(self, table: MerlTable) -> Encoded:
        key, basis = self._basis(table.name)
        coeffs = basis.project(table, self.k, self.eta).astype("<f4")
        return Encoded(payload=coeffs, nbytes=int(coeffs.nbytes),
                       meta={"basis": key, "name": table.name, "training": len(basis.training)})

    def decode(self, encoded: Encoded) -> MerlTable:
        key, basis = self._basis(encoded.meta.get("name", ""))
        if key != encoded.meta.get("basis"):
            raise BrdfzError("PCA coefficients were made with another basis")
        return basis.reconstruct(np.asarray(encoded.payload, dtype=np.float64), encoded.meta.get("name", ""))

    def notes(self) -> list[str]:
        return [self.trainer.note] if self.trainer is not None and self.trainer.note else []


def _trainer(ctx) -> PcaTrainer:
    t = ctx.options.get("_pca_trainer")
    if t is None:
        t = PcaTrainer(ctx)
        ctx.options["_pca_trainer"] = t
    return t


def _pca_factory(ctx, name):
    k = int(name.rsplit("k", 1)[1])
    return PcaMethod(ctx, k, _trainer(ctx), float(ctx.options.get("pca_eta", 0.0)))


register_method("pca", _pca_factory, description=PcaMethod.description, pattern=r"pca-k\d+",
                expand=lambda ctx: [f"pca-k{k}" for k in ctx.pca_k])
