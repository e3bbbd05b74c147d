"""Compact metadata of format 2.0 (spec/FORMAT.md section 9.2): error estimates as 3-byte items.

An entry whose metadata is only ``{"errors": {...}}`` with registered members whose values are
float16 numbers is stored as items ``Key u8, Value f16`` in its own record (a few bytes) instead of
JSON; a reader turns them back into the same object. :func:`compact_metadata` makes such an object
from a full one (what ``brdfz encode --metadata compact``, the default, stores).
"""

from __future__ import annotations

import struct

import numpy as np

from .layout import COMPACT_ITEM_SIZE, MAX_COMPACT_METADATA_BYTES
from .metadata import SchemaViolation, validate_metadata

# Key codes (spec table 9.2). Codes 0 and 11-255 are not assigned in 2.0: a reader skips items of
# codes it does not know (metadata is never needed to decode an entry).
COMPACT_KEYS = {
    1: "table_rmse_log",
    2: "table_mae_log",
    3: "psnr_db",
    4: "render_psnr_db",
    5: "mainnet_mapped_rmse",
    6: "hypernet_mapped_rmse",
    7: "refine_energy_ratio",
    8: "mapped_rmse",
    9: "check_psnr",
    10: "encoder_check_psnr",
}
# What compact_metadata keeps: the estimates that tell a user how good the stored entry is (not the
# diagnostics of intermediate steps: hyperNet start, refinement energy, the unrefined encoder).
TRUST_KEYS = ("table_rmse_log", "table_mae_log", "psnr_db", "render_psnr_db", "mainnet_mapped_rmse",
              "mapped_rmse", "check_psnr")
COMPACT_CODES = {v: k for k, v in COMPACT_KEYS.items()}
_ITEM = struct.Struct("<Be")


def _f16_exact(v) -> bool:
    if not isinstance(v, float) or not np.isfinite(v):
        return False
    with np.errstate(over="ignore"):
        h = np.float16(v)
    return bool(np.isfinite(h)) and float(h) == v


def is_compact(meta: dict) -> bool:
    """True if ``meta`` is stored in compact form by the canonical writer."""
    if set(meta) != {"errors"} or not isinstance(meta["errors"], dict) or not meta["errors"]:
        return False
    return all(k in COMPACT_CODES and _f16_exact(v) for k, v in meta["errors"].items())


def encode_compact(meta: dict) -> bytes:
    """Items sorted by key code (call only when :func:`is_compact`)."""
    items = sorted((COMPACT_CODES[k], v) for k, v in meta["errors"].items())
    return b"".join(_ITEM.pack(code, v) for code, v in items)


def decode_compact(raw: bytes) -> dict:
    """Items -> {"errors": {...}} (validated against the schema); SchemaViolation if malformed."""
    if not raw or len(raw) % COMPACT_ITEM_SIZE or len(raw) > MAX_COMPACT_METADATA_BYTES:
        raise SchemaViolation(f"compact metadata is {len(raw)} bytes (a multiple of {COMPACT_ITEM_SIZE}, "
                              f"1 to 255 items)")
    errors, last = {}, -1  # key 0 is a valid (unassigned, skipped) first key
    for i in range(0, len(raw), COMPACT_ITEM_SIZE):
        code, value = _ITEM.unpack_from(raw, i)
        if code <= last:
            raise SchemaViolation(f"compact metadata keys not in increasing order (key {code} after {last})")
        last = code
        if not np.isfinite(value):
            raise SchemaViolation(f"compact metadata key {code}: {value} is not a finite number")
        if code in COMPACT_KEYS:
            errors[COMPACT_KEYS[code]] = float(value)
    meta = {"errors": errors} if errors else {}
    validate_metadata(meta)
    return meta


def compact_metadata(meta: dict | None) -> dict:
    """The compact subset of a full metadata object: its ``errors`` members named in
    :data:`TRUST_KEYS`, rounded to float16 (3 significant digits are enough for an estimate); {}
    if there are none."""
    errors = (meta or {}).get("errors") or {}
    out = {}
    for k, v in errors.items():
        if k in TRUST_KEYS and isinstance(v, (int, float)) and not isinstance(v, bool) and np.isfinite(v):
            with np.errstate(over="ignore"):
                h = np.float16(v)
            if np.isfinite(h):
                out[k] = float(h)
    return {"errors": out} if out else {}
