"""Entries of a .brdfz archive. Entries are values: their arrays are read-only copies.

Constructors validate against the spec and raise :class:`InvalidEntryError` (a ``ValueError`` and a
``BrdfzError``) so that nothing the writer accepts can be rejected by a reader.
"""

from __future__ import annotations

import hashlib
import json
import unicodedata

import numpy as np

from . import layout as L
from .errors import InvalidEntryError
from ..mainnet import param_count
from .metadata import SchemaViolation, encode_metadata
from .weights import (
    F16, I8_COLUMNS, MIXED_DTYPES, decode_weights, encode_weights, mixed_tensor_kinds, quantize_int8,
    quantize_int8_columns,
)


def name_problem(name) -> str | None:
    """Why ``name`` is not a valid entry name (spec "Entry names"), or None."""
    why = text_problem(name, L.MAX_NAME_BYTES)
    if why:
        return why
    if "\\" in name:
        return "backslash"
    if name.startswith("/"):
        return "leading '/'"
    for part in name.split("/"):
        if part in ("", ".", ".."):
            return f"path component {part!r}" if part else "empty path component"
    return None


def text_problem(s, limit: int) -> str | None:
    """Why ``s`` is not a valid model (or entry) name: UTF-8, 1..limit bytes, no control characters."""
    if not isinstance(s, str):
        return "not a string"
    try:
        raw = s.encode("utf-8")
    except UnicodeEncodeError:
        return "not encodable as UTF-8"
    if not 1 <= len(raw) <= limit:
        return f"{len(raw)} bytes long (1 to {limit} allowed)"
    for ch in s:
        if unicodedata.category(ch) == "Cc":
            return f"control character U+{ord(ch):04X}"
    return None


def _check_name(name) -> str:
    why = name_problem(name)
    if why:
        raise InvalidEntryError(f"invalid entry name {name!r}: {why}")
    return name


def _check_metadata(name, metadata) -> dict:
    metadata = {} if metadata is None else metadata
    try:
        encode_metadata(metadata)  # validates, and checks the 64 KiB limit of the JSON text
    except SchemaViolation as e:
        raise InvalidEntryError(f"entry {name!r}: invalid metadata: {e}") from None
    return json.loads(json.dumps(metadata))  # a private deep copy of plain JSON values


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=np.float32, copy=True)
    a.setflags(write=False)
    return a


class _Entry:
    kind: str = ""
    kind_code: int = 0

    def _key(self):
        raise NotImplementedError

    def __eq__(self, other):
        return type(self) is type(other) and self._key() == other._key()

    def __hash__(self):
        return hash((type(self).__name__, self.name))

    def _meta_key(self):
        return json.dumps(self.metadata, sort_keys=True)


LATENT_DTYPES = ("float32", "float16")
DEFAULT_LATENT_DTYPE = "float16"  # what `brdfz encode` stores (format 2.0; 1.0 files are float32)
CORRECTION_GAIN_OFFSET = 1  # correction kind 1: per-channel log-gain and mapped offset (6 values)
# Kind bit 2: the latent was encoded from f_r times the mean cosine (cos theta_i + cos theta_o)/2, the
# form in which the released model learned EPFL/RGL materials; the decoder divides by it (before
# any gain). Kind 2: that alone (no values); kind 3: that and the gain/offset of kind 1.
CORRECTION_MEAN_COS = 2
CORRECTION_SIZES = {CORRECTION_GAIN_OFFSET: 6, CORRECTION_MEAN_COS: 0, CORRECTION_GAIN_OFFSET | CORRECTION_MEAN_COS: 6}
# Kind bit 4: a residual network follows the values (a mainNet body, its output added to the
# decoder's mapped output). An entry holds it as ``residual``, apart from ``correction``; the stored
# Correction_Kind is the correction's kind (or 0) with this bit: 4 to 7.
CORRECTION_RESIDUAL = 4
STORED_CORRECTION_SIZES = {**CORRECTION_SIZES, CORRECTION_RESIDUAL: 0,
                           **{k | CORRECTION_RESIDUAL: n for k, n in CORRECTION_SIZES.items()}}


def _float16_exact(a, what: str, name) -> np.ndarray:
    """``a`` rounded to float16 (nearest even) and back to float32; refuses values beyond float16."""
    with np.errstate(over="ignore"):
        h = np.asarray(a, dtype=np.float32).astype(np.float16)
    if not np.all(np.isfinite(h)):
        raise InvalidEntryError(f"entry {name!r}: {what} holds a value outside the float16 range (|v| > 65504)")
    return _frozen(h.astype(np.float32))


class LatentEntry(_Entry):
    """A latent vector z (1 <= d <= 64) and the identity of the model that decodes it.

    ``model_hash`` is the model file's SHA-256 (32 bytes), or its first 16 bytes (the model ID that
    format 2.0 stores); :meth:`matches_model` compares either with a full SHA-256. ``model_name``
    may be "" (not recorded). ``dtype`` is the storage of z: "float32" or "float16" (z is rounded
    to float16 here, so the entry equals what a reader gets back). ``correction`` is None or
    ``(kind, values)``: kind 1 (:data:`CORRECTION_GAIN_OFFSET`) holds 6 float16 values v, applied
    by the decoder as y_c += v[3 + c] on the mapped output, then f_r,c *= exp(v[c]) after the
    inverse value mapping (c = R, G, B; spec/FORMAT.md section 7.1). ``residual`` is None or a
    :class:`MainnetEntry` (its name and metadata are not stored) whose network, without the ReLU
    after its last layer, is added to the decoder's mapped output at the same direction pair.
    """

    kind = "latent"
    kind_code = L.KIND_LATENT

    def __init__(self, name: str, z, model_hash: bytes, model_name: str, metadata: dict | None = None,
                 dtype: str = "float32", correction=None, residual=None):
        self.name = _check_name(name)
        z = np.asarray(z)
        if z.ndim != 1 or not 1 <= z.size <= L.MAX_LATENT_DIM:
            raise InvalidEntryError(f"entry {name!r}: latent must be a vector of 1 to {L.MAX_LATENT_DIM} values, got shape {z.shape}")
        if dtype not in LATENT_DTYPES:
            raise InvalidEntryError(f"entry {name!r}: latent dtype must be float32 or float16, got {dtype!r}")
        self.dtype = dtype
        with np.errstate(over="ignore"):
            self.z = _frozen(z)
        if not np.all(np.isfinite(self.z)):
            raise InvalidEntryError(f"entry {name!r}: latent holds NaN or infinite values (as float32)")
        if dtype == "float16":
            self.z = _float16_exact(self.z, "the latent", name)
        if not isinstance(model_hash, (bytes, bytearray)) or len(model_hash) not in (16, 32):
            raise InvalidEntryError(f"entry {name!r}: model_hash must be the model's SHA-256 (32 bytes) or its "
                                    "first 16 bytes")
        self.model_hash = bytes(model_hash)
        why = None if model_name == "" else text_problem(model_name, L.MAX_MODEL_NAME_BYTES)
        if why:
            raise InvalidEntryError(f"entry {name!r}: invalid model name {model_name!r}: {why}")
        self.model_name = model_name
        self.correction = _check_correction(name, correction)
        self.residual = _check_residual(name, residual)
        self.metadata = _check_metadata(name, metadata)

    @property
    def dim(self) -> int:
        return int(self.z.size)

    @property
    def model_id(self) -> bytes:
        """The 16-byte model ID of format 2.0: the first 16 bytes of the model's SHA-256."""
        return self.model_hash[:L.MODEL_ID_SIZE]

    def matches_model(self, sha256: bytes) -> bool:
        """True if the model whose SHA-256 is ``sha256`` (32 bytes) is the one this entry names."""
        return bytes(sha256)[:len(self.model_hash)] == self.model_hash

    def _key(self):
        corr = None if self.correction is None else (self.correction[0], self.correction[1].tobytes())
        # the model is identified by its 16-byte ID (what 2.0 stores): an entry read from a 1.0 file
        # (full SHA-256) equals the same entry written to and read from 2.0
        res = None if self.residual is None else (self.residual.dtype, self.residual.widths,
                                                  self.residual.quantized_bytes)
        return (self.name, self.z.tobytes(), self.model_id, self.model_name, self.dtype, corr, res,
                self._meta_key())

    @property
    def residual_layers(self):
        """The float32 layers of the residual network (as a reader gets them back), or None."""
        return None if self.residual is None else self.residual.layers

    @property
    def stored_correction_kind(self) -> int:
        """Correction_Kind as stored: the correction's kind (0 without one), plus 4 with a residual."""
        kind = 0 if self.correction is None else self.correction[0]
        return kind | (CORRECTION_RESIDUAL if self.residual is not None else 0)

    def __repr__(self):
        extra = "" if self.correction is None else f", correction kind {self.correction[0]}"
        if self.residual is not None:
            extra += f", residual {'-'.join(map(str, self.residual.widths))} {self.residual.dtype}"
        return f"LatentEntry({self.name!r}, d={self.dim} {self.dtype}, model={self.model_name or self.model_hash.hex()[:12]!r}{extra})"


def _check_correction(name, correction):
    if correction is None:
        return None
    try:
        kind, values = correction
    except (TypeError, ValueError):
        raise InvalidEntryError(f"entry {name!r}: correction must be None or (kind, values)") from None
    if not isinstance(kind, (int, np.integer)) or not 1 <= int(kind) <= 255:
        raise InvalidEntryError(f"entry {name!r}: correction kind must be 1 to 255, got {kind!r}")
    kind = int(kind)
    if kind not in CORRECTION_SIZES:
        raise InvalidEntryError(f"entry {name!r}: unknown correction kind {kind} (known: {sorted(CORRECTION_SIZES)})")
    v = np.asarray(values)
    if v.ndim != 1 or v.size != CORRECTION_SIZES[kind]:
        raise InvalidEntryError(f"entry {name!r}: correction kind {kind} needs {CORRECTION_SIZES[kind]} values, got shape {v.shape}")
    with np.errstate(over="ignore"):
        if not np.all(np.isfinite(v.astype(np.float32))):
            raise InvalidEntryError(f"entry {name!r}: correction holds NaN or infinite values")
    return kind, _float16_exact(v, "the correction", name)


def _check_residual(name, residual):
    if residual is None:
        return None
    if not isinstance(residual, MainnetEntry):
        raise InvalidEntryError(f"entry {name!r}: residual must be None or a MainnetEntry")
    # kept as a reader gets it back: the stored (rounded) weights, the entry's name, no metadata
    return MainnetEntry._from_payload(name, residual.widths, residual.dtype, residual.quantized_bytes, None)


class MainnetEntry(_Entry):
    """A standalone per-BRDF mainNet: layers [(W (in, out), b (out,)), ...] float32 and a storage dtype.

    ``layers`` keeps the float32 values given; the writer stores them as ``dtype`` (float16 rounding
    or per-tensor int8 quantization). An entry read from a file holds the dequantized values, and
    writing it again reproduces the stored weights byte for byte.
    """

    kind = "mainnet"
    kind_code = L.KIND_MAINNET

    def __init__(self, name: str, layers, dtype: str = "float32", metadata: dict | None = None, *,
                 _payload: bytes | None = None):
        self.name = _check_name(name)
        if dtype not in L.DTYPE_CODES:
            raise InvalidEntryError(f"entry {name!r}: dtype must be one of {sorted(L.DTYPE_CODES)}, got {dtype!r}")
        self.dtype = dtype
        layers = list(layers)
        if not 1 <= len(layers) <= L.MAX_LAYERS:
            raise InvalidEntryError(f"entry {name!r}: a mainNet has 1 to {L.MAX_LAYERS} layers, got {len(layers)}")
        frozen = []
        widths = []
        for i, layer in enumerate(layers):
            try:
                W, b = layer
            except (TypeError, ValueError):
                raise InvalidEntryError(f"entry {name!r}: layer {i} is not a (W, b) pair") from None
            W, b = np.asarray(W), np.asarray(b)
            if W.ndim != 2 or b.ndim != 1 or W.shape[1] != b.shape[0]:
                raise InvalidEntryError(f"entry {name!r}: layer {i}: W must be (in, out) and b (out,), got {W.shape} and {b.shape}")
            if widths and W.shape[0] != widths[-1]:
                raise InvalidEntryError(f"entry {name!r}: layer {i} takes {W.shape[0]} inputs, the previous layer gives {widths[-1]}")
            if not widths:
                widths.append(int(W.shape[0]))
            widths.append(int(W.shape[1]))
            with np.errstate(over="ignore"):
                W, b = _frozen(W), _frozen(b)
            if not (np.all(np.isfinite(W)) and np.all(np.isfinite(b))):
                raise InvalidEntryError(f"entry {name!r}: layer {i} holds NaN or infinite weights (as float32)")
            frozen.append((W, b))
        self.widths = tuple(widths)
        problem = widths_problem(self.widths)
        if problem:
            raise InvalidEntryError(f"entry {name!r}: {problem}")
        self.layers = frozen
        self.metadata = _check_metadata(name, metadata)
        self._payload = _payload  # the reader's stored payload (already validated), kept verbatim
        try:
            self.quantized_bytes  # noqa: B018 (validates float16 range now, not at write time)
        except ValueError as e:
            raise InvalidEntryError(f"entry {name!r}: {e}") from None

    @classmethod
    def _from_payload(cls, name, widths, dtype, payload: bytes, metadata) -> "MainnetEntry":
        """Reader: payload already validated. Keeps it so that a rewrite stores the same weights."""
        return cls(name, decode_weights(payload, widths, dtype), dtype, metadata, _payload=bytes(payload))

    @property
    def n_params(self) -> int:
        return param_count(self.widths)

    @property
    def quantized_bytes(self) -> bytes:
        """The uncompressed weight payload as stored (spec section "mainnet entries")."""
        if self._payload is None:
            self._payload = encode_weights(self.layers, self.dtype)
        return self._payload

    @property
    def quantized(self) -> list[dict]:
        """Per tensor, in storage order: {"tensor": "W1"|"b1"|..., "shape", "values" (stored dtype),
        "scale" (int8: one float32 per tensor; the int8 tensors of mixed and mixed8: float16, per column
        of a matrix or one for a bias)}."""
        out = []
        for i, (W, b) in enumerate(self.stored_layers()):
            for label, t in ((f"W{i + 1}", W), (f"b{i + 1}", b)):
                item = {"tensor": label, "shape": t.shape}
                if self.dtype == "int8":
                    item["scale"], item["values"] = quantize_int8(t)
                elif self.dtype in MIXED_DTYPES:
                    kind = mixed_tensor_kinds(self.dtype, i, len(self.widths) - 1)[t.ndim == 1]
                    if kind == F16:
                        item["values"] = t.astype("float16")
                    elif kind == I8_COLUMNS:
                        item["scale"], item["values"] = quantize_int8_columns(t)
                    else:
                        scale, q = quantize_int8_columns(t.reshape(-1, 1))
                        item["scale"], item["values"] = scale[0], q.reshape(t.shape)
                else:
                    item["values"] = t.astype(self.dtype)
                out.append(item)
        return out

    def stored_layers(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """The float32 values a reader will get back (after float16 rounding / int8 quantization)."""
        return decode_weights(self.quantized_bytes, self.widths, self.dtype)

    def dequantized(self) -> "MainnetEntry":
        """This entry as a reader will see it (layers = stored_layers())."""
        return MainnetEntry._from_payload(self.name, self.widths, self.dtype, self.quantized_bytes, self.metadata)

    def _key(self):
        return (self.name, self.dtype, self.widths, self.quantized_bytes, self._meta_key())

    def __repr__(self):
        return f"MainnetEntry({self.name!r}, {'-'.join(map(str, self.widths))}, {self.dtype})"


def widths_problem(widths) -> str | None:
    if not 2 <= len(widths) <= L.MAX_LAYERS + 1:
        return f"a mainNet has 1 to {L.MAX_LAYERS} layers, got {len(widths) - 1}"
    if widths[0] != 4 or widths[-1] != 3:
        return f"mainNet widths must start with 4 and end with 3, got {list(widths)}"
    if any(not 1 <= w <= L.MAX_WIDTH for w in widths):
        return f"mainNet layer widths must be 1 to {L.MAX_WIDTH}, got {list(widths)}"
    n = param_count(widths)
    if n > L.MAX_PARAMS:
        return f"mainNet has {n} parameters, the limit is {L.MAX_PARAMS}"
    return None


class ModelEntry(_Entry):
    """An embedded decoder model (ONNX bytes). Latent entries refer to it by ``sha256``."""

    kind = "model"
    kind_code = L.KIND_MODEL

    def __init__(self, name: str, onnx_bytes: bytes, metadata: dict | None = None):
        self.name = _check_name(name)
        if not isinstance(onnx_bytes, (bytes, bytearray, memoryview)):
            raise InvalidEntryError(f"entry {name!r}: onnx_bytes must be bytes")
        self.onnx_bytes = bytes(onnx_bytes)
        if not 1 <= len(self.onnx_bytes) <= L.MAX_MODEL_BYTES:
            raise InvalidEntryError(f"entry {name!r}: model is {len(self.onnx_bytes)} bytes (1 to {L.MAX_MODEL_BYTES} allowed)")
        self.sha256 = hashlib.sha256(self.onnx_bytes).digest()
        self.metadata = _check_metadata(name, metadata)
        self._frame: bytes | None = None  # compressed form (cache; reused as read from a file)

    @property
    def sha256_hex(self) -> str:
        return self.sha256.hex()

    def _key(self):
        return (self.name, self.sha256, self._meta_key())

    def __repr__(self):
        return f"ModelEntry({self.name!r}, {len(self.onnx_bytes)} bytes, sha256 {self.sha256_hex[:12]}...)"


class UnknownEntry(_Entry):
    """An entry of a kind this reader does not know, flagged Optional: skipped but kept verbatim."""

    kind = "unknown"

    def __init__(self, name: str, kind_code: int, body: bytes, metadata: dict | None = None):
        self.name = _check_name(name)
        if not isinstance(kind_code, int) or kind_code in L.KIND_NAMES or not 1 <= kind_code <= 255:
            raise InvalidEntryError(f"entry {name!r}: unknown-kind code must be 4..255, got {kind_code!r}")
        self.kind_code = kind_code
        self.body = bytes(body)
        if len(self.body) > L.MAX_BODY_BYTES:
            raise InvalidEntryError(f"entry {name!r}: body is {len(self.body)} bytes, the limit is {L.MAX_BODY_BYTES}")
        self.metadata = _check_metadata(name, metadata)

    def _key(self):
        return (self.name, self.kind_code, self.body, self._meta_key())

    def __repr__(self):
        return f"UnknownEntry({self.name!r}, kind {self.kind_code}, {len(self.body)} bytes)"


ENTRY_TYPES = (LatentEntry, MainnetEntry, ModelEntry, UnknownEntry)
