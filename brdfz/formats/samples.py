"""Sample lists: a BRDF measured at a list of direction pairs, as CSV, NPZ or JSON (docs/samples.md).

One measurement per row. Directions are given either as four angles
    theta_i, phi_i, theta_o, phi_o        (degrees; a column named with ``_rad``, e.g. ``theta_i_rad``,
                                           is in radians, ``_deg`` says degrees explicitly)
or as two unit vectors in the local frame (normal = +z)
    wi_x, wi_y, wi_z, wo_x, wo_y, wo_z
and the value as linear RGB f_r in 1/sr: ``r, g, b``. Column names are case-insensitive; other
columns are ignored. ``brdfz plan`` writes these files without ``r, g, b``: a measured file is the
plan with those three columns added.

- CSV: a header line, then one row per line, comma-separated (double quotes as in RFC 4180);
  blank lines and lines starting with ``#`` are skipped.
- NPZ: one 1-D array per column (the same names), or ``wi``/``wo``/``rgb`` arrays of shape (N, 3).
- JSON: a list of objects ``{"theta_i": 30, ..., "r": 0.1, ...}``, or ``{"samples": [...]}``.

Every problem is a :class:`~brdfz.errors.FormatError` naming the file and the line (CSV) or row
(NPZ, JSON): a missing column, a value that is not a number, NaN or infinity, an angle out of range
or a direction below the horizon, a vector that is not of unit length, a negative f_r, two rows
with the same direction pair (for an isotropic BRDF: the same theta_h, theta_d and phi_d modulo
pi, which covers swapped directions and rotations about the normal), or no rows at all.
"""

from __future__ import annotations

import csv
import io
import json
import os
import zipfile

import numpy as np

from ..brdf import Observations
from ..errors import FormatError
from ..geometry import dirs_to_rusinkiewicz

ANGLE_NAMES = ("theta_i", "phi_i", "theta_o", "phi_o")
VECTOR_NAMES = ("wi_x", "wi_y", "wi_z", "wo_x", "wo_y", "wo_z")
VALUE_NAMES = ("r", "g", "b")
EXTENSIONS = (".csv", ".npz", ".json")
UNIT_TOLERANCE = 1e-3  # | |w| - 1 | allowed for a unit vector
DUPLICATE_TOLERANCE = 1e-7  # radians: two configurations closer than this are the same
PHI_LIMIT_DEG = 720.0  # |phi| beyond this is taken for a unit mistake


def is_samples_file(path: str, head: bytes) -> bool:
    """Whether the input looks like a sample list (by extension; for stdin, by its first bytes)."""
    if path.lower().endswith(EXTENSIONS):
        return True
    if path == "-" or not os.path.splitext(path)[1]:
        h = head.lstrip()
        if head.startswith(b"PK\x03\x04"):
            return True
        if h[:1] in (b"[", b"{"):
            return True
        low = h.lower()
        return any(low.startswith(c.encode()) for c in ANGLE_NAMES + VECTOR_NAMES + ("#",))
    return False


def angles_to_vectors(theta_i, phi_i, theta_o, phi_o):
    """Radians -> (wi, wo) unit vectors (N, 3)."""
    def sph(t, p):
        st = np.sin(t)
        return np.stack([st * np.cos(p), st * np.sin(p), np.cos(t)], axis=-1)
    return sph(np.asarray(theta_i, np.float64), np.asarray(phi_i, np.float64)), \
        sph(np.asarray(theta_o, np.float64), np.asarray(phi_o, np.float64))


class _Table:
    """Parsed columns: name (lower case) -> float64 array, plus how to name row k in messages."""

    def __init__(self, path: str, columns: dict, where):
        self.path = path
        self.columns = columns
        self.where = where  # row index (0-based) -> "line 7" / "row 3"

    def fail(self, message: str, row: int | None = None):
        raise FormatError(f"{self.where(row)}: {message}" if row is not None else message, self.path)


# -- readers -------------------------------------------------------------------------------------

def _number(text: str, table_path: str, where: str, column: str) -> float:
    s = text.strip()
    try:
        v = float(s)
    except ValueError:
        shown = s if len(s) <= 40 else s[:37] + "..."
        raise FormatError(f"{where}, column {column}: {shown!r} is not a number", table_path) from None
    if not np.isfinite(v):
        raise FormatError(f"{where}, column {column}: {s} is not a finite number", table_path)
    return v


def _read_csv(path: str, data: bytes) -> _Table:
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        raise FormatError(f"not a text file (byte {e.start} is not UTF-8); expected a CSV sample list", path) from None
    header, header_line, rows, lines = None, 0, [], []
    reader = csv.reader(io.StringIO(text))
    while True:
        try:
            record = next(reader)
        except StopIteration:
            break
        except csv.Error as e:
            raise FormatError(f"line {reader.line_num}: {e}", path) from None
        lineno = reader.line_num
        fields = [f.strip() for f in record]
        if not any(fields) or fields[0].startswith("#"):
            continue
        if header is None:
            header, header_line = [f.lower() for f in fields], lineno
            seen = set()
            for name in header:
                if not name:
                    raise FormatError(f"line {lineno}: empty column name in the header", path)
                if name in seen:
                    raise FormatError(f"line {lineno}: column {name} appears twice in the header", path)
                seen.add(name)
            continue
        if len(fields) != len(header):
            raise FormatError(f"line {lineno}: {len(fields)} values, but the header (line {header_line}) "
                              f"has {len(header)} columns", path)
        rows.append(fields)
        lines.append(lineno)
    if header is None:
        raise FormatError("empty sample list (no header line)", path)
    wanted = _required(header, path, f"line {header_line}")
    cols = {}
    for name in wanted:
        c = header.index(name)
        cols[name] = np.array([_number(r[c], path, f"line {ln}", name) for r, ln in zip(rows, lines)],
                              np.float64)
    return _Table(path, cols, lambda k: f"line {lines[k]}")


def _required(header, path: str, where: str) -> list:
    """The columns to read (in a fixed order): one direction form and r, g, b."""
    names = set(header)

    def present(cands):
        return [c for c in cands if c in names]

    angle_cols = []
    for base in ANGLE_NAMES:
        found = present([base, base + "_deg", base + "_rad"])
        if len(found) > 1:
            raise FormatError(f"{where}: both {found[0]} and {found[1]} given; keep one", path)
        angle_cols.append(found[0] if found else None)
    vec_cols = present(VECTOR_NAMES)
    has_angles = any(angle_cols)
    if has_angles and vec_cols:
        raise FormatError(f"{where}: both angle columns ({', '.join(c for c in angle_cols if c)}) and vector "
                          f"columns ({', '.join(vec_cols)}) given; use one form", path)
    if vec_cols:
        missing = [c for c in VECTOR_NAMES if c not in names]
        dirs = list(VECTOR_NAMES)
    else:
        missing = [b for b, c in zip(ANGLE_NAMES, angle_cols) if c is None]
        dirs = [c for c in angle_cols if c]
        if not has_angles:
            missing = list(ANGLE_NAMES)
    missing += [c for c in VALUE_NAMES if c not in names]
    if missing:
        plural = "s" if len(missing) > 1 else ""
        hint = " (directions as theta_i,phi_i,theta_o,phi_o or wi_x..wo_z; f_r as r,g,b)" if not vec_cols else ""
        raise FormatError(f"{where}: missing column{plural} {', '.join(missing)}{hint}", path)
    return dirs + list(VALUE_NAMES)


def _read_npz(path: str, data: bytes) -> _Table:
    try:
        with np.load(io.BytesIO(data), allow_pickle=False) as z:
            arrays = {k.lower(): np.asarray(z[k]) for k in z.files}
    except (ValueError, OSError, zipfile.BadZipFile, EOFError) as e:
        raise FormatError(f"not a readable .npz sample list ({e})", path) from None
    expanded = {}
    for k, a in arrays.items():
        if k in ("wi", "wo", "rgb"):
            if a.ndim != 2 or a.shape[1] != 3:
                raise FormatError(f"array {k} must have shape (N, 3), got {a.shape}", path)
            names = [f"{k}_x", f"{k}_y", f"{k}_z"] if k != "rgb" else list(VALUE_NAMES)
            for c, nm in enumerate(names):
                if nm in arrays:
                    raise FormatError(f"both array {k} and array {nm} given; keep one", path)
                expanded[nm] = a[:, c]
        else:
            expanded[k] = a
    wanted = _required(list(expanded), path, "arrays")
    cols, n = {}, None
    for name in wanted:
        a = expanded[name]
        if a.ndim != 1:
            raise FormatError(f"array {name} must be 1-D (one value per row), got shape {a.shape}", path)
        if n is not None and a.size != n:
            raise FormatError(f"array {name} has {a.size} rows, {wanted[0]} has {n}", path)
        n = a.size
        if a.dtype.kind not in "fiu":
            raise FormatError(f"array {name} holds {a.dtype} values, not numbers", path)
        v = a.astype(np.float64)
        bad = np.flatnonzero(~np.isfinite(v))
        if bad.size:
            raise FormatError(f"row {bad[0] + 1}, column {name}: {v[bad[0]]} is not a finite number", path)
        cols[name] = v
    return _Table(path, cols, lambda k: f"row {k + 1}")


def _read_json(path: str, data: bytes) -> _Table:
    try:
        doc = json.loads(data.decode("utf-8-sig"))
    except (UnicodeDecodeError, ValueError) as e:
        raise FormatError(f"not a JSON sample list ({e})", path) from None
    rows = doc.get("samples") if isinstance(doc, dict) else doc
    if not isinstance(rows, list):
        raise FormatError('expected a list of samples, or an object with a "samples" list', path)
    lowered = []
    for k, r in enumerate(rows):
        if not isinstance(r, dict):
            raise FormatError(f"row {k + 1}: a sample must be an object of column: value, got {type(r).__name__}",
                              path)
        lowered.append({str(key).lower(): v for key, v in r.items()})
    header = list(dict.fromkeys(key for r in lowered for key in r))
    wanted = _required(header, path, "samples")
    cols = {name: np.empty(len(rows)) for name in wanted}
    for k, r in enumerate(lowered):
        for name in wanted:
            if name not in r:
                raise FormatError(f"row {k + 1}: missing {name}", path)
            v = r[name]
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                if isinstance(v, str):
                    v = _number(v, path, f"row {k + 1}", name)
                else:
                    raise FormatError(f"row {k + 1}, column {name}: {json.dumps(v)[:40]} is not a number", path)
            if not np.isfinite(v):
                raise FormatError(f"row {k + 1}, column {name}: {v} is not a finite number", path)
            cols[name][k] = float(v)
    return _Table(path, cols, lambda k: f"row {k + 1}")


# -- validation and conversion -------------------------------------------------------------------

def _directions(t: _Table):
    c = t.columns
    if all(v in c for v in VECTOR_NAMES):
        wi = np.stack([c["wi_x"], c["wi_y"], c["wi_z"]], axis=1)
        wo = np.stack([c["wo_x"], c["wo_y"], c["wo_z"]], axis=1)
        for name, w in (("wi", wi), ("wo", wo)):
            length = np.linalg.norm(w, axis=1)
            bad = np.flatnonzero(np.abs(length - 1) > UNIT_TOLERANCE)
            if bad.size:
                k = int(bad[0])
                t.fail(f"{name} = ({', '.join(f'{v:g}' for v in w[k])}) has length {length[k]:.6g}, "
                       f"not 1 (a unit vector is expected)", k)
            bad = np.flatnonzero(w[:, 2] <= 0)
            if bad.size:
                k = int(bad[0])
                t.fail(f"{name}_z = {w[k, 2]:g}: the direction is at or below the horizon (z must be > 0)", k)
        return wi / np.linalg.norm(wi, axis=1, keepdims=True), wo / np.linalg.norm(wo, axis=1, keepdims=True)
    rad = []
    for base in ANGLE_NAMES:
        name = next(x for x in (base, base + "_deg", base + "_rad") if x in c)
        v = c[name]
        in_rad = name.endswith("_rad")
        unit = "radians" if in_rad else "degrees"
        full = np.pi / 2 if in_rad else 90.0
        if base.startswith("theta"):
            bad = np.flatnonzero(v < 0)
            if bad.size:
                t.fail(f"{name} = {v[bad[0]]:g} is out of range (polar angles are 0 to {full:g} {unit})",
                       int(bad[0]))
            bad = np.flatnonzero(v >= full)
            if bad.size:
                t.fail(f"{name} = {v[bad[0]]:g} {unit}: the direction is at or below the horizon "
                       f"(polar angles must be under {full:g})", int(bad[0]))
        else:
            lim = np.radians(PHI_LIMIT_DEG) if in_rad else PHI_LIMIT_DEG
            bad = np.flatnonzero(np.abs(v) > lim)
            if bad.size:
                t.fail(f"{name} = {v[bad[0]]:g} is out of range (azimuths are -{lim:g} to {lim:g} {unit})",
                       int(bad[0]))
        rad.append(v if in_rad else np.radians(v))
    return angles_to_vectors(*rad)


def _check_values(t: _Table) -> np.ndarray:
    rgb = np.stack([t.columns[c] for c in VALUE_NAMES], axis=1)
    neg = np.argwhere(rgb < 0)
    if neg.size:
        k, ch = (int(v) for v in neg[0])
        t.fail(f"{VALUE_NAMES[ch]} = {rgb[k, ch]:g}: f_r cannot be negative", k)
    return rgb


def _check_duplicates(t: _Table, th, td, pd) -> None:
    key = np.stack([th, td, np.mod(pd, np.pi)], axis=1)
    # phi_d near pi is phi_d near 0 (reciprocity); at theta_d = 0 or theta_h = 0 phi_d is moot
    key[:, 2] = np.where(np.pi - key[:, 2] < DUPLICATE_TOLERANCE, 0.0, key[:, 2])
    key[:, 2] = np.where((key[:, 0] < DUPLICATE_TOLERANCE) | (key[:, 1] < DUPLICATE_TOLERANCE), 0.0, key[:, 2])
    q = np.round(key / DUPLICATE_TOLERANCE).astype(np.int64)
    order = np.lexsort(q.T[::-1])
    qs = q[order]
    same = np.flatnonzero(np.all(qs[1:] == qs[:-1], axis=1))
    if same.size:
        pairs = sorted((max(int(order[s]), int(order[s + 1])), min(int(order[s]), int(order[s + 1]))) for s in same)
        later, first = pairs[0]
        t.fail(f"the same direction pair as {t.where(first)} (theta_h {np.degrees(th[later]):.4f}, theta_d "
               f"{np.degrees(td[later]):.4f}, phi_d {np.degrees(np.mod(pd[later], np.pi)):.4f} degrees; for an "
               f"isotropic BRDF swapped directions and rotations about the normal are the same measurement)", later)


def read_samples(path: str, data: bytes | None = None) -> Observations:
    """A sample list (CSV, NPZ or JSON, by extension, else by content) -> Observations."""
    if data is None:
        try:
            with open(path, "rb") as f:
                data = f.read()
        except OSError as e:
            raise FormatError(f"cannot read: {e.strerror or e}", path) from None
    low = path.lower()
    if low.endswith(".npz") or (not low.endswith(EXTENSIONS) and data.startswith(b"PK\x03\x04")):
        table = _read_npz(path, data)
    elif low.endswith(".json") or (not low.endswith(EXTENSIONS) and data.lstrip()[:1] in (b"[", b"{")):
        table = _read_json(path, data)
    else:
        table = _read_csv(path, data)
    if len(table.columns["r"]) == 0:
        raise FormatError("no samples (a header but no rows)", path)
    wi, wo = _directions(table)
    rgb = _check_values(table)
    th, td, pd = dirs_to_rusinkiewicz(wi, wo)
    _check_duplicates(table, th, td, pd)
    name = os.path.splitext(os.path.basename(path))[0] if path != "-" else "stdin"
    return Observations(th, td, pd, rgb, name=name, source_format="samples")


def format_rows(columns, values: np.ndarray) -> str:
    """CSV text: a header line, then one line per row (shortest round-tripping decimal form)."""
    lines = [",".join(columns)]
    for row in np.asarray(values, np.float64):
        lines.append(",".join(_fmt(v) for v in row))
    return "\n".join(lines) + "\n"


def _fmt(v: float) -> str:
    s = repr(float(v) + 0.0)
    return s[:-2] if s.endswith(".0") else s
