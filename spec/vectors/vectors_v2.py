"""Format 2.0 test vectors (golden and malformed), used by make_vectors.py.

Golden files come from brdfz's 2.0 writer; malformed ones from the raw 2.0 builder below, one
defect each, every check value recomputed unless the defect is in a check.
"""

from __future__ import annotations

import struct
import zlib

import numpy as np

from brdfz.archive import LatentEntry, MainnetEntry, ModelEntry, UnknownEntry
from brdfz.archive.compact import encode_compact
from brdfz.archive.frames import compress
from brdfz.archive.weights import encode_weights

MAGIC = b"\x9eBRZ\r\n\x1a\n"
u8, u16, u32 = (lambda v: struct.pack("<B", v)), (lambda v: struct.pack("<H", v)), (lambda v: struct.pack("<I", v))


def varint(v: int) -> bytes:
    out = bytearray()
    while True:
        b, v = v & 0x7F, v >> 7
        out.append(b | (0x80 if v else 0))
        if not v:
            return bytes(out)


# ------------------------------------------------------------------------------ raw builder


def record2(kind, name, body=b"", compact=b"", flags=None, *, nlen=None, clen=None, blen=None, raw_head=None):
    name = name.encode("utf-8") if isinstance(name, str) else name
    if flags is None:
        flags = 0x02 if compact else 0
    head = u8(kind) + u8(flags)
    head += raw_head if raw_head is not None else (
        varint(len(name) if nlen is None else nlen) + varint(len(compact) if clen is None else clen)
        + varint(len(body) if blen is None else blen))
    return head + name + compact + body


def archive2(records, models=(), block=b"", *, hflags=0, minor=0, count=None, model_count=None, mlen=None,
             raw_counts=None, tail=b"", check_flip=False):
    """A 2.0 file: header (models = [(16-byte id, name)]), records, running CRC-32."""
    head = MAGIC + u8(2) + u8(minor) + u8(hflags)
    head += raw_counts if raw_counts is not None else (
        varint(len(records) if count is None else count) + varint(len(models) if model_count is None else model_count)
        + varint(len(block) if mlen is None else mlen))
    for mid, name in models:
        n = name.encode("utf-8") if isinstance(name, str) else name
        head += mid + u8(len(n)) + n
    head += block
    crc = zlib.crc32(head)
    out = [head, u32(crc ^ (1 if check_flip else 0))]
    for r in records:
        crc = zlib.crc32(r, crc)
        out += [r, u32(crc)]
    return b"".join(out) + tail


def latent_body2(z, *, index=0, dtype=2, d=None, correction=b""):
    z = np.asarray(z, dtype="<f2" if dtype == 2 else "<f4")
    return varint(index) + u8(z.size if d is None else d) + u8(dtype) + z.tobytes() + correction


def correction_block(values, kind=1, count=None):
    v = np.asarray(values, dtype="<f2")
    return u8(kind) + u8(v.size if count is None else count) + v.tobytes()


# --------------------------------------------------------------------------- golden vectors

CORRECTION = np.array([0.0625, -0.125, 0.03125, 0.25, -0.5, 0.0], dtype=np.float32)  # log-gains, offsets


def residual_layers(M, widths, seed):
    """A residual network's layers: small outputs of both signs (its last layer has no ReLU)."""
    layers = M.random_layers(widths, seed=seed)
    W, b = layers[-1]
    layers[-1] = (W * np.float32(0.25), np.array([-0.25, 0.125, -0.5], dtype=np.float32)[: b.size])
    return layers


def golden_v2(add, M):
    """``add(name, entries, desc, data=None, canonical=True, skipped=(), version="2.0")``; M: make_vectors."""
    sha, sha_x, mname = M.MODEL_SHA, M.EXTERNAL_SHA, M.MODEL_NAME
    est = {"errors": {"mapped_rmse": 0.0400390625, "refine_energy_ratio": 0.25}}  # float16 values: compact
    add("v2-empty", [], "2.0: an archive with no entries (18 bytes: the file header)", version="2.0")
    gold = LatentEntry("gold-metallic-paint", M.Z_GOLD, sha, "", est, dtype="float16")
    add("v2-latent", [gold], "2.0: what `brdfz encode` writes by default: a float16 7-D latent, a 19-byte name, "
        "two compact error estimates (6 bytes), its model in the model table by ID only (no name)", version="2.0")
    add("v2-latent-named-model", [LatentEntry("gold-metallic-paint", M.Z_GOLD, sha, mname, est, dtype="float16")],
        "2.0: as 'v2-latent' with the model's name in the model table (what --metadata full writes)", version="2.0")
    add("v2-latent-float32", [LatentEntry("g", M.Z_GOLD, sha, mname)],
        "2.0: a float32 latent without metadata", version="2.0")
    add("v2-latent-correction", [LatentEntry("gold+", M.Z_GOLD, sha, mname, est, dtype="float16",
                                             correction=(1, CORRECTION))],
        "2.0: a latent with a kind-1 correction block (per-channel log-gains and mapped offsets, 6 float16 values)",
        version="2.0")
    add("v2-latent-mean-cos", [LatentEntry("rgl-like", M.Z_GOLD, sha, mname, est, dtype="float16",
                                           correction=(2, np.zeros(0)))],
        "2.0: correction kind 2: the latent was encoded from f_r times the mean cosine; no values", version="2.0")
    add("v2-latent-mean-cos-correction", [LatentEntry("rgl-like+", M.Z_GOLD, sha, mname, est, dtype="float16",
                                                      correction=(3, CORRECTION))],
        "2.0: correction kind 3: mean-cosine input and the 6 gain/offset values of kind 1", version="2.0")
    residual = MainnetEntry("r", residual_layers(M, (4, 6, 5, 3), 11), "float16")
    add("v2-latent-residual", [LatentEntry("gold-metallic-paint", M.Z_GOLD, sha, "", est, dtype="float16",
                                           residual=residual)],
        "2.0: correction kind 4: a residual network (4-6-5-3, float16) added to the decoder's mapped output; "
        "its `eval` lists x and the network's output r (no ReLU after the last layer)", version="2.0")
    add("v2-latent-residual-correction", [LatentEntry("rgl-like+", M.Z_GOLD, sha, "", est, dtype="float16",
                                                      correction=(3, CORRECTION), residual=MainnetEntry(
                                                          "r", residual_layers(M, (4, 6, 5, 3), 12), "mixed8"))],
        "2.0: correction kind 7: mean-cosine input, the 6 gain/offset values and a mixed8 residual network",
        version="2.0")
    add("v2-latent-full-metadata", [LatentEntry("gold-metallic-paint", M.Z_GOLD, sha, mname, M.META_GOLD,
                                                dtype="float16")],
        "2.0: full metadata: the JSON object goes to the file header's metadata block (one zstd frame)",
        version="2.0")
    add("v2-mainnet-mixed", [MainnetEntry("gold-metallic-paint", M.golden_layers((4, 8, 6, 3), 1), "mixed",
                                          {"errors": {"mainnet_mapped_rmse": 0.0400390625}})],
        "2.0: a 4-8-6-3 mainNet in dtype 4 (mixed: first and last layer float16, W2 int8 with a float16 "
        "scale per column, float16 biases), compact metadata", version="2.0")
    add("v2-mainnet-mixed8", [MainnetEntry("gold-metallic-paint", M.golden_layers((4, 8, 6, 3), 1), "mixed8",
                                           {"errors": {"mainnet_mapped_rmse": 0.0400390625}})],
        "2.0: a 4-8-6-3 mainNet in dtype 5 (mixed8: first layer float16, W2 and W3 int8 with a float16 "
        "scale per column, b2 int8 with one float16 scale, b3 float16), compact metadata", version="2.0")
    model = ModelEntry(mname, M.PLACEHOLDER_MODEL, {"source_format": "onnx", "source_file": "np_decoder.onnx"})
    blue = LatentEntry("blue-acrylic", M.Z_BLUE, sha, mname, M.META_BLUE, dtype="float16")
    red = LatentEntry("materials/red", M.Z_RED, sha_x, "another-model-3d-v2", {"source_format": "rgl"})
    gold_c = LatentEntry("gold-metallic-paint", M.Z_GOLD, sha, mname, est, dtype="float16")
    small = MainnetEntry("blue-acrylic.mlp", M.golden_layers((4, 8, 8, 3), 5), "int8")
    add("v2-library", [model, gold_c, blue, red, small],
        "2.0: a library: an embedded (placeholder) model, a compact-metadata latent and a full-metadata latent "
        "of it, a 3-D float32 latent of a model that is not embedded (two models in the table), an int8 "
        "mainNet; the JSON metadata of three entries is one zstd frame in the header", version="2.0")
    red_only = LatentEntry("r", M.Z_RED, sha_x, "another-model-3d-v2", {"source_format": "rgl"})
    add("v2-metadata-raw", [red_only], "2.0: a metadata block short enough to be stored as raw JSON", version="2.0")
    unk = UnknownEntry("future-thing", 200, b"\x01\x02\x03 opaque body of a later kind", {"extra": {"x": 1}})
    add("v2-unknown-optional-kind", [gold, unk],
        "2.0: entry #1 has kind 200 (unknown) with the Optional flag: a reader skips it",
        skipped=[{"index": 1, "name": "future-thing", "kind": 200}], version="2.0")
    mid = sha[:16]
    body = latent_body2(gold.z)
    comp = encode_compact(est)
    add("v2-unused-bits", [gold], "2.0: as 'v2-latent' with header unused bits 0x0E, entry unused bit 0x08 and the "
        "Optional flag on a known kind: a reader ignores them",
        data=archive2([record2(1, gold.name, body, comp, flags=0x02 | 0x08 | 0x01)], [(mid, "")], hflags=0x0E),
        canonical=False, version="2.0")
    add("v2-minor-version", [gold], "2.0: as 'v2-latent' but Version_Minor = 7: a 2.0 reader reads any 2.x file",
        data=archive2([record2(1, gold.name, body, comp)], [(mid, "")], minor=7), canonical=False, version="2.0")
    comp_unknown = b"".join(sorted([comp[i:i + 3] for i in range(0, len(comp), 3)] + [u8(200) + struct.pack("<e", 1.0)]))
    add("v2-compact-unknown-key", [gold], "2.0: compact metadata with an item of unassigned key 200: readers skip it",
        data=archive2([record2(1, gold.name, body, comp_unknown)], [(mid, "")]), canonical=False, version="2.0")
    ws = b'[ {"source_format" : "rgl"} ]'
    add("v2-noncanonical-metadata", [red_only], "2.0: valid but non-canonical metadata block JSON (whitespace)",
        data=archive2([record2(1, "r", latent_body2(M.Z_RED, dtype=1), flags=0x04)], [(sha_x[:16], "another-model-3d-v2")], ws),
        canonical=False, version="2.0")


# ------------------------------------------------------------------------- malformed vectors


def malformed_v2(add, M):
    """``add(name, data, category, message substring, description)``."""
    sha = M.MODEL_SHA
    mid = sha[:16]
    models = [(mid, "")]
    est = {"errors": {"mapped_rmse": 0.0400390625}}
    comp = encode_compact(est)
    body = latent_body2(M.Z_GOLD)
    lat = record2(1, "g", body, comp)
    base = archive2([lat], models)

    def flip(data, off, mask=0x01):
        b = bytearray(data)
        b[off] ^= mask
        return bytes(b)

    def one(rec, **kw):
        return archive2([rec], kw.pop("models", models), **kw)

    # -- file header
    add("v2-header-cut", base[:17], "truncated", "truncated file header", "2.0: the first 17 bytes of a valid file")
    add("v2-header-check-flipped", archive2([lat], models, check_flip=True), "checksum", "file header checksum mismatch",
        "2.0: one bit of Header_Check flipped")
    add("v2-model-id-flipped", flip(base, 15), "checksum", "file header checksum mismatch",
        "2.0: one bit of the model ID flipped (the model table is covered by Header_Check)")
    add("v2-header-reserved-bit", archive2([lat], models, hflags=0x10), "reserved_bit", "reserved bit set in the file header",
        "2.0: Header_Flags bit 4 set")
    add("v2-count-varint-long", archive2([lat], models, raw_counts=b"\x81\x80\x80\x80\x00\x01\x00"), "invalid_field",
        "varint longer than 4 bytes", "2.0: Entry_Count as a 5-byte varint")
    add("v2-count-varint-nonminimal", archive2([lat], models, raw_counts=b"\x81\x00\x01\x00"), "invalid_field",
        "non-minimal varint", "2.0: Entry_Count 1 written as 81 00")
    add("v2-count-over-limit", archive2([lat], models, count=65537), "limit", "entry count 65537 exceeds the limit",
        "2.0: Entry_Count = 65,537")
    add("v2-count-lying-more", archive2([lat], models, count=2), "truncated", "truncated",
        "2.0: Entry_Count = 2 for a file with 1 entry")
    add("v2-count-lying-less", archive2([lat, record2(1, "h", body, comp)], models, count=1), "trailing_data",
        "trailing bytes after the last entry", "2.0: Entry_Count = 1 for a file with 2 entries")
    add("v2-model-count-lying", archive2([lat], models, model_count=9), "truncated", "models do not fit",
        "2.0: Model_Count = 9 with one model in the table")
    add("v2-model-name-bad-utf8", archive2([lat], [(mid, b"np\xff")]), "invalid_field", "invalid model name: not valid UTF-8",
        "2.0: a model name with byte 0xFF")
    add("v2-model-name-control", archive2([lat], [(mid, "np\n")]), "invalid_field", "control character U+000A",
        "2.0: a newline in a model name")
    add("v2-model-duplicate-id", archive2([lat], [(mid, ""), (mid, "x")]), "invalid_field", "duplicate model ID",
        "2.0: the same model ID twice in the model table")
    add("v2-metadata-zstd-empty", archive2([lat], models, hflags=0x01), "metadata",
        "Metadata_Zstd is set but Metadata_Length is 0", "2.0: the compressed-metadata header flag without a block")
    jrec = record2(1, "g", body, flags=0x04)
    add("v2-metadata-block-object", archive2([jrec], models, b'{"source_format":"merl"}'), "metadata",
        "must be a JSON array", "2.0: the metadata block is an object, not an array")
    add("v2-metadata-block-count", archive2([jrec], models, b'[{"source_format":"merl"},{}]'), "metadata",
        "it holds 2 objects, 1 entries take theirs", "2.0: two objects in the block for one JSON-metadata entry")
    add("v2-metadata-block-missing", archive2([jrec], models), "metadata", "it holds 0 objects, 1 entries take theirs",
        "2.0: an entry with the JSON-metadata flag and no metadata block")
    add("v2-metadata-block-schema", archive2([jrec], models, b'[{"colour":"red"}]'), "metadata", "unknown member 'colour'",
        "2.0: an object of the block breaks the schema")
    add("v2-metadata-block-not-json", archive2([jrec], models, b'[{"a":'), "metadata", "not valid JSON",
        "2.0: the block is not JSON")
    frame = bytearray(compress(b'[{"source_file":"' + b"x" * 200 + b'"}]'))
    frame[len(frame) // 2] ^= 0x10
    add("v2-metadata-block-zstd-corrupt", archive2([jrec], models, bytes(frame), hflags=0x01), "compression",
        "metadata block", "2.0: a byte of the block's zstd frame flipped (its content checksum catches it)")
    # -- entry records
    add("v2-entry-check-flipped", flip(base, len(base) - 1), "checksum", "entry checksum mismatch",
        "2.0: one bit of Entry_Check flipped")
    add("v2-latent-byte-flipped", flip(base, len(base) - 6), "checksum", "entry checksum mismatch",
        "2.0: one bit of the latent vector flipped")
    add("v2-entry-reserved-bit", one(record2(1, "g", body, comp, flags=0x12)), "reserved_bit",
        "reserved bit set in the entry flags", "2.0: Entry_Flags bit 4 set")
    add("v2-name-length-zero", one(record2(1, b"", body, comp)), "invalid_field", "Name_Length is 0",
        "2.0: Name_Length = 0")
    add("v2-name-varint-nonminimal", one(record2(1, "g", body, comp, raw_head=b"\x81\x00" + varint(len(comp)) + varint(len(body)))),
        "invalid_field", "Name_Length: non-minimal varint", "2.0: Name_Length 1 written as 81 00")
    add("v2-entry-header-cut", base[:len(base) - len(lat) - 4 + 3], "truncated", "truncated",
        "2.0: the file cut inside the first entry's header")
    add("v2-body-length-past-eof", one(record2(1, "g", body, comp, blen=1000)), "truncated", "truncated",
        "2.0: Body_Length = 1,000")
    add("v2-name-dotdot", one(record2(1, "a/../b", body, comp)), "invalid_field", "path component '..'",
        "2.0: a '..' name component")
    add("v2-name-duplicate", archive2([lat, lat], models), "invalid_field", "duplicate entry name 'g'", "2.0: two entries named 'g'")
    add("v2-metadata-flags-both", one(record2(1, "g", body, comp, flags=0x06)), "metadata",
        "both the compact and the JSON metadata flags", "2.0: compact and JSON metadata flags both set")
    add("v2-compact-without-flag", one(record2(1, "g", body, comp, flags=0)), "metadata",
        "Metadata_Length is 3 but the compact metadata flag is clear", "2.0: compact bytes without the flag")
    add("v2-compact-flag-empty", one(record2(1, "g", body, b"", flags=0x02)), "metadata",
        "Metadata_Length is 0 but the compact metadata flag is set", "2.0: the compact flag without compact bytes")
    add("v2-compact-length", one(record2(1, "g", body, comp + b"\x01")), "metadata", "a multiple of 3",
        "2.0: 4 bytes of compact metadata")
    two = u8(8) + struct.pack("<e", 0.5) + u8(7) + struct.pack("<e", 0.5)
    add("v2-compact-unordered", one(record2(1, "g", body, two)), "metadata", "not in increasing order",
        "2.0: compact keys 8 then 7")
    add("v2-compact-nan", one(record2(1, "g", body, u8(8) + struct.pack("<e", float("nan"))) ), "metadata",
        "is not a finite number", "2.0: a NaN compact value")
    add("v2-compact-schema", one(record2(1, "g", body, u8(1) + struct.pack("<e", -1.0))), "metadata",
        "errors.table_rmse_log: below the minimum", "2.0: table_rmse_log = -1 (the schema wants >= 0)")
    big = b"".join(u8(k % 255 + 1) + struct.pack("<e", 0.5) for k in range(256))
    add("v2-compact-over-limit", one(record2(1, "g", body, big)), "limit", "Metadata_Length 768 exceeds the limit 765",
        "2.0: 256 compact items")
    # -- latent bodies
    add("v2-latent-index-out-of-range", one(record2(1, "g", latent_body2(M.Z_GOLD, index=1), comp)), "invalid_field",
        "latent model index 1 is not in the model table", "2.0: Model_Index = 1 with one model")
    add("v2-latent-no-model-table", one(record2(1, "g", body, comp), models=[]), "invalid_field",
        "latent model index 0 is not in the model table (0 models)", "2.0: a latent in a file with no model table")
    add("v2-latent-index-varint-long", one(record2(1, "g", b"\x80\x80\x80\x80\x00" + body[1:], comp)), "invalid_field",
        "Model_Index: varint longer than 4 bytes", "2.0: a 5-byte Model_Index")
    add("v2-latent-index-varint-cut", one(record2(1, "g", b"\x80\x80\x80", comp)), "truncated",
        "the file ends inside Model_Index", "2.0: a 3-byte latent body that ends inside its Model_Index varint")
    add("v2-latent-dtype-0", one(record2(1, "g", latent_body2(M.Z_GOLD)[:2] + b"\x00" + body[3:], comp)), "invalid_field",
        "unknown latent dtype code 0", "2.0: Z_Dtype = 0")
    add("v2-latent-dtype-3", one(record2(1, "g", latent_body2(M.Z_GOLD)[:2] + b"\x03" + body[3:], comp)), "invalid_field",
        "unknown latent dtype code 3", "2.0: Z_Dtype = 3")
    add("v2-latent-dim-zero", one(record2(1, "g", b"\x00\x00\x02", comp)), "invalid_field", "invalid latent dimension 0",
        "2.0: Dim = 0")
    add("v2-latent-dim-65", one(record2(1, "g", latent_body2(np.zeros(65)), comp)), "invalid_field",
        "invalid latent dimension 65", "2.0: Dim = 65")
    add("v2-latent-short", one(record2(1, "g", body[:-2], comp)), "invalid_field", "latent body size mismatch",
        "2.0: the last float16 of z missing")
    z_inf = np.array(M.Z_GOLD, dtype=np.float16)
    z_inf[2] = np.inf
    add("v2-latent-f16-inf", one(record2(1, "g", latent_body2(z_inf), comp)), "invalid_field", "non-finite",
        "2.0: +inf in a float16 z")
    z_nan = np.array(M.Z_GOLD, dtype=np.float32)
    z_nan[0] = np.nan
    add("v2-latent-f32-nan", one(record2(1, "g", latent_body2(z_nan, dtype=1), comp)), "invalid_field", "non-finite",
        "2.0: NaN in a float32 z")
    add("v2-correction-cut", one(record2(1, "g", body + b"\x01", comp)), "invalid_field",
        "a correction block needs at least 2", "2.0: one byte after z")
    add("v2-correction-unknown-kind", one(record2(1, "g", body + correction_block(CORRECTION, kind=8), comp)),
        "invalid_field", "unknown latent correction kind 8", "2.0: correction kind 8 (not assigned): the entry cannot be decoded")
    # -- residual networks (correction kinds 4-7): a 4-6-5-3 float16 network after the values
    rw = (4, 6, 5, 3)
    rgood = encode_weights(residual_layers(M, rw, 11), "float16")
    res = lambda kind, net, values=(): body + correction_block(values, kind=kind) + net  # noqa: E731
    add("v2-residual-missing", one(record2(1, "g", res(4, b""), comp)), "invalid_field",
        "residual body size mismatch", "2.0: correction kind 4 (a residual network) and nothing after it")
    add("v2-residual-not-flagged", one(record2(1, "g", res(1, M.mainnet_body(rw, rgood, dtype=2), CORRECTION), comp)),
        "invalid_field", "latent body size mismatch", "2.0: a residual network after a kind-1 correction (bit 2 clear)")
    add("v2-residual-arch", one(record2(1, "g", res(4, b"\x02" + M.mainnet_body(rw, rgood, dtype=2)[1:]), comp)),
        "invalid_field", "unsupported residual architecture 2", "2.0: a residual network with Arch 2")
    add("v2-residual-widths", one(record2(1, "g", res(4, M.mainnet_body((4, 6, 5, 2), rgood[:-2], dtype=2)), comp)),
        "invalid_field", "invalid residual widths", "2.0: a residual network of widths 4-6-5-2 (its output must be 3 wide)")
    p = bytearray(rgood)
    p[0:2] = struct.pack("<e", float("nan"))
    add("v2-residual-nan", one(record2(1, "g", res(4, M.mainnet_body(rw, bytes(p), dtype=2)), comp)), "invalid_field",
        "invalid residual weights", "2.0: a NaN weight in a float16 residual network")
    add("v2-residual-size", one(record2(1, "g", res(4, M.mainnet_body(rw, rgood[:-2], dtype=2)), comp)), "invalid_field",
        "size mismatch", "2.0: a residual payload 2 bytes shorter than its widths need")
    add("v2-correction-mean-cos-values", one(record2(1, "g", body + correction_block(CORRECTION, kind=2), comp)),
        "invalid_field", "has 6 values, it needs 0", "2.0: correction kind 2 (mean-cosine input, no values) with 6 values")
    add("v2-correction-kind-0", one(record2(1, "g", body + correction_block(CORRECTION, kind=0), comp)),
        "invalid_field", "unknown latent correction kind 0", "2.0: correction kind 0")
    add("v2-correction-count", one(record2(1, "g", body + correction_block(CORRECTION[:5]), comp)), "invalid_field",
        "has 5 values, it needs 6", "2.0: kind 1 with 5 values")
    add("v2-correction-size", one(record2(1, "g", body + correction_block(CORRECTION)[:-1], comp)), "invalid_field",
        "latent body size mismatch", "2.0: the correction block one byte short")
    c_nan = CORRECTION.copy()
    c_nan[4] = np.nan
    add("v2-correction-nan", one(record2(1, "g", body + correction_block(c_nan), comp)), "invalid_field",
        "correction holds a non-finite value", "2.0: a NaN correction value")
    # -- mainnet dtype 4 (mixed)
    w = (4, 8, 6, 3)  # layer 2 (8 -> 6) is the int8 one: after W1, b1 (float16: 64 + 16 bytes)
    good = encode_weights(M.golden_layers(w, 3), "mixed")
    mix = lambda payload: one(record2(2, "m", M.mainnet_body(w, payload, dtype=4)))  # noqa: E731
    at = 4 * 8 * 2 + 8 * 2  # the 6 float16 column scales of W2
    p = bytearray(good)
    p[at + 12] = 0x80  # first int8 weight of W2
    add("v2-mainnet-mixed-minus-128", mix(bytes(p)), "invalid_field", "int8 value -128 is reserved",
        "2.0: q = -128 in W2 of a mixed mainNet")
    p = bytearray(good)
    p[at:at + 2] = struct.pack("<e", -0.01)
    add("v2-mainnet-mixed-negative-scale", mix(bytes(p)), "invalid_field", "scale is negative",
        "2.0: a negative column scale in a mixed mainNet")
    p = bytearray(good)
    p[at + 2:at + 4] = struct.pack("<e", float("nan"))
    add("v2-mainnet-mixed-nan-scale", mix(bytes(p)), "invalid_field", "scale is NaN or infinite",
        "2.0: a NaN column scale in a mixed mainNet")
    p = bytearray(good)
    p[64:66] = struct.pack("<e", float("inf"))
    add("v2-mainnet-mixed-inf-bias", mix(bytes(p)), "invalid_field", "float16 bias is NaN or infinite",
        "2.0: +inf in b1 of a mixed mainNet")
    add("v2-mainnet-mixed-size", mix(good + b"\x00"), "invalid_field", "size mismatch",
        "2.0: a mixed payload one byte longer than the widths need")
    # -- mainnet dtype 5 (mixed8): W1 b1 float16 (64 + 16 bytes), W2 (6 scales, 48 q), b2 (1 scale,
    # 6 q), W3 (3 scales, 18 q), b3 float16 (6 values): 178 bytes
    good8 = encode_weights(M.golden_layers(w, 3), "mixed8")
    assert len(good8) == 178
    mix8 = lambda payload: one(record2(2, "m", M.mainnet_body(w, payload, dtype=5)))  # noqa: E731
    p = bytearray(good8)
    p[142] = 0x80  # first int8 value of b2
    add("v2-mainnet-mixed8-bias-minus-128", mix8(bytes(p)), "invalid_field", "int8 value -128 is reserved",
        "2.0: q = -128 in the int8 bias b2 of a mixed8 mainNet")
    p = bytearray(good8)
    p[140:142] = struct.pack("<e", -0.01)
    add("v2-mainnet-mixed8-bias-negative-scale", mix8(bytes(p)), "invalid_field", "scale is negative",
        "2.0: a negative scale of the int8 bias b2 of a mixed8 mainNet")
    p = bytearray(good8)
    p[148:150] = struct.pack("<e", float("nan"))
    add("v2-mainnet-mixed8-nan-scale", mix8(bytes(p)), "invalid_field", "scale is NaN or infinite",
        "2.0: a NaN column scale of W3 (the int8 last layer) of a mixed8 mainNet")
    add("v2-mainnet-mixed8-size", mix8(good8[:-1]), "invalid_field", "size mismatch",
        "2.0: a mixed8 payload one byte shorter than the widths need")
    add("mainnet-dtype-5-in-1.0", M.archive([M.record(2, "m", M.mainnet_body(w, good8, dtype=5))]), "invalid_field",
        "unknown mainnet dtype code 5", "a 1.x file with Dtype 5 (mixed8 exists from 2.0 on)")
    add("mainnet-dtype-4-in-1.0", M.archive([M.record(2, "m", M.mainnet_body(w, good, dtype=4))]), "invalid_field",
        "unknown mainnet dtype code 4", "a 1.x file with Dtype 4 (mixed exists from 2.0 on)")
    add("version-3.0", archive2([lat], models)[:8] + b"\x03" + archive2([lat], models)[9:], "unsupported_version",
        "unsupported version 3.0", "Version_Major = 3")
    add("v2-trailing-garbage", base + b"\x00", "trailing_data", "1 trailing bytes after the last entry",
        "2.0: one 0x00 byte after the last entry")
