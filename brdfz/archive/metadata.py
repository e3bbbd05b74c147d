"""Entry metadata: canonical JSON, a strict JSON parser and a small JSON Schema validator.

``METADATA_SCHEMA`` is the same document as ``spec/metadata.schema.json`` (a test checks it).
The validator implements exactly the JSON Schema 2020-12 keywords that schema uses (``type``,
``properties``, ``additionalProperties``, ``required``, ``enum``, ``items``, ``minLength``,
``maxLength``, ``pattern``, ``minimum``, ``maximum``) and ignores annotations.
"""

from __future__ import annotations

import json
import math
import re

from .layout import MAX_METADATA_BYTES, MAX_METADATA_DEPTH

METADATA_SCHEMA: dict = {
    "$schema": "https://json-schema.org/draft/2020-12/schema",
    "$id": "urn:brdfz:archive:1:metadata",
    "title": "brdfz archive entry metadata (format version 1)",
    "description": (
        "The JSON object stored in the Metadata field of an entry (spec/FORMAT.md, section "
        "'Metadata'). Every member is optional; an entry without a Metadata field has the "
        "metadata {}. Members other than those listed are not allowed: put them under 'extra'."
    ),
    "type": "object",
    "additionalProperties": False,
    "properties": {
        "source_file": {
            "description": (
                "Base name of the file the entry was made from, without folders; an empty string "
                "when there was no file (standard input)."
            ),
            "type": "string",
            "maxLength": 255,
            "examples": ["gold-metallic-paint.binary"],
        },
        "source_format": {
            "description": (
                "Format of that source. Registered values: 'merl' (MERL .binary table), 'rgl' "
                "(RGL .bsdf), 'analytic' (an analytic BRDF model), 'onnx' (a model file), "
                "'brdfz' (another entry). Others are lower-case identifiers."
            ),
            "type": "string",
            "pattern": "^[a-z0-9][a-z0-9._-]{0,31}$",
            "examples": ["merl", "rgl", "analytic"],
        },
        "description": {
            "description": "Free human-readable text.",
            "type": "string",
            "maxLength": 4096,
        },
        "encoder": {
            "description": (
                "Settings of the encoder that produced the entry. 'name' and 'version' are "
                "conventional; any other member is a setting (e.g. steps, learning_rate, seed)."
            ),
            "type": "object",
            "properties": {
                "name": {"type": "string", "maxLength": 255},
                "version": {"type": "string", "maxLength": 255},
            },
            "additionalProperties": True,
        },
        "errors": {
            "description": (
                "Error estimates of the entry against its source, as finite numbers. The listed "
                "members have fixed meanings; others are allowed if numeric."
            ),
            "type": "object",
            "properties": {
                "table_rmse_log": {
                    "description": "RMSE of log(1 + f_r cos theta_i) over valid MERL bins.",
                    "type": "number",
                    "minimum": 0,
                },
                "table_mae_log": {
                    "description": "Mean absolute error of log(1 + f_r cos theta_i) over valid bins.",
                    "type": "number",
                    "minimum": 0,
                },
                "psnr_db": {"description": "Table-space PSNR in dB.", "type": "number"},
                "render_psnr_db": {
                    "description": "Rendering PSNR in dB (environment-lit spheres).",
                    "type": "number",
                },
            },
            "additionalProperties": {"type": "number"},
        },
        "extra": {"description": "Anything else: free-form JSON."},
    },
}

_ANNOTATIONS = {"$schema", "$id", "$comment", "title", "description", "examples", "default"}
_KEYWORDS = {
    "type", "properties", "additionalProperties", "required", "enum", "items",
    "minLength", "maxLength", "pattern", "minimum", "maximum",
}


class SchemaViolation(ValueError):
    """Metadata does not match the schema (message says where and why)."""


def _type_ok(value, t: str) -> bool:
    if t == "object":
        return isinstance(value, dict)
    if t == "array":
        return isinstance(value, list)
    if t == "string":
        return isinstance(value, str)
    if t == "boolean":
        return isinstance(value, bool)
    if t == "null":
        return value is None
    if t == "number":
        return isinstance(value, (int, float)) and not isinstance(value, bool)
    if t == "integer":
        if isinstance(value, bool):
            return False
        return isinstance(value, int) or (isinstance(value, float) and value.is_integer())
    raise AssertionError(f"unknown JSON type {t!r} in schema")


def _ecma_pattern(p: str) -> re.Pattern:
    # ECMA-262 '$' (no multiline flag) matches only at the very end; Python's also before a final \n.
    if p.endswith("$") and not p.endswith("\\$"):
        p = p[:-1] + r"\Z"
    return re.compile(p)


def _where(path: str) -> str:
    return path or "(top level)"


def _validate(value, schema, path: str) -> None:
    if schema is True or schema == {}:
        return
    if schema is False:
        raise SchemaViolation(f"{_where(path)}: not allowed")
    unknown = set(schema) - _KEYWORDS - _ANNOTATIONS
    if unknown:
        raise AssertionError(f"schema uses unsupported keywords {sorted(unknown)}")
    if "type" in schema:
        types = schema["type"] if isinstance(schema["type"], list) else [schema["type"]]
        if not any(_type_ok(value, t) for t in types):
            raise SchemaViolation(f"{_where(path)}: expected {' or '.join(types)}, got {_json_type(value)}")
    if "enum" in schema and not any(_same(value, e) for e in schema["enum"]):
        raise SchemaViolation(f"{_where(path)}: must be one of {schema['enum']}")
    if isinstance(value, str):
        if "minLength" in schema and len(value) < schema["minLength"]:
            raise SchemaViolation(f"{_where(path)}: shorter than {schema['minLength']} characters")
        if "maxLength" in schema and len(value) > schema["maxLength"]:
            raise SchemaViolation(f"{_where(path)}: longer than {schema['maxLength']} characters")
        if "pattern" in schema and not _ecma_pattern(schema["pattern"]).search(value):
            raise SchemaViolation(f"{_where(path)}: does not match {schema['pattern']}")
    if _type_ok(value, "number"):
        if "minimum" in schema and value < schema["minimum"]:
            raise SchemaViolation(f"{_where(path)}: below the minimum {schema['minimum']}")
        if "maximum" in schema and value > schema["maximum"]:
            raise SchemaViolation(f"{_where(path)}: above the maximum {schema['maximum']}")
    if isinstance(value, dict):
        for key in schema.get("required", []):
            if key not in value:
                raise SchemaViolation(f"{_where(path)}: missing required member {key!r}")
        props = schema.get("properties", {})
        extra = schema.get("additionalProperties", True)
        for key in sorted(value):
            sub = f"{path}.{key}" if path else key
            if key in props:
                _validate(value[key], props[key], sub)
            elif extra is False:
                raise SchemaViolation(f"{_where(path)}: unknown member {key!r} (put it under 'extra')")
            else:
                _validate(value[key], extra, sub)
    if isinstance(value, list) and "items" in schema:
        for i, item in enumerate(value):
            _validate(item, schema["items"], f"{path}[{i}]")


def _same(a, b) -> bool:
    return type(a) is type(b) and a == b or (_type_ok(a, "number") and _type_ok(b, "number") and a == b)


def _json_type(v) -> str:
    if v is None:
        return "null"
    if isinstance(v, bool):
        return "boolean"
    if isinstance(v, int):
        return "integer"
    if isinstance(v, float):
        return "number"
    if isinstance(v, str):
        return "string"
    if isinstance(v, list):
        return "array"
    if isinstance(v, dict):
        return "object"
    return type(v).__name__


def check_json_value(value, depth: int = 1, path: str = "") -> None:
    """Only JSON types (dict with str keys, list, str, finite float, int, bool, None); objects and
    arrays nested at most 32 levels (``depth`` is the level ``value`` would be at if a container)."""
    if isinstance(value, (dict, list)) and depth > MAX_METADATA_DEPTH:
        raise SchemaViolation(f"{_where(path)}: nested deeper than {MAX_METADATA_DEPTH} levels")
    if isinstance(value, dict):
        for k, v in value.items():
            if not isinstance(k, str):
                raise SchemaViolation(f"{_where(path)}: object key {k!r} is not a string")
            _check_str(k, path)
            check_json_value(v, depth + 1, f"{path}.{k}" if path else k)
    elif isinstance(value, list):
        for i, v in enumerate(value):
            check_json_value(v, depth + 1, f"{path}[{i}]")
    elif isinstance(value, str):
        _check_str(value, path)
    elif isinstance(value, float):
        if not math.isfinite(value):
            raise SchemaViolation(f"{_where(path)}: {value} is not a finite number")
    elif value is None or isinstance(value, (bool, int)):
        pass
    else:
        raise SchemaViolation(f"{_where(path)}: {type(value).__name__} is not a JSON value")


def _check_str(s: str, path: str) -> None:
    try:
        s.encode("utf-8")
    except UnicodeEncodeError:
        raise SchemaViolation(f"{_where(path)}: string holds a lone surrogate") from None


def validate_metadata(meta) -> None:
    """Raise :class:`SchemaViolation` unless ``meta`` is a JSON object matching the schema."""
    if not isinstance(meta, dict):
        raise SchemaViolation(f"metadata must be a JSON object, got {_json_type(meta)}")
    check_json_value(meta)
    _validate(meta, METADATA_SCHEMA, "")


def encode_metadata(meta: dict) -> bytes:
    """Canonical form: b"" for {}, else UTF-8 JSON, sorted keys, no whitespace, no ASCII escaping."""
    validate_metadata(meta)
    if not meta:
        return b""
    text = json.dumps(meta, sort_keys=True, separators=(",", ":"), ensure_ascii=False, allow_nan=False)
    raw = text.encode("utf-8")
    if len(raw) > MAX_METADATA_BYTES:
        raise SchemaViolation(f"metadata is {len(raw)} bytes as JSON, the limit is {MAX_METADATA_BYTES}")
    return raw


_STRING_RE = re.compile(rb'"(?:[^"\\]|\\.)*"', re.S)


def _max_depth(raw: bytes) -> int:
    stripped = _STRING_RE.sub(b'""', raw)
    depth = best = 0
    for c in stripped.translate(None, delete=bytes(set(range(256)) - set(b"[]{}"))):
        if c in b"[{":
            depth += 1
            best = max(best, depth)
        else:
            depth -= 1
    return best


def _no_duplicates(pairs):
    out = {}
    for k, v in pairs:
        if k in out:
            raise SchemaViolation(f"duplicate object key {k!r}")
        out[k] = v
    return out


def _reject_constant(name):
    raise SchemaViolation(f"{name} is not JSON")


def _finite_float(s: str) -> float:
    v = float(s)
    if not math.isfinite(v):
        raise SchemaViolation(f"number {s[:20]} overflows binary64")
    return v


def _finite_int(s: str) -> int:
    """Integers are kept exact, but must be within binary64's finite range like every number (9.1)."""
    v = int(s)
    try:
        float(v)
    except OverflowError:
        raise SchemaViolation(f"number {s[:20]}... overflows binary64") from None
    return v


def _strict_json(raw: bytes, max_depth: int):
    try:
        text = bytes(raw).decode("utf-8")
    except UnicodeDecodeError as e:
        raise SchemaViolation(f"not valid UTF-8 ({e.reason} at byte {e.start})") from None
    if _max_depth(bytes(raw)) > max_depth:
        raise SchemaViolation(f"JSON nested deeper than {max_depth} levels")
    try:
        return json.loads(
            text, object_pairs_hook=_no_duplicates, parse_constant=_reject_constant,
            parse_float=_finite_float, parse_int=_finite_int,
        )
    except SchemaViolation:
        raise
    except (ValueError, RecursionError) as e:
        msg = e.msg if isinstance(e, json.JSONDecodeError) else str(e)
        raise SchemaViolation(f"not valid JSON ({msg[:80]})") from None


def decode_metadata(raw: bytes) -> dict:
    """Strict parse of one metadata document (already decompressed), then schema validation."""
    meta = _strict_json(raw, MAX_METADATA_DEPTH)
    validate_metadata(meta)
    return meta


def encode_metadata_list(metas) -> bytes:
    """Format 2.0's metadata block: the canonical JSON array of the entries' canonical objects."""
    parts = [encode_metadata(m) for m in metas]
    if any(not p for p in parts):
        raise SchemaViolation("an empty metadata object does not go into the metadata block")
    return b"[" + b",".join(parts) + b"]"


def decode_metadata_list(raw: bytes) -> list[dict]:
    """Strict parse of format 2.0's metadata block: a JSON array of metadata objects (the array is
    one more level: each object may nest 32 levels as in 1.0), each validated."""
    value = _strict_json(raw, MAX_METADATA_DEPTH + 1)
    if not isinstance(value, list):
        raise SchemaViolation(f"the metadata block must be a JSON array, got {_json_type(value)}")
    for i, meta in enumerate(value):
        try:
            validate_metadata(meta)
        except SchemaViolation as e:
            raise SchemaViolation(f"element [{i}]: {e}") from None
    return value
