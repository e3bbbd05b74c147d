#!/usr/bin/env python3
"""Regenerate the test vectors of spec/FORMAT.md (deterministic: same code, same bytes).

    python spec/vectors/make_vectors.py            # rewrite spec/vectors/{golden,malformed}/ and the manifests
    python spec/vectors/make_vectors.py --out DIR  # write elsewhere (tests compare with the committed files)

Golden files are written by brdfz's own writer (``brdfz.archive``); their expected contents
(``golden/NAME.json``) are computed from the inputs given here, not by reading the files back.
Malformed files are assembled byte by byte with the small raw builder below, so that each one
carries exactly one defect; ``malformed.json`` gives the error category (spec section "Errors")
and a substring of brdfz's message. The zstd bytes of compressed fields depend on the zstd
library version recorded in ``golden/manifest.json``; readers must not depend on them.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import struct
import sys
import types
import zlib

import numpy as np
import zstandard as zstd

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.dirname(os.path.dirname(HERE)))  # the repository root, for brdfz
sys.path.insert(0, HERE)  # vectors_v2

from brdfz.archive import Archive, LatentEntry, MainnetEntry, ModelEntry, UnknownEntry  # noqa: E402
from brdfz.archive.frames import compress  # noqa: E402
from brdfz.archive.v1 import encode_archive_v1, encode_entry_v1  # noqa: E402
from brdfz.archive.weights import quantize_int8  # noqa: E402
from brdfz.mainnet import random_layers  # noqa: E402
import exact_eval  # noqa: E402
import vectors_v2  # noqa: E402

MAGIC = b"\x9eBRZ\r\n\x1a\n"
u8, u16, u32 = (lambda v: struct.pack("<B", v)), (lambda v: struct.pack("<H", v)), (lambda v: struct.pack("<I", v))

# ------------------------------------------------------------------------------- shared inputs

PLACEHOLDER_MODEL = (
    b"brdfz test vector: placeholder bytes standing for an ONNX decoder; not a real model.\n" * 3
)
MODEL_SHA = hashlib.sha256(PLACEHOLDER_MODEL).digest()
MODEL_NAME = "brdfz-np-7d-v1"
EXTERNAL_SHA = hashlib.sha256(b"an external model that is not embedded").digest()

Z_GOLD = np.array([0.8125, -1.5, 0.0, 2.25, -0.375, 1e-3, -3.0], dtype=np.float32)
Z_BLUE = np.array([-0.25, 0.5, 1.75, -2.0, 0.125, 0.0625, 1.0], dtype=np.float32)
Z_RED = np.array([1.0, 2.0, 3.0], dtype=np.float32)  # a 3-D latent of another model

META_GOLD = {
    "source_file": "gold-metallic-paint.binary",
    "source_format": "merl",
    "encoder": {"name": "brdfz", "version": "0.1.0", "steps": 200, "context": "full-table"},
    "errors": {"table_rmse_log": 0.0123, "psnr_db": 41.5},
}
META_BLUE = {  # large enough that the writer stores it zstd-compressed
    "source_file": "blue-acrylic.binary",
    "source_format": "merl",
    "description": "Blue acrylic. " * 12,
    "encoder": {"name": "brdfz", "version": "0.1.0", "steps": 200},
    "errors": {"table_rmse_log": 0.021, "psnr_db": 38.25, "render_psnr_db": 47.0},
    "extra": {"tags": ["plastic", "blue", "glossy"], "note": "metadata stored as a zstd frame"},
}

EVAL_ANGLES = [  # (theta_h, theta_d, phi_d), radians
    [0.0, 0.0, 0.0],
    [0.1, 0.2, 0.3],
    [0.5, 1.0, 1.5],
    [0.02, 0.7, 0.2],
    [1.2, 0.3, 2.5],
    [1.2, 1.0, 0.0],  # below the horizon: cos theta_i < 0, so f_r = 0
]


def golden_layers(widths, seed):
    layers = random_layers(widths, seed=seed)
    W, b = layers[-1]
    layers[-1] = (W * np.float32(0.5), np.array([1.5, 1.25, 1.0], dtype=np.float32)[: b.size])
    return layers


# ------------------------------------------------------------------------------ raw builder


def record(kind, name, body=b"", meta=b"", flags=0, *, nlen=None, mlen=None, blen=None):
    name = name.encode("utf-8") if isinstance(name, str) else name
    head = u8(kind) + u8(flags) + u8(len(name) if nlen is None else nlen)
    head += u32(len(meta) if mlen is None else mlen) + u32(len(body) if blen is None else blen)
    return head + name + meta + body


def archive(records, *, major=1, minor=0, hflags=0, count=None, tail=b""):
    """File header + records, every check value computed as the spec says (running CRC-32)."""
    head = MAGIC + u8(major) + u8(minor) + u16(hflags) + u32(len(records) if count is None else count)
    crc = zlib.crc32(head)
    out = [head, u32(crc)]
    for r in records:
        crc = zlib.crc32(r, crc)
        out += [r, u32(crc)]
    return b"".join(out) + tail


def latent_body(z=Z_GOLD, sha=MODEL_SHA, mname=MODEL_NAME, *, d=None):
    mname = mname.encode("utf-8") if isinstance(mname, str) else mname
    z = np.asarray(z, dtype="<f4")
    return u8(z.size if d is None else d) + u8(len(mname)) + sha + mname + z.tobytes()


def mainnet_body(widths, payload, *, arch=1, dtype=3, frame=None, nlayers=None):
    head = u8(arch) + u8(dtype) + u8(len(widths) - 1 if nlayers is None else nlayers)
    head += b"".join(u16(w) for w in widths)
    return head + (compress(payload) if frame is None else frame)


def model_body(model=PLACEHOLDER_MODEL, *, fmt=1, sha=None, frame=None):
    sha = hashlib.sha256(model).digest() if sha is None else sha
    return u8(fmt) + sha + (compress(model) if frame is None else frame)


def frame_header(content_size, *, checksum=True, window_exp=None, dict_id=None):
    """A zstd frame header alone (no blocks): enough for pass 1, which must reject first."""
    fhd = (0x04 if checksum else 0) | (2 << 6)  # 4-byte Frame_Content_Size
    out = b""
    if window_exp is None:  # single segment: Window_Size = Frame_Content_Size
        fhd |= 0x20
    else:  # Window_Descriptor: Window_Size = 2^(10 + exponent)
        out += u8(window_exp << 3)
    fcs = u32(content_size)
    if dict_id is not None:
        fhd |= 0x01
        out += u8(dict_id)
    return b"\x28\xb5\x2f\xfd" + u8(fhd) + out + fcs


def int8_payload(widths, seed=3, patch=None):
    """A valid int8 payload (scales then q), optionally patched at (offset, bytes)."""
    layers = golden_layers(widths, seed)
    tensors = [t for W, b in layers for t in (W, b)]
    pairs = [quantize_int8(t) for t in tensors]
    data = bytearray(np.array([s for s, _ in pairs], dtype="<f4").tobytes())
    for _, q in pairs:
        data += q.astype(np.int8).tobytes()
    if patch:
        off, val = patch
        data[off:off + len(val)] = val
    return bytes(data)


# --------------------------------------------------------------------------- golden vectors


def _floats(a):
    return [float(v) for v in np.asarray(a, dtype=np.float32).ravel()]


def _nested(a):
    a = np.asarray(a, dtype=np.float32)
    return [_floats(row) for row in a] if a.ndim == 2 else _floats(a)


def expected_entry(e, version="1.0"):
    d = {"name": e.name, "kind": e.kind, "metadata": e.metadata}
    if isinstance(e, LatentEntry) and version == "1.0":
        d.update(dim=e.dim, z=_floats(e.z), z_le_hex=e.z.astype("<f4").tobytes().hex(),
                 model_sha256=e.model_hash.hex(), model_name=e.model_name)
    elif isinstance(e, LatentEntry):  # 2.0: z as float32 values (exact), the 16-byte model ID
        d.update(dim=e.dim, dtype=e.dtype, z=_floats(e.z), z_le_hex=e.z.astype("<f4").tobytes().hex(),
                 model_id=e.model_id.hex(), model_name=e.model_name,
                 correction=None if e.correction is None else {"kind": e.correction[0],
                                                              "values": _floats(e.correction[1])})
        if e.residual is not None:
            r = e.residual
            d["residual"] = {"dtype": r.dtype, "widths": list(r.widths), "params": r.n_params,
                             "payload_sha256": hashlib.sha256(r.quantized_bytes).hexdigest(),
                             "layers": [{"W": _nested(W), "b": _floats(b)} for W, b in r.stored_layers()],
                             "eval": exact_eval.residual_eval_at(r.stored_layers(), EVAL_ANGLES)}
    elif isinstance(e, MainnetEntry):
        d.update(dtype=e.dtype, widths=list(e.widths), params=e.n_params,
                 payload_sha256=hashlib.sha256(e.quantized_bytes).hexdigest())
        layers = e.stored_layers()
        if e.dtype == "int8":  # compact and exact: value = float32(scale) * q
            d["layers"] = []
            for W, b in e.layers:
                (sw, qw), (sb, qb) = quantize_int8(W), quantize_int8(b)
                d["layers"].append({"W_scale": float(sw), "W_q": qw.tolist(), "b_scale": float(sb), "b_q": qb.tolist()})
        else:
            d["layers"] = [{"W": _nested(W), "b": _floats(b)} for W, b in layers]
        d["eval"] = exact_eval.eval_at(layers, EVAL_ANGLES)
    elif isinstance(e, ModelEntry):
        d.update(format="onnx", sha256=e.sha256_hex, model_bytes=len(e.onnx_bytes),
                 content_hex=e.onnx_bytes.hex() if len(e.onnx_bytes) <= 1024 else None)
    elif isinstance(e, UnknownEntry):
        d.update(kind_code=e.kind_code, body_hex=e.body.hex())
    return d


def golden():
    """name -> (bytes, expected json, description)."""
    out = {}

    def add(name, entries, desc, data=None, canonical=True, skipped=(), version="1.0"):
        arc = Archive(entries)
        if data is not None:
            raw = data
        else:
            raw = encode_archive_v1(entries) if version == "1.0" else arc.to_bytes()
        exp = {
            "description": desc,
            "format_version": version,
            "canonical": canonical,  # re-encoding the entries (writer of this version) gives these bytes
            "file_bytes": len(raw),
            "entries": [expected_entry(e, version) for e in entries if not isinstance(e, UnknownEntry)],
            "skipped": list(skipped),
        }
        if canonical:
            exp["entry_sizes"] = (
                [len(encode_entry_v1(e)) + 4 for e in entries] if version == "1.0" else arc.entry_sizes())
        out[name] = (raw, exp, desc)

    add("empty", [], "an archive with no entries (20 bytes: the file header)")
    gold = LatentEntry("gold-metallic-paint", Z_GOLD, MODEL_SHA, MODEL_NAME, META_GOLD)
    add("latent", [gold], "one 7-D latent entry; its metadata (197 bytes of JSON) is stored as a shorter zstd frame; its model is not embedded")
    add("latent-no-metadata", [LatentEntry("g", Z_GOLD, MODEL_SHA, MODEL_NAME)],
        "the smallest useful latent entry: 1-byte name, no metadata")
    w_def = (4, 16, 32, 32, 16, 3)
    add("mainnet-int8", [MainnetEntry("gold-metallic-paint", golden_layers(w_def, 1), "int8")],
        "the default mainNet 4-16-32-32-16-3 (2,259 parameters), int8 weights, no metadata")
    add("mainnet-float16", [MainnetEntry("m16", golden_layers((4, 8, 3), 2), "float16", {"source_format": "analytic"})],
        "a small float16 mainNet 4-8-3")
    add("mainnet-float32", [MainnetEntry("m32", golden_layers((4, 6, 5, 3), 4), "float32")],
        "a small float32 mainNet 4-6-5-3")
    model = ModelEntry(MODEL_NAME, PLACEHOLDER_MODEL, {"source_format": "onnx", "source_file": "np_decoder.onnx"})
    blue = LatentEntry("blue-acrylic", Z_BLUE, MODEL_SHA, MODEL_NAME, META_BLUE)
    red = LatentEntry("materials/red", Z_RED, EXTERNAL_SHA, "another-model-3d-v2", {"source_format": "rgl"})
    small = MainnetEntry("blue-acrylic.mlp", golden_layers((4, 8, 8, 3), 5), "int8")
    add("library", [model, gold, blue, red, small],
        "a library: an embedded (placeholder) model, two latents that use it, one 3-D latent of a model "
        "that is not embedded (short metadata, stored as raw JSON), one int8 mainNet without metadata")
    unk = UnknownEntry("future-thing", 200, b"\x01\x02\x03 opaque body of a later kind", {"extra": {"x": 1}})
    add("unknown-optional-kind", [gold, unk],
        "entry #1 has kind 200 (unknown) with the Optional flag: a reader skips it and returns entry #0 only",
        skipped=[{"index": 1, "name": "future-thing", "kind": 200}])
    # the same content as "latent" with unused bits set and a later minor version: still readable
    rec = record(1, gold.name, latent_body(), json.dumps(META_GOLD, sort_keys=True, separators=(",", ":")).encode(),
                 flags=0x0C | 0x01)
    add("unused-bits", [gold], "as 'latent' but with file-header unused bits 0x00A5, entry unused bits 0x0C and the "
        "Optional flag on a known kind: a reader ignores all three (re-encoding clears them)",
        data=archive([rec], hflags=0x00A5), canonical=False)
    rec = record(1, gold.name, latent_body(), json.dumps(META_GOLD, sort_keys=True, separators=(",", ":")).encode())
    add("minor-version", [gold], "as 'latent' but Version_Minor = 9: a 1.0 reader reads any 1.x file",
        data=archive([rec], minor=9), canonical=False)
    meta_ws = b'{ "source_format" : "merl",\n  "errors": {"psnr_db": 4.15E1} }'
    add("noncanonical-metadata", [LatentEntry("g", Z_GOLD, MODEL_SHA, MODEL_NAME, {"source_format": "merl", "errors": {"psnr_db": 41.5}})],
        "valid but non-canonical metadata JSON (whitespace, exponent): readers accept it",
        data=archive([record(1, "g", latent_body(), meta_ws)]), canonical=False)
    vectors_v2.golden_v2(add, types.SimpleNamespace(**globals()))
    return out


# ------------------------------------------------------------------------- malformed vectors


def malformed():
    """name -> (bytes, category, message substring, description)."""
    out = {}
    lat = record(1, "g", latent_body())
    base = archive([lat])  # a valid 112-byte file: header 20, entry 11 + 1 + 76 + 4
    w = (4, 8, 3)
    net = record(2, "m", mainnet_body(w, int8_payload(w)))
    base2 = archive([lat, net])

    def add(name, data, cat, msg, desc):
        assert name not in out, name
        out[name] = (data, cat, msg, desc)

    def flip(data, off, mask=0x01):
        b = bytearray(data)
        b[off] ^= mask
        return bytes(b)

    # -- file level
    add("empty-file", b"", "truncated", "truncated file header", "0 bytes")
    add("magic-only", MAGIC[:5], "truncated", "truncated file header", "the first 5 bytes of the magic")
    add("header-cut", base[:15], "truncated", "truncated file header", "the first 15 bytes of a valid file")
    add("bad-magic-png", b"\x89PNG\r\n\x1a\n" + base[8:], "bad_magic", "not a brdfz archive", "a PNG signature")
    add("bad-magic-zstd", compress(base), "bad_magic", "not a brdfz archive", "a zstd-compressed archive")
    add("bad-magic-text", b"hello, world\n", "bad_magic", "not a brdfz archive", "a text file")
    add("magic-flipped", flip(base, 0, 0x80), "bad_magic", "not a brdfz archive", "high bit of byte 0 cleared (7-bit transfer)")
    add("magic-crlf", base[:4] + b"\r\r\n" + base[6:], "bad_magic", "not a brdfz archive", "CR LF turned into CR CR LF")
    add("version-0.9", archive([lat], major=0, minor=9), "unsupported_version", "unsupported version 0.9", "Version_Major = 0")
    add("version-255.255", archive([lat], major=255, minor=255), "unsupported_version", "unsupported version 255.255", "Version_Major = 255")
    add("header-check-flipped", flip(base, 16), "checksum", "file header checksum mismatch", "one bit of Header_Check flipped")
    add("header-count-flipped", flip(base, 13), "checksum", "file header checksum mismatch",
        "one bit of Entry_Count flipped, Header_Check left as is")
    add("header-unused-bit-flipped", flip(base, 10), "checksum", "file header checksum mismatch",
        "an unused header flag bit flipped after the check was computed (unused bits are still covered)")
    add("header-reserved-bit", archive([lat], hflags=0x0100), "reserved_bit", "reserved bit set in the file header",
        "Header_Flags bit 8 set, Header_Check recomputed")
    add("header-reserved-bit-15", archive([lat], hflags=0x8000), "reserved_bit", "reserved bit set in the file header",
        "Header_Flags bit 15 set, Header_Check recomputed")
    add("count-oversized", archive([lat], count=0xFFFFFFFF), "limit", "entry count 4294967295 exceeds the limit",
        "Entry_Count = 2^32 - 1 (checked before anything is allocated)")
    add("count-over-limit", archive([lat], count=65537), "limit", "entry count 65537 exceeds the limit", "Entry_Count = 65,537")
    add("count-lying-more", archive([lat], count=2), "truncated", "truncated", "Entry_Count = 2 for a file with 1 entry")
    add("count-lying-less", archive([lat, net], count=1), "trailing_data", "trailing bytes after the last entry",
        "Entry_Count = 1 for a file with 2 entries")
    add("trailing-garbage", base + b"\x00", "trailing_data", "1 trailing bytes after the last entry", "one 0x00 byte after the last entry")
    add("two-archives-concatenated", base + base, "trailing_data", "trailing bytes after the last entry",
        "two valid archives back to back")
    # -- entry header, lengths, checks
    add("entry-cut", base[:40], "truncated", "truncated", "the file cut inside the entry")
    add("entry-header-cut", base[:25], "truncated", "cannot hold them", "the file cut inside the entry header")
    add("entry-header-cut-2", base2[:20 + len(lat) + 4 + 8], "truncated", "entry header needs 11 bytes",
        "the file cut inside the header of the second entry")
    add("check-cut", base[:-1], "truncated", "truncated", "the last byte (of the Entry_Check) missing")
    add("last-entry-missing", base2[:len(base2) - len(net) - 4], "truncated", "truncated",
        "Entry_Count = 2 but the second entry is cut off entirely")
    add("entry-check-flipped", flip(base, len(base) - 2), "checksum", "entry checksum mismatch", "one bit of Entry_Check flipped")
    add("payload-byte-flipped", flip(base2, len(base2) - 10), "checksum", "entry #1 (byte", "one bit in the mainNet's zstd frame flipped")
    add("latent-byte-flipped", flip(base, 100), "checksum", "entry #0 (byte 20): entry checksum mismatch", "one bit of the latent vector flipped")
    add("hash-byte-flipped", flip(base, 60), "checksum", "entry checksum mismatch", "one bit of the model hash flipped")
    add("name-byte-flipped", flip(base, 31), "checksum", "entry checksum mismatch", "one bit of the name flipped")
    first = 20 + len(lat) + 4  # end of entry #0 in base2
    swapped = base2[:20] + base2[first:] + base2[20:first]
    add("entries-swapped", swapped, "checksum", "entry checksum mismatch",
        "two valid entries in swapped order, each keeping its own bytes: the running CRC catches the reordering")
    add("body-length-past-eof", archive([record(1, "g", latent_body(), blen=1000)]), "truncated", "truncated",
        "Body_Length = 1,000 in a 112-byte file")
    add("body-length-short", archive([record(1, "g", latent_body(), blen=len(latent_body()) - 1)]), "checksum", "entry checksum mismatch",
        "Body_Length one byte short: the check is read at the wrong place")
    add("name-length-lying", archive([record(1, "g", latent_body(), nlen=5)]), "truncated", "truncated",
        "Name_Length = 5 for a 1-byte name: the entry would end past the end of the file")
    add("metadata-length-oversized", archive([record(1, "g", latent_body(), mlen=65537)]), "limit",
        "Metadata_Length 65537 exceeds the limit", "Metadata_Length = 65,537")
    add("metadata-length-huge", archive([record(1, "g", latent_body(), mlen=0xFFFFFFFF)]), "limit",
        "Metadata_Length 4294967295 exceeds the limit", "Metadata_Length = 2^32 - 1")
    add("body-length-oversized", archive([record(1, "g", latent_body(), blen=0xFFFFFFF0)]), "limit",
        "Body_Length 4294967280 exceeds the limit", "Body_Length near 2^32")
    add("entry-reserved-bit", archive([record(1, "g", latent_body(), flags=0x10)]), "reserved_bit",
        "reserved bit set in the entry flags", "Entry_Flags bit 4 set, check recomputed")
    add("entry-reserved-bit-7", archive([record(200, "x", b"abc", flags=0x81)]), "reserved_bit",
        "reserved bit set in the entry flags", "Entry_Flags bit 7 on an optional unknown entry")
    # -- names
    add("name-empty", archive([record(1, "", latent_body())]), "invalid_field", "invalid entry name", "Name_Length = 0")
    add("name-bad-utf8", archive([record(1, b"caf\xc3", latent_body())]), "invalid_field", "not valid UTF-8", "name ends inside a UTF-8 sequence")
    add("name-overlong-utf8", archive([record(1, b"\xc0\xaf", latent_body())]), "invalid_field", "not valid UTF-8", "overlong encoding of '/'")
    add("name-control", archive([record(1, "a\nb", latent_body())]), "invalid_field", "control character U+000A", "a newline in the name")
    add("name-nul", archive([record(1, b"a\x00b", latent_body())]), "invalid_field", "control character U+0000", "a NUL in the name")
    add("name-dotdot", archive([record(1, "../etc/passwd", latent_body())]), "invalid_field", "path component '..'", "a '..' component")
    add("name-absolute", archive([record(1, "/etc/passwd", latent_body())]), "invalid_field", "leading '/'", "a leading '/'")
    add("name-empty-component", archive([record(1, "a//b", latent_body())]), "invalid_field", "empty path component", "'a//b'")
    add("name-backslash", archive([record(1, "..\\x", latent_body())]), "invalid_field", "backslash", "a backslash")
    add("name-duplicate", archive([lat, record(1, "g", latent_body(Z_BLUE))]), "invalid_field", "duplicate entry name 'g'",
        "two entries named 'g'")
    # -- kinds
    add("kind-zero", archive([record(0, "g", latent_body())]), "invalid_field", "invalid entry kind 0", "Kind = 0")
    add("kind-unknown-required", archive([lat, record(200, "x", b"opaque")]), "unknown_kind", "unknown entry kind 200",
        "Kind = 200 without the Optional flag")
    # -- metadata
    meta = lambda raw, flags=0: archive([record(1, "g", latent_body(), raw, flags)])  # noqa: E731
    add("metadata-not-utf8", meta(b'{"description":"caf\xe9"}'), "metadata", "not valid UTF-8", "Latin-1 text")
    add("metadata-not-json", meta(b"source_format=merl"), "metadata", "not valid JSON", "not JSON")
    add("metadata-array", meta(b'["merl"]'), "metadata", "must be a JSON object", "a JSON array")
    add("metadata-trailing", meta(b'{"source_format":"merl"} {}'), "metadata", "not valid JSON", "two JSON values")
    add("metadata-duplicate-key", meta(b'{"source_format":"merl","source_format":"rgl"}'), "metadata", "duplicate object key",
        "the same key twice")
    add("metadata-nan", meta(b'{"errors":{"psnr_db":NaN}}'), "metadata", "NaN is not JSON", "a NaN literal")
    add("metadata-overflow", meta(b'{"errors":{"psnr_db":1e999}}'), "metadata", "overflows", "a number beyond binary64")
    add("metadata-integer-overflow", meta(b'{"errors":{"psnr_db":1' + b"0" * 400 + b'}}'), "metadata", "overflows",
        "an integer beyond binary64 (1 followed by 400 zeros)")
    add("metadata-schema-type", meta(b'{"errors":{"psnr_db":"41"}}'), "metadata", "errors.psnr_db: expected number",
        "a string where the schema wants a number")
    add("metadata-schema-unknown", meta(b'{"colour":"gold"}'), "metadata", "unknown member 'colour'",
        "a top-level member the schema does not allow")
    add("metadata-schema-pattern", meta(b'{"source_format":"MERL"}'), "metadata", "does not match",
        "source_format not a lower-case identifier")
    add("metadata-deep", meta(b'{"extra":' + b"[" * 40 + b"]" * 40 + b"}"), "metadata", "nested deeper than 32",
        "arrays nested 41 levels deep")
    add("metadata-bom", meta(b'\xef\xbb\xbf{"source_format":"merl"}'), "metadata", "not valid JSON", "a UTF-8 byte-order mark")
    add("metadata-zstd-empty", meta(b"", flags=0x02), "metadata", "Metadata_Zstd is set but Metadata_Length is 0",
        "the compressed-metadata flag with no metadata")
    add("metadata-zstd-oversized", meta(frame_header(70000), flags=0x02), "limit", "metadata: declared size 70000 exceeds the limit",
        "a metadata frame declaring 70,000 bytes")
    good = compress(b'{"source_format":"merl","description":"' + b"x" * 200 + b'"}')
    add("metadata-zstd-corrupt", meta(good[:-12] + bytes([good[-12] ^ 0xFF]) + good[-11:], flags=0x02), "compression",
        "metadata", "a byte of the metadata frame flipped, entry check recomputed (the zstd content checksum catches it)")
    add("metadata-zstd-not-a-frame", meta(b'{"source_format":"merl"}', flags=0x02), "compression",
        "metadata is not a zstd frame", "plain JSON with the compressed-metadata flag")
    # -- latent
    add("latent-dim-zero", archive([record(1, "g", latent_body(np.zeros(0)))]), "invalid_field", "invalid latent dimension 0", "d = 0")
    add("latent-dim-65", archive([record(1, "g", latent_body(np.zeros(65)))]), "invalid_field", "invalid latent dimension 65", "d = 65")
    add("latent-dim-lying", archive([record(1, "g", latent_body(d=8))]), "invalid_field", "latent body size mismatch",
        "d = 8 with 7 values")
    add("latent-short", archive([record(1, "g", latent_body()[:20])]), "invalid_field", "latent body size mismatch", "a 20-byte body")
    add("latent-nan", archive([record(1, "g", latent_body(np.array([0, np.nan, 0], "f4")))]), "invalid_field", "non-finite",
        "a NaN in z")
    add("latent-inf", archive([record(1, "g", latent_body(np.array([np.inf], "f4")))]), "invalid_field", "non-finite",
        "+inf in z")
    add("latent-model-name-empty", archive([record(1, "g", latent_body(mname=""))]), "invalid_field", "invalid model name",
        "an empty model name")
    add("latent-model-name-bad-utf8", archive([record(1, "g", latent_body(mname=b"np\xff"))]), "invalid_field",
        "invalid model name: not valid UTF-8", "model name with byte 0xFF")
    # -- mainnet
    p = int8_payload(w)
    mn = lambda body: archive([record(2, "m", body)])  # noqa: E731
    add("mainnet-arch-2", mn(mainnet_body(w, p, arch=2)), "invalid_field", "unsupported mainnet architecture 2", "Arch = 2")
    add("mainnet-dtype-0", mn(mainnet_body(w, p, dtype=0)), "invalid_field", "unknown mainnet dtype code 0", "Dtype = 0")
    add("mainnet-dtype-9", mn(mainnet_body(w, p, dtype=9)), "invalid_field", "unknown mainnet dtype code 9", "Dtype = 9")
    add("mainnet-layers-0", mn(u8(1) + u8(3) + u8(0) + u16(4)), "invalid_field", "invalid mainnet layer count 0", "Layer_Count = 0")
    add("mainnet-layers-33", mn(u8(1) + u8(3) + u8(33) + u16(4) * 34), "invalid_field", "invalid mainnet layer count 33", "Layer_Count = 33")
    add("mainnet-short", mn(u8(1) + u8(3) + u8(2) + u16(4)), "invalid_field", "mainnet body size mismatch", "widths cut short")
    add("mainnet-first-width", mn(mainnet_body((5, 8, 3), int8_payload(w))), "invalid_field", "must start with 4 and end with 3",
        "input width 5")
    add("mainnet-last-width", mn(mainnet_body((4, 8, 1), int8_payload(w))), "invalid_field", "must start with 4 and end with 3",
        "output width 1")
    add("mainnet-width-zero", mn(mainnet_body((4, 0, 3), b"")), "invalid_field", "widths must be 1 to 4096", "a hidden width 0")
    add("mainnet-width-huge", mn(mainnet_body((4, 65535, 3), b"", frame=b"")), "invalid_field", "widths must be 1 to 4096",
        "a hidden width 65,535")
    add("mainnet-params-oversized", mn(mainnet_body((4, 1000, 1000, 3), b"", frame=frame_header(1009003))), "limit",
        "1009003 parameters, the limit is 1000000", "widths 4-1000-1000-3: 1,009,003 parameters (rejected before decompression)")
    add("mainnet-frame-size-lying", mn(mainnet_body(w, p + b"\x00")), "invalid_field", "size mismatch",
        "the zstd frame declares (and holds) one byte more than the widths need")
    add("mainnet-frame-no-checksum", mn(mainnet_body(w, p, frame=zstd.ZstdCompressor(level=19, write_checksum=False).compress(p))),
        "compression", "lacks Content_Checksum", "a frame without content checksum")
    add("mainnet-frame-no-size", mn(mainnet_body(w, p, frame=zstd.ZstdCompressor(level=19, write_checksum=True, write_content_size=False).compress(p))),
        "compression", "lacks Frame_Content_Size", "a frame without content size")
    add("mainnet-frame-dict", mn(mainnet_body(w, p, frame=frame_header(len(p), dict_id=7))), "compression", "needs a dictionary",
        "a frame header naming dictionary 7")
    add("mainnet-frame-window", mn(mainnet_body(w, p, frame=frame_header(len(p), window_exp=18))), "limit",
        "Window_Size 268435456 exceeds the limit", "a frame asking for a 256 MiB window")
    add("mainnet-frame-trailing", mn(mainnet_body(w, p, frame=compress(p) + b"\x00")), "trailing_data",
        "1 trailing bytes after the zstd frame", "one byte after the payload frame")
    add("mainnet-frame-two", mn(mainnet_body(w, p, frame=compress(p) + compress(p))), "trailing_data",
        "trailing bytes after the zstd frame", "two frames")
    fr = compress(p)
    add("mainnet-frame-cut", mn(mainnet_body(w, p, frame=fr[:-6])), "compression", "zstd frame",
        "the payload frame cut short, entry check recomputed")
    add("mainnet-frame-corrupt", mn(mainnet_body(w, p, frame=fr[:20] + bytes([fr[20] ^ 0x55]) + fr[21:])), "compression",
        "corrupt zstd frame", "a byte inside the payload frame flipped, entry check recomputed")
    add("mainnet-frame-skippable", mn(mainnet_body(w, p, frame=b"\x50\x2a\x4d\x18" + u32(4) + b"abcd" + fr)), "compression",
        "not a zstd frame", "a skippable frame before the payload frame")
    add("mainnet-int8-minus-128", mn(mainnet_body(w, int8_payload(w, patch=(4 * 4 + 3, b"\x80")))), "invalid_field",
        "int8 value -128 is reserved", "q = -128 in W1")
    add("mainnet-int8-negative-scale", mn(mainnet_body(w, int8_payload(w, patch=(0, struct.pack("<f", -0.01))))),
        "invalid_field", "scale is negative", "scale of W1 = -0.01")
    add("mainnet-int8-nan-scale", mn(mainnet_body(w, int8_payload(w, patch=(4, struct.pack("<f", float("nan")))))),
        "invalid_field", "scale is NaN or infinite", "scale of b1 = NaN")
    f16 = np.zeros(4 * 8 + 8 + 8 * 3 + 3, dtype="<f2")
    f16[5] = np.inf
    add("mainnet-float16-inf", mn(mainnet_body(w, f16.tobytes(), dtype=2)), "invalid_field", "float16 weight is NaN or infinite",
        "+inf among float16 weights")
    f32 = np.zeros(4 * 8 + 8 + 8 * 3 + 3, dtype="<f4")
    f32[-1] = np.nan
    add("mainnet-float32-nan", mn(mainnet_body(w, f32.tobytes(), dtype=1)), "invalid_field", "float32 weight is NaN or infinite",
        "NaN among float32 weights")
    # -- model
    add("model-format-2", archive([record(3, MODEL_NAME, model_body(fmt=2))]), "invalid_field", "unsupported model format 2",
        "Model_Format = 2")
    add("model-short", archive([record(3, MODEL_NAME, model_body()[:20])]), "invalid_field", "model body size mismatch", "a 20-byte body")
    add("model-hash-mismatch", archive([record(3, MODEL_NAME, model_body(sha=EXTERNAL_SHA))]), "model_hash", "model hash mismatch",
        "Model_SHA256 of another model")
    add("model-empty", archive([record(3, MODEL_NAME, model_body(b""))]), "invalid_field", "embedded model is empty",
        "a model of 0 bytes")
    add("model-duplicate", archive([record(3, "a", model_body()), record(3, "b", model_body())]), "invalid_field",
        "duplicate embedded model", "two model entries with the same SHA-256")
    add("model-oversized", archive([record(3, MODEL_NAME, model_body(frame=frame_header(100 << 20)))]), "limit",
        "model: declared size 104857600 exceeds the limit", "a model frame declaring 100 MiB")
    bomb = [record(3, f"m{i:02d}", model_body(sha=bytes([i]) * 32, frame=frame_header(64 << 20))) for i in range(17)]
    add("decoded-total-oversized", archive(bomb), "limit", "declare 1140850688 bytes in all, the limit is 1073741824",
        "17 model entries whose frames declare 64 MiB each (1.06 GiB in all); the frames are headers only: a "
        "decoder following the spec's order stops before decompressing anything")
    vectors_v2.malformed_v2(add, types.SimpleNamespace(**globals()))
    return out


# ------------------------------------------------------------------------------------- main


def dumps(v, indent: str = "") -> str:
    """JSON, one member per line, but arrays of numbers (and of such arrays) on one line."""
    def flat(x):
        return isinstance(x, list) and all(not isinstance(i, (dict, list)) or flat(i) for i in x)

    if isinstance(v, dict) and v:
        inner = indent + " "
        items = [f"{inner}{json.dumps(k)}: {dumps(v[k], inner)}" for k in sorted(v)]
        return "{\n" + ",\n".join(items) + "\n" + indent + "}"
    if isinstance(v, list) and v and not flat(v):
        inner = indent + " "
        return "[\n" + ",\n".join(inner + dumps(i, inner) for i in v) + "\n" + indent + "]"
    return json.dumps(v, sort_keys=True, separators=(", ", ": "), ensure_ascii=False)



def write_all(folder: str) -> None:
    gdir, mdir = os.path.join(folder, "golden"), os.path.join(folder, "malformed")
    for d in (gdir, mdir):
        os.makedirs(d, exist_ok=True)
        for f in os.listdir(d):
            if f.endswith((".brdfz", ".json")):
                os.unlink(os.path.join(d, f))
    gold = golden()
    manifest = {"format_version": "2.0", "zstd_version": ".".join(map(str, zstd.ZSTD_VERSION)),
                "eval_tolerance": exact_eval.READER_TOLERANCE, "golden": []}
    for name, (raw, exp, desc) in gold.items():
        with open(os.path.join(gdir, name + ".brdfz"), "wb") as f:
            f.write(raw)
        with open(os.path.join(gdir, name + ".json"), "w", encoding="utf-8") as f:
            f.write(dumps(exp) + "\n")
        manifest["golden"].append({"file": f"golden/{name}.brdfz", "expected": f"golden/{name}.json",
                                   "bytes": len(raw), "sha256": hashlib.sha256(raw).hexdigest(), "description": desc})
    with open(os.path.join(gdir, "manifest.json"), "w", encoding="utf-8") as f:
        f.write(dumps(manifest) + "\n")
    bad = malformed()
    rows = []
    for name, (raw, cat, msg, desc) in bad.items():
        with open(os.path.join(mdir, name + ".brdfz"), "wb") as f:
            f.write(raw)
        rows.append({"file": f"malformed/{name}.brdfz", "error": cat, "message": msg, "bytes": len(raw), "description": desc})
    with open(os.path.join(mdir, "manifest.json"), "w", encoding="utf-8") as f:
        f.write(dumps({"format_version": "2.0", "malformed": rows}) + "\n")
    write_readme(folder, gold, bad)


README_HEAD = """# Test vectors of the brdfz archive format

Generated by `python spec/vectors/make_vectors.py` (deterministic; do not edit by hand: this file is
generated too). See spec/FORMAT.md section 16 for what a conforming decoder must do with them.

- `golden/NAME.brdfz`: a valid archive; `golden/NAME.json`: its expected decoded contents
  (`entries`, in file order, without skipped entries; `skipped`: entries of unknown optional kinds;
  `canonical`: re-encoding the entries gives the same bytes; `entry_sizes`: bytes per entry).
  Latent values are given as numbers and as little-endian hex (`z_le_hex`); int8 mainNet weights as
  per-tensor `*_scale` and `*_q` (value = float32(scale) * q); float16/float32 ones as numbers, which
  are exact float32 values. `eval` gives features `x`, network output `y` and `f_r` at six
  `(theta_h, theta_d, phi_d)` triples: each the correctly rounded value of spec section 10's
  definition (`exact_eval.py`: decimal and rational arithmetic, so the same numbers on every CPU);
  a float32 reader meets them within `eval_tolerance` of `golden/manifest.json` (section 16). The embedded model in `library` is placeholder bytes, not a
  real ONNX model (the format treats model bytes as opaque).
- `malformed/NAME.brdfz`: an invalid archive with exactly one defect; `malformed/manifest.json`
  gives the error category it must produce (FORMAT.md section 13.2) and a substring of brdfz's
  message.

The zstd bytes inside golden files depend on the zstd version ({zstd}); their decoded contents do not.

## Golden files

| file | bytes | contents |
|---|---:|---|
"""


def write_readme(folder, gold, bad) -> None:
    lines = [README_HEAD.replace("{zstd}", ".".join(map(str, zstd.ZSTD_VERSION)))]
    for name, (raw, exp, desc) in gold.items():
        lines.append(f"| `golden/{name}.brdfz` | {len(raw)} | {desc} |\n")
    lines.append("\n## Malformed files\n\n| file | bytes | must fail with | message contains | defect |\n|---|---:|---|---|---|\n")
    for name, (raw, cat, msg, desc) in bad.items():
        msg = msg.replace("|", "\\|")
        lines.append(f"| `malformed/{name}.brdfz` | {len(raw)} | `{cat}` | {msg} | {desc} |\n")
    with open(os.path.join(folder, "README.md"), "w", encoding="utf-8") as f:
        f.write("".join(lines))


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=HERE, help="folder to write (default: this script's folder)")
    write_all(ap.parse_args().out)
