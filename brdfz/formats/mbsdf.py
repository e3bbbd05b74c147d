"""NVIDIA MDL measured BSDF ``.mbsdf`` files (``bsdf_measurement("x.mbsdf")`` in MDL): reader and writer.
numpy only.

Layout (facts from the MDL SDK's parser and exporter, ``src/io/scene/bsdf_measurement`` and
``include/mi/neuraylib/ibsdf_isotropic_data.h``; this is an independent implementation)::

    "NVIDIA ARC MBSDF V1\\n"                  text line, exact
    any metadata lines ...                    skipped, up to the first block line
    "MBSDF_DATA_REFLECTION=\\n"               (or "MBSDF_DATA=\\n", the same meaning)
    uint32 type                               0: scalar, 1: RGB (3 floats per value)
    uint32 res_theta, uint32 res_phi          both > 0
    float32 values[res_theta][res_theta][res_phi][channels]     index (theta_in, theta_out, phi)
    "MBSDF_DATA_TRANSMISSION=\\n" + a block   optional, the same layout
    end of file

Numbers are little-endian (the SDK writes the machine's own order, x86 and ARM alike). Each
block is isotropic: ``theta_in`` and ``theta_out`` cover [0, pi/2], ``phi`` is the azimuth
difference |phi_out - phi_in| folded into [0, pi] (pi = the plane of mirror reflection).

The values are f_r (1/sr), without the cosine: the MDL runtime multiplies by cos(theta_in) itself
(libbsdf ``measured_bsdf``: ``scale * incoming.y * bsdf_measurement_evaluate(...)``, and the
albedo it precomputes weighs each value by the solid angle times cos). ``theta_in`` is the
direction light arrives from, ``theta_out`` the one it leaves along (towards the viewer).

Sample positions and interpolation: the value of index k stands for the k-th of res equal cells,
and this module puts it at the cell's centre, theta = (k + 1/2) (pi/2) / res_theta and
phi = (k + 1/2) pi / res_phi. That is how the SDK's GPU runtime looks values up (a CUDA 3-D
texture with normalized coordinates u = phi / pi, v = theta_out / (pi/2), w = theta_in / (pi/2),
trilinear filtering, which puts texel k at (k + 1/2) / res), and how its importance sampling
builds its CDFs (cell k spans [k, k + 1] steps). The SDK's CPU runtime (``mdlrt_bsdf_measurement``)
reads index k at k steps instead, half a cell off; at the default 1-degree cells that is 0.5
degrees. Both runtimes first make the table reciprocal, averaging the values at
(theta_in, theta_out, phi) and (theta_out, theta_in, phi), and scale the whole BSDF down when its
largest directional albedo exceeds 1.

:func:`read_mbsdf`/:func:`parse_mbsdf` give an :class:`Mbsdf`, whose ``observations()`` are the
reflection block at its cell centres (made reciprocal as MDL does) with MDL's trilinear lookup
as their interpolant; :func:`mbsdf_bytes` writes blocks; :func:`entry_mbsdf_bytes` tabulates a
brdfz entry.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field

import numpy as np

from ..brdf import Observations
from ..errors import FormatError, UnsupportedError
from ..geometry import dirs_to_rusinkiewicz, rusinkiewicz_to_dirs

__all__ = ["Mbsdf", "MbsdfBlock", "parse_mbsdf", "read_mbsdf", "mbsdf_bytes", "entry_mbsdf_bytes",
           "tabulate", "cell_centres", "block_directions", "DEFAULT_RES_THETA", "DEFAULT_RES_PHI"]

MAGIC = b"NVIDIA ARC MBSDF V1\n"
DATA = b"MBSDF_DATA=\n"
DATA_REFLECTION = b"MBSDF_DATA_REFLECTION=\n"
DATA_TRANSMISSION = b"MBSDF_DATA_TRANSMISSION=\n"
BLOCK_LINES = (DATA, DATA_REFLECTION, DATA_TRANSMISSION)

# What `brdfz decode --format mbsdf` writes: 1-degree cells in theta (90 over [0, pi/2]) and in phi
# (180 over [0, pi]), the MERL table's own theta_d and phi_d steps. About 17.5 MB as RGB.
DEFAULT_RES_THETA = 90
DEFAULT_RES_PHI = 180
# A block of more cells than this is refused (8,388,608: 180 x 180 x 256, half-degree theta cells,
# still fits; the default is 1,458,000). It bounds what a header can make the reader allocate and
# the encoder hold as observations (48 bytes each).
MAX_CELLS = 1 << 23

HALF_PI = np.pi / 2
_CHUNK = 1 << 18


def cell_centres(res_theta: int, res_phi: int):
    """(theta (res_theta,), phi (res_phi,)) in radians: the cell centres the values stand for."""
    theta = (np.arange(res_theta) + 0.5) * (HALF_PI / res_theta)
    phi = (np.arange(res_phi) + 0.5) * (np.pi / res_phi)
    return theta, phi


def block_directions(res_theta: int, res_phi: int, rows: slice = slice(None)):
    """Unit (w_in, w_out), each (res_theta, res_theta, res_phi, 3), of every cell in file order
    (normal +z, w_in in the xz plane at phi_in = 0, w_out at phi_out = phi); ``rows``: only those
    theta_in rows."""
    theta, phi = cell_centres(res_theta, res_phi)
    ti, to, pd = np.meshgrid(theta[rows], theta, phi, indexing="ij")
    w_in = np.stack([np.sin(ti), np.zeros_like(ti), np.cos(ti)], axis=-1)
    w_out = np.stack([np.sin(to) * np.cos(pd), np.sin(to) * np.sin(pd), np.cos(to)], axis=-1)
    return w_in, w_out


@dataclass
class MbsdfBlock:
    """One data block: ``values`` float32 (res_theta, res_theta, res_phi, channels), channels 1 or 3,
    indexed (theta_in, theta_out, phi) as in the file."""

    values: np.ndarray

    @property
    def res_theta(self) -> int:
        return self.values.shape[0]

    @property
    def res_phi(self) -> int:
        return self.values.shape[2]

    @property
    def channels(self) -> int:
        return self.values.shape[3]

    def rgb(self) -> np.ndarray:
        """float64 (res_theta, res_theta, res_phi, 3); a scalar block in all three channels."""
        v = self.values.astype(np.float64)
        return np.repeat(v, 3, axis=3) if v.shape[3] == 1 else v

    def reciprocal_rgb(self) -> np.ndarray:
        """What the MDL runtimes evaluate: the mean of the values at (i, j, k) and (j, i, k),
        negative values read as 0."""
        out = self.values.astype(np.float64)
        out += self.values.transpose(1, 0, 2, 3)
        out *= 0.5
        np.clip(out, 0.0, None, out=out)
        return np.repeat(out, 3, axis=3) if out.shape[3] == 1 else out


@dataclass
class Mbsdf:
    reflection: MbsdfBlock | None
    transmission: MbsdfBlock | None = None
    metadata: list = field(default_factory=list)  # the text lines between the magic and the first block
    name: str = ""
    path: str = "<bytes>"

    def _require_reflection(self) -> MbsdfBlock:
        if self.reflection is None:
            if self.transmission is not None:
                raise UnsupportedError("MDL .mbsdf file holds only a transmission block; brdfz encodes "
                                       "reflection (BRDFs)", self.path)
            raise FormatError("MDL .mbsdf file holds no data block", self.path)
        return self.reflection

    def observations(self) -> Observations:
        """f_r at the reflection block's cell centres (reciprocal as MDL makes it), with MDL's trilinear
        lookup as the interpolant (``eval_rusinkiewicz``)."""
        block = self._require_reflection()
        nt, np_ = block.res_theta, block.res_phi
        th, td, pd = (np.empty(nt * nt * np_) for _ in range(3))
        rows = max(1, _CHUNK // (nt * np_))  # a few theta_in rows at a time: bounded temporaries
        for s in range(0, nt, rows):
            w_in, w_out = block_directions(nt, np_, rows=slice(s, s + rows))
            sl = slice(s * nt * np_, min(s + rows, nt) * nt * np_)
            th[sl], td[sl], pd[sl] = dirs_to_rusinkiewicz(w_in.reshape(-1, 3), w_out.reshape(-1, 3))
        lookup = _Lookup(block)
        return Observations(th, td, pd, lookup.table.reshape(-1, 3), name=self.name, source_format="mbsdf",
                            interpolant=lookup.eval_rusinkiewicz)

    def eval_fr(self, w_in, w_out) -> np.ndarray:
        """f_r (N, 3) of the reflection block for unit directions (N, 3) (normal +z); 0 below the horizon."""
        return _Lookup(self._require_reflection()).eval_dirs(w_in, w_out)


class _Lookup:
    """MDL's evaluation of a block: reciprocal table, trilinear between cell centres, clamped at the
    edges (the GPU texture's clamp addressing)."""

    def __init__(self, block: MbsdfBlock):
        self.table = block.reciprocal_rgb()
        self.nt, self.np_ = block.res_theta, block.res_phi
        self.flat = self.table.reshape(-1, 3)

    def eval_angles(self, theta_in, theta_out, phi) -> np.ndarray:
        theta_in, theta_out, phi = (np.asarray(a, np.float64).ravel() for a in (theta_in, theta_out, phi))
        out = np.empty((theta_in.size, 3))
        for s in range(0, theta_in.size, _CHUNK):
            sl = slice(s, s + _CHUNK)
            out[sl] = self._chunk(theta_in[sl], theta_out[sl], phi[sl])
        return out

    def _chunk(self, ti, to, ph):
        axes = []
        for x, n, span in ((ti, self.nt, HALF_PI), (to, self.nt, HALF_PI), (ph, self.np_, np.pi)):
            u = np.clip(x / span * n - 0.5, 0.0, n - 1)
            i0 = np.minimum(np.floor(u).astype(np.int64), max(n - 2, 0))
            frac = u - i0
            i1 = np.minimum(i0 + 1, n - 1)
            axes.append((i0, i1, frac))
        (a0, a1, fa), (b0, b1, fb), (c0, c1, fc) = axes
        nt, np_ = self.nt, self.np_
        out = np.zeros((ti.size, 3))
        for ia, wa in ((a0, 1 - fa), (a1, fa)):
            for ib, wb in ((b0, 1 - fb), (b1, fb)):
                for ic, wc in ((c0, 1 - fc), (c1, fc)):
                    out += (wa * wb * wc)[:, None] * self.flat[(ia * nt + ib) * np_ + ic]
        return out

    def eval_dirs(self, w_in, w_out) -> np.ndarray:
        w_in = np.asarray(w_in, np.float64).reshape(-1, 3)
        w_out = np.asarray(w_out, np.float64).reshape(-1, 3)
        w_in = w_in / np.linalg.norm(w_in, axis=1, keepdims=True)
        w_out = w_out / np.linalg.norm(w_out, axis=1, keepdims=True)
        above = (w_in[:, 2] > 0) & (w_out[:, 2] > 0)
        out = np.zeros((w_in.shape[0], 3))
        if above.any():
            a, b = w_in[above], w_out[above]
            ti = np.arctan2(np.hypot(a[:, 0], a[:, 1]), a[:, 2])
            to = np.arctan2(np.hypot(b[:, 0], b[:, 1]), b[:, 2])
            dphi = np.arctan2(b[:, 1], b[:, 0]) - np.arctan2(a[:, 1], a[:, 0])
            phi = np.abs(np.mod(dphi + np.pi, 2 * np.pi) - np.pi)  # |difference| folded into [0, pi]
            out[above] = self.eval_angles(ti, to, phi)
        return out

    def eval_rusinkiewicz(self, theta_h, theta_d, phi_d) -> np.ndarray:
        w_in, w_out = rusinkiewicz_to_dirs(theta_h, theta_d, phi_d)
        return self.eval_dirs(w_in.reshape(-1, 3), w_out.reshape(-1, 3))


# ---------------------------------------------------------------------------------------------
# Reading
# ---------------------------------------------------------------------------------------------

def _line(data: bytes, pos: int):
    """The line at ``pos`` with its newline and the position after it; (rest, len) when none ends."""
    end = data.find(b"\n", pos)
    if end < 0:
        return data[pos:], len(data)
    return data[pos:end + 1], end + 1


def _block(data: bytes, pos: int, what: str, path: str):
    if len(data) - pos < 12:
        raise FormatError(f"truncated: the {what} block's header needs 12 bytes at offset {pos}, "
                          f"{len(data) - pos} left", path)
    kind, res_theta, res_phi = (int(x) for x in np.frombuffer(data, "<u4", 3, pos))
    if kind > 1:
        raise FormatError(f"{what} block: unknown value type {kind} (0 = scalar, 1 = RGB)", path)
    if res_theta == 0 or res_phi == 0:
        raise FormatError(f"{what} block: resolution {res_theta} x {res_phi} (theta x phi) must be positive",
                          path)
    cells = res_theta * res_theta * res_phi
    if cells > MAX_CELLS:
        raise FormatError(f"{what} block: resolution {res_theta} x {res_phi} (theta x phi) is {cells:,} cells, "
                          f"more than the {MAX_CELLS:,} brdfz reads", path)
    channels = 3 if kind == 1 else 1
    need = cells * channels * 4
    start = pos + 12
    if len(data) - start < need:
        raise FormatError(f"truncated: the {what} block ({res_theta} x {res_theta} x {res_phi} x {channels} "
                          f"float32) needs {need:,} bytes at offset {start}, {len(data) - start:,} left", path)
    values = np.frombuffer(data, "<f4", cells * channels, start).reshape(res_theta, res_theta, res_phi, channels)
    bad = ~np.isfinite(values)
    if bad.any():
        raise FormatError(f"{what} block holds {int(bad.sum())} NaN/inf values", path)
    return MbsdfBlock(values.astype(np.float32)), start + need


def parse_mbsdf(data: bytes, path: str = "<bytes>", name: str = "") -> Mbsdf:
    """Parse the bytes of an ``.mbsdf`` file; :class:`FormatError` (naming ``path``) when damaged.

    Stricter than the SDK where the SDK is lenient by accident: after the reflection block only a
    transmission block or the end of the file may follow, and nothing after the last block."""
    data = bytes(data)
    head, pos = _line(data, 0)
    if head != MAGIC:
        raise FormatError(f"not an MDL .mbsdf file: expected the line {MAGIC!r}, found {head[:32]!r}", path)
    metadata = []
    while True:
        if pos >= len(data):
            raise FormatError("MDL .mbsdf file holds no data block", path)
        line, pos = _line(data, pos)
        if line in BLOCK_LINES:
            break
        metadata.append(line.rstrip(b"\n").decode("utf-8", "replace"))
    reflection = transmission = None
    if line != DATA_TRANSMISSION:
        reflection, pos = _block(data, pos, "reflection", path)
        if pos < len(data):
            line, pos = _line(data, pos)
            if line != DATA_TRANSMISSION:
                raise FormatError(f"unexpected bytes after the reflection block at offset {pos - len(line)} "
                                  f"(expected {DATA_TRANSMISSION!r} or the end of the file)", path)
    if line == DATA_TRANSMISSION:
        transmission, pos = _block(data, pos, "transmission", path)
    if pos < len(data):
        raise FormatError(f"{len(data) - pos} unexpected bytes after the last block at offset {pos}", path)
    return Mbsdf(reflection, transmission, metadata, name=name, path=path)


def read_mbsdf(path: str) -> Mbsdf:
    try:
        with open(path, "rb") as f:
            data = f.read()
    except OSError as e:
        raise FormatError(f"cannot read: {e.strerror}", path) from None
    return parse_mbsdf(data, path=path, name=os.path.splitext(os.path.basename(path))[0])


# ---------------------------------------------------------------------------------------------
# Writing
# ---------------------------------------------------------------------------------------------

def _block_bytes(values) -> bytes:
    v = np.asarray(values, dtype=np.float32)
    if v.ndim == 3:
        v = v[..., None]
    if v.ndim != 4 or v.shape[0] != v.shape[1] or v.shape[3] not in (1, 3) or 0 in v.shape:
        raise ValueError(f"an .mbsdf block is (res_theta, res_theta, res_phi[, 1 or 3]), got {v.shape}")
    if not np.all(np.isfinite(v)):
        raise ValueError("an .mbsdf block must be finite")
    header = np.array([1 if v.shape[3] == 3 else 0, v.shape[0], v.shape[2]], "<u4").tobytes()
    return header + np.ascontiguousarray(v, "<f4").tobytes()


def mbsdf_bytes(reflection=None, transmission=None) -> bytes:
    """An ``.mbsdf`` file of f_r blocks, each (res_theta, res_theta, res_phi) scalar or (..., 3) RGB
    indexed (theta_in, theta_out, phi), in the layout the MDL SDK's own exporter writes."""
    if reflection is None and transmission is None:
        raise ValueError("an .mbsdf file needs a reflection or a transmission block")
    out = [MAGIC]
    if reflection is not None:
        out += [DATA_REFLECTION, _block_bytes(reflection)]
    if transmission is not None:
        out += [DATA_TRANSMISSION, _block_bytes(transmission)]
    return b"".join(out)


def tabulate(fn, res_theta: int = DEFAULT_RES_THETA, res_phi: int = DEFAULT_RES_PHI) -> np.ndarray:
    """float32 (res_theta, res_theta, res_phi, 3) of ``fn(w_in, w_out) -> (N, 3) f_r`` at the cell
    centres, evaluated a theta_in row at a time (bounded memory)."""
    if not (0 < res_theta and 0 < res_phi and res_theta * res_theta * res_phi <= MAX_CELLS):
        raise ValueError(f"resolution {res_theta} x {res_phi} out of range")
    out = np.empty((res_theta, res_theta, res_phi, 3), np.float32)
    rows = max(1, _CHUNK // (res_theta * res_phi))
    for s in range(0, res_theta, rows):
        w_in, w_out = block_directions(res_theta, res_phi, rows=slice(s, s + rows))
        f = np.asarray(fn(w_in.reshape(-1, 3), w_out.reshape(-1, 3)), np.float64).reshape(-1, 3)
        f = np.where(np.isfinite(f), np.clip(f, 0.0, np.finfo(np.float32).max), 0.0)
        out[s:s + rows] = f.reshape(out[s:s + rows].shape)
    return out


def entry_mbsdf_bytes(entry, model: str | None = None, progress=None,
                      res_theta: int = DEFAULT_RES_THETA, res_phi: int = DEFAULT_RES_PHI) -> bytes:
    """An RGB reflection-only ``.mbsdf`` of a brdfz entry (:class:`brdfz.api.Entry`), f_r at the cell
    centres: a mainnet entry's own network at every cell, a latent entry's decoded table interpolated
    trilinearly (as ``Entry.eval``; ``model``/``progress`` as for ``Entry.merl_table``)."""
    if entry.kind == "latent" and model is not None:
        from ..render.material import TableBrdf

        fn = TableBrdf(entry.merl_table(model=model, progress=progress), "latent", name=entry.name).eval
    else:
        if entry.kind == "latent":
            entry.merl_table(progress=progress)  # decoded once (kept on the entry), with progress
        fn = entry.eval
    return mbsdf_bytes(tabulate(fn, res_theta, res_phi))
