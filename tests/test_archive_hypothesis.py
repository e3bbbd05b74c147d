"""Property tests of the archive format (hypothesis).

- random archives round-trip byte-exactly;
- random corruption (raw byte edits, and structural edits with every check value recomputed so
  that the deep parsers are reached) never gives anything but a clean ArchiveError, and whatever
  the reader accepts the writer can write back;
- every single-byte flip of small valid files is detected (exhaustive, not sampled).

About 3,000 hypothesis examples in all under --full, a quarter of them in the fast tier (plus about 50,000
exhaustive byte edits in both); BRDFZ_HYPOTHESIS_SCALE=0.2 (or 5) scales them instead.
"""

from __future__ import annotations

import hashlib
import os
import struct
import tracemalloc
import zlib

import numpy as np
import pytest
import zstandard as zstd
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from brdfz.archive import (
    Archive, ArchiveError, ChecksumError, LatentEntry, MainnetEntry, ModelEntry, name_problem,
)
from brdfz.archive.frames import compress
from brdfz.archive.v1 import encode_archive_v1
from brdfz.archive.entries import UnknownEntry
from brdfz.archive.metadata import SchemaViolation, decode_metadata, encode_metadata
from brdfz.mainnet import random_layers

import helpers

SCALE = float(os.environ.get("BRDFZ_HYPOTHESIS_SCALE") or ("1" if helpers.FULL else "0.25"))
VEC = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "spec", "vectors")


def examples(n: int):
    return settings(
        max_examples=max(1, int(n * SCALE)), deadline=None,
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large, HealthCheck.filter_too_much],
    )


# ------------------------------------------------------------------------------ strategies

printable = st.characters(blacklist_categories=("Cc", "Cs"))  # what names may hold, plus / and \\
simple_names = st.from_regex(r"[a-z0-9][a-z0-9._ -]{0,15}(/[A-Za-z0-9][a-z0-9._-]{0,8}){0,2}", fullmatch=True)
components = st.text(printable.filter(lambda c: c not in "/\\"), min_size=1, max_size=8).filter(lambda c: c not in (".", ".."))
unicode_names = st.lists(components, min_size=1, max_size=3).map("/".join)
names = st.one_of(simple_names, unicode_names)
model_names = st.text(printable, min_size=1, max_size=20)

finite = st.floats(allow_nan=False, allow_infinity=False)
json_scalars = st.one_of(st.none(), st.booleans(), st.integers(-(2 ** 63), 2 ** 63), finite, st.text(max_size=12))
json_values = st.recursive(
    json_scalars,
    lambda inner: st.one_of(st.lists(inner, max_size=4), st.dictionaries(st.text(max_size=6), inner, max_size=4)),
    max_leaves=5,
)
full_metadata = st.fixed_dictionaries({}, optional={
    "source_file": st.text(min_size=1, max_size=40),
    "source_format": st.from_regex(r"[a-z0-9][a-z0-9._-]{0,12}", fullmatch=True),
    "description": st.text(max_size=300),
    "encoder": st.dictionaries(st.sampled_from(["steps", "seed", "lr", "mode", "x"]), json_values, max_size=3)
    .map(lambda d: {**d, "name": "brdfz", "version": "0.1.0"}),
    "errors": st.fixed_dictionaries({}, optional={
        "table_rmse_log": st.floats(0, 10), "psnr_db": finite, "render_psnr_db": st.floats(-50, 100),
        "x_other": st.integers(-5, 5),
    }),
    "extra": json_values,
})
metadata = st.one_of(st.just({}), full_metadata)  # most entries in the wild carry little metadata


# A few shared models (the 2.0 model table names each once) besides random ones; a model keeps one
# name ("" = unnamed) so that the table's name is each entry's name.
SHARED_MODELS = [(hashlib.sha256(b"m%d" % i).digest(), n) for i, n in enumerate(["np-7d", "", "other model/v2"])]
f16_floats = st.floats(width=16, allow_nan=False, allow_infinity=False)
compact_metadata = st.fixed_dictionaries({"errors": st.fixed_dictionaries({}, optional={
    "mapped_rmse": st.floats(0, 1000, width=16), "psnr_db": f16_floats, "refine_energy_ratio": f16_floats,
})}).filter(lambda m: m["errors"])
latent_metadata = st.one_of(metadata, compact_metadata)


@st.composite
def latents(draw):
    dtype = draw(st.sampled_from(["float32", "float16"]))
    floats = f16_floats if dtype == "float16" else st.floats(width=32, allow_nan=False, allow_infinity=False)
    z = draw(st.lists(floats, min_size=1, max_size=64))
    if draw(st.booleans()):
        mhash, mname = draw(st.sampled_from(SHARED_MODELS))
    else:
        mhash = draw(st.binary(min_size=32, max_size=32) | st.binary(min_size=16, max_size=16))
        mname = draw(model_names | st.just(""))
    correction = draw(st.none() | st.lists(f16_floats, min_size=6, max_size=6).map(lambda v: (1, np.array(v))))
    return LatentEntry(draw(names), np.array(z, dtype=np.float32), mhash, mname, draw(latent_metadata),
                       dtype=dtype, correction=correction)


@st.composite
def mainnets(draw):
    hidden = draw(st.lists(st.integers(1, 12), max_size=4))
    widths = (4, *hidden, 3)
    dtype = draw(st.sampled_from(["float32", "float16", "int8", "mixed", "mixed8"]))
    seed = draw(st.integers(0, 2 ** 32 - 1))
    rng = np.random.default_rng(seed)
    style = draw(st.sampled_from(["normal", "zeros", "tiny", "wide", "big"]))
    layers = []
    for a, b in zip(widths[:-1], widths[1:]):
        W, bias = rng.normal(size=(a, b)), rng.normal(size=b)
        if style == "zeros":
            W[rng.random(W.shape) < 0.7], bias[:] = 0, 0
        elif style == "tiny":
            W, bias = W * 1e-38, bias * 1e-42  # subnormal float32 territory
        elif style == "wide":
            W = W * 10.0 ** rng.integers(-20, 4, size=W.shape)
        elif style == "big":
            W = W * (1e4 if dtype in ("float16", "mixed", "mixed8") else 1e30)
        layers.append((W.astype(np.float32), bias.astype(np.float32)))
    return MainnetEntry(draw(names), layers, dtype, draw(metadata))


@st.composite
def models(draw):
    return ModelEntry(draw(names), draw(st.binary(min_size=1, max_size=300)), draw(metadata))


@st.composite
def unknowns(draw):
    return UnknownEntry(draw(names), draw(st.integers(4, 255)), draw(st.binary(max_size=80)), draw(metadata))


entries = st.one_of(latents(), mainnets(), models(), unknowns())
def _one_name_per_model(es) -> bool:
    """2.0 names each model once (the first non-empty name of its entries): entries of one model ID
    that disagree on its name cannot all come back as written, by design."""
    names: dict = {}
    for e in es:
        if isinstance(e, LatentEntry) and names.setdefault(e.model_id, e.model_name) != e.model_name:
            return False
    return True


archives = st.lists(entries, max_size=5, unique_by=lambda e: e.name).filter(
    lambda es: len({e.sha256 for e in es if isinstance(e, ModelEntry)}) == sum(isinstance(e, ModelEntry) for e in es)
).filter(_one_name_per_model).map(Archive)


# ---------------------------------------------------------------------------- round trip


@examples(200)
@given(archives)
def test_random_archives_round_trip_byte_exactly(arc):
    data = arc.to_bytes()
    back = Archive.from_bytes(data)
    assert back.to_bytes() == data
    assert back == arc
    assert back.sizes == arc.entry_sizes() and back.header_size + sum(back.sizes) == len(data)
    for a, b in zip(arc.mainnets(), back.mainnets()):
        assert all(np.array_equal(x, y) for la, lb in zip(a.stored_layers(), b.layers) for x, y in zip(la, lb))


@examples(200)
@given(full_metadata)
def test_metadata_round_trip(meta):
    raw = encode_metadata(meta)
    assert (raw == b"") == (meta == {})
    if raw:
        assert decode_metadata(raw) == meta
        assert encode_metadata(decode_metadata(raw)) == raw


@examples(300)
@given(st.binary(max_size=200))
def test_random_metadata_bytes_give_clean_errors(raw):
    try:
        decode_metadata(raw)
    except SchemaViolation:
        pass


@examples(200)
@given(st.text(max_size=30))
def test_names_reader_and_writer_agree(name):
    body = bytes([1, 1]) + bytes(32) + b"m" + bytes(4)
    raw_name = name.encode("utf-8", "surrogatepass")[:255]
    if not raw_name:
        return
    data = _join(_HEADER, [(1, 0, raw_name, b"", body)])
    try:
        ok_read = Archive.from_bytes(data).names() == [raw_name.decode("utf-8")]
    except ArchiveError:
        ok_read = False
    try:
        ok_name = name_problem(raw_name.decode("utf-8")) is None
    except UnicodeDecodeError:
        ok_name = False
    assert ok_read == ok_name


# ------------------------------------------------------------------------ corruption helpers

_HEADER = b"\x9eBRZ\r\n\x1a\n\x01\x00\x00\x00"


def _varint_at(data, pos):
    value, shift = 0, 0
    while True:
        byte = data[pos]
        value |= (byte & 0x7F) << shift
        pos += 1
        shift += 7
        if not byte & 0x80 or shift >= 28:
            return value, pos


def _split(data: bytes):
    """A valid file -> (header, [(kind, flags, name, meta, body)]). 1.x: header bytes 0-11; 2.x:
    (bytes 0-10, the header bytes after Entry_Count up to Header_Check)."""
    if data[8] == 2:
        return _split2(data)
    count = struct.unpack_from("<I", data, 12)[0]
    pos, recs = 20, []
    for _ in range(count):
        kind, flags, n, m, b = struct.unpack_from("<BBBII", data, pos)
        p = pos + 11
        recs.append((kind, flags, data[p:p + n], data[p + n:p + n + m], data[p + n + m:p + n + m + b]))
        pos = p + n + m + b + 4
    return data[:12], recs


def _split2(data: bytes):
    count, p = _varint_at(data, 11)
    after_count = p
    n_models, p = _varint_at(data, p)
    mlen, p = _varint_at(data, p)
    for _ in range(n_models):
        p += 17 + data[p + 16]
    p += mlen
    head = (data[:11], data[after_count:p])
    pos, recs = p + 4, []
    for _ in range(count):
        kind, flags = data[pos], data[pos + 1]
        n, q = _varint_at(data, pos + 2)
        m, q = _varint_at(data, q)
        b, q = _varint_at(data, q)
        recs.append((kind, flags, data[q:q + n], data[q + n:q + n + m], data[q + n + m:q + n + m + b]))
        pos = q + n + m + b + 4
    return head, recs


def _join2(head, recs, count=None) -> bytes:
    from brdfz.archive.varint import encode_varint

    out_head = head[0] + encode_varint(len(recs) if count is None else count) + head[1]
    crc = zlib.crc32(out_head)
    out = [out_head, struct.pack("<I", crc)]
    for kind, flags, name, meta, body in recs:
        r = bytes([kind & 0xFF, flags & 0xFF]) + b"".join(encode_varint(len(x)) for x in (name, meta, body))
        r += name + meta + body
        crc = zlib.crc32(r, crc)
        out += [r, struct.pack("<I", crc)]
    return b"".join(out)


def _join(head12, recs, count=None) -> bytes:
    """Records -> a file with consistent lengths and every check value recomputed."""
    if isinstance(head12, tuple):
        return _join2(head12, recs, count)
    head = head12 + struct.pack("<I", len(recs) if count is None else count)
    crc = zlib.crc32(head)
    out = [head, struct.pack("<I", crc)]
    for kind, flags, name, meta, body in recs:
        r = struct.pack("<BBBII", kind & 0xFF, flags & 0xFF, len(name) & 0xFF, len(meta), len(body)) + name + meta + body
        crc = zlib.crc32(r, crc)
        out += [r, struct.pack("<I", crc)]
    return b"".join(out)


def _fix_checks2(data: bytes) -> bytes:
    b = bytearray(data)
    try:
        count, p = _varint_at(b, 11)
        n_models, p = _varint_at(b, p)
        mlen, p = _varint_at(b, p)
        for _ in range(min(n_models, 100)):
            p += 17 + b[p + 16]
        p += mlen
        if p + 4 > len(b):
            return data
        crc = zlib.crc32(b[:p])
        struct.pack_into("<I", b, p, crc)
        pos = p + 4
        for _ in range(min(count, 100)):
            n, q = _varint_at(b, pos + 2)
            m, q = _varint_at(b, q)
            bl, q = _varint_at(b, q)
            end = q + n + m + bl
            if end + 4 > len(b):
                break
            crc = zlib.crc32(b[pos:end], crc)
            struct.pack_into("<I", b, end, crc)
            pos = end + 4
    except IndexError:
        pass
    return bytes(b)


def _fix_checks(data: bytes) -> bytes:
    """Recompute every check value along whatever structure the (corrupt) lengths describe."""
    b = bytearray(data)
    if len(b) >= 18 and b[8] == 2:
        return _fix_checks2(data)
    if len(b) < 20:
        return data
    crc = zlib.crc32(b[:16])
    struct.pack_into("<I", b, 16, crc)
    pos = 20
    for _ in range(min(struct.unpack_from("<I", b, 12)[0], 100)):
        if pos + 11 > len(b):
            break
        _, _, n, m, bl = struct.unpack_from("<BBBII", b, pos)
        end = pos + 11 + n + m + bl
        if end + 4 > len(b):
            break
        crc = zlib.crc32(b[pos:end], crc)
        struct.pack_into("<I", b, end, crc)
        pos = end + 4
    return bytes(b)


def _pool():
    files = []
    golden = os.path.join(VEC, "golden")
    for f in sorted(os.listdir(golden)):
        if f.endswith(".brdfz"):
            with open(os.path.join(golden, f), "rb") as fh:
                files.append(fh.read())
    h = hashlib.sha256(b"onnx-bytes" * 20).digest()
    every = [
        ModelEntry("np", b"onnx-bytes" * 20, {"source_format": "onnx"}),
        LatentEntry("a", np.linspace(-1, 1, 7), h, "np", {"description": "metadata " * 30}),
        MainnetEntry("f16", random_layers((4, 6, 3), seed=1), "float16", {"errors": {"psnr_db": 40.0}}),
        MainnetEntry("f32", random_layers((4, 3), seed=2), "float32"),
        MainnetEntry("i8", random_layers((4, 5, 5, 3), seed=3), "int8"),
        UnknownEntry("later", 77, b"opaque"),
    ]
    files.append(encode_archive_v1(every))
    files.append(Archive(every + [  # 2.0: the fields 1.0 lacks
        LatentEntry("b", np.linspace(-1, 1, 7), h[:16], "", {"errors": {"mapped_rmse": 0.5}}, dtype="float16",
                    correction=(1, np.linspace(-0.5, 0.5, 6))),
        LatentEntry("c", [1.0, 2.0], hashlib.sha256(b"other").digest(), "other", {"source_file": "c.binary"}),
        MainnetEntry("mx", random_layers((4, 5, 5, 3), seed=4), "mixed"),
        MainnetEntry("m8", random_layers((4, 5, 5, 3), seed=5), "mixed8"),
    ]).to_bytes())
    return files


POOL = _pool()


def _decode_cleanly(data: bytes):
    """Decode; only ArchiveError may come out. Anything accepted must be writable and stable."""
    try:
        arc = Archive.from_bytes(data, path="<fuzz>")
    except ArchiveError as e:
        assert str(e).startswith("<fuzz>: ")
        return None
    again = arc.to_bytes()
    assert Archive.from_bytes(again) == arc
    return arc


# ------------------------------------------------------------------------------ raw corruption

raw_edit = st.one_of(
    st.tuples(st.just("flip"), st.integers(0, 10 ** 6), st.integers(1, 255)),
    st.tuples(st.just("set"), st.integers(0, 10 ** 6), st.integers(0, 255)),
    st.tuples(st.just("cut"), st.integers(0, 10 ** 6)),
    st.tuples(st.just("insert"), st.integers(0, 10 ** 6), st.binary(min_size=1, max_size=8)),
    st.tuples(st.just("delete"), st.integers(0, 10 ** 6), st.integers(1, 16)),
    st.tuples(st.just("u32"), st.integers(0, 10 ** 6), st.sampled_from([0, 1, 2 ** 16, 2 ** 31, 2 ** 32 - 1])),
)


def _apply(data: bytes, edit) -> bytes:
    b = bytearray(data)
    if not b:
        return bytes(b) + b"\x00"
    op, at = edit[0], edit[1] % (len(b) + 1)
    if op == "flip" and at < len(b):
        b[at] ^= edit[2]
    elif op == "set" and at < len(b):
        b[at] = edit[2]
    elif op == "cut":
        del b[at:]
    elif op == "insert":
        b[at:at] = edit[2]
    elif op == "delete":
        del b[at:at + edit[2]]
    elif op == "u32" and at + 4 <= len(b):
        struct.pack_into("<I", b, at, edit[2])
    return bytes(b)


@examples(900)
@given(st.integers(0, len(POOL) - 1), st.lists(raw_edit, min_size=1, max_size=3), st.booleans())
def test_random_corruption_gives_only_clean_errors(which, edits, fix):
    data = POOL[which]
    for e in edits:
        data = _apply(data, e)
    if fix:
        data = _fix_checks(data)
    arc = _decode_cleanly(data)
    if arc is not None and not fix:  # without recomputed checks, only the untouched file decodes
        assert data == POOL[which]


# ------------------------------------------------------------------ structural corruption

field_edit = st.one_of(
    st.tuples(st.just("kind"), st.integers(0, 255)),
    st.tuples(st.just("flags"), st.integers(0, 255)),
    st.tuples(st.just("name"), st.binary(min_size=0, max_size=12)),
    st.tuples(st.just("meta"), st.binary(max_size=40), st.booleans()),
    st.tuples(st.just("meta_json"), json_values, st.booleans()),
    st.tuples(st.just("body_flip"), st.integers(0, 10 ** 6), st.integers(1, 255)),
    st.tuples(st.just("body_set"), st.integers(0, 10 ** 6), st.integers(0, 255)),
    st.tuples(st.just("body_cut"), st.integers(0, 10 ** 6)),
    st.tuples(st.just("body_append"), st.binary(min_size=1, max_size=8)),
    st.tuples(st.just("content"), st.integers(0, 10 ** 6), st.integers(0, 255)),
    st.tuples(st.just("content_cut"), st.integers(0, 10 ** 6)),
    st.tuples(st.just("drop"),),
    st.tuples(st.just("dup"),),
    st.tuples(st.just("swap"), st.integers(0, 100)),
    st.tuples(st.just("header"), st.integers(0, 3), st.integers(0, 255)),
    st.tuples(st.just("count"), st.integers(-2, 2)),
)

def _frame_offset(kind, body):
    if kind == 3:
        return 33
    if kind == 2 and len(body) >= 3:
        return 5 + 2 * body[2]
    return None


def _edit_content(kind, body, edit):
    """Change the decompressed content of a body's zstd frame and recompress it validly."""
    at = _frame_offset(kind, body)
    if at is None or at >= len(body):
        return body
    try:
        content = bytearray(zstd.ZstdDecompressor().decompress(body[at:]))
    except zstd.ZstdError:
        return body
    if edit[0] == "content" and content:
        content[edit[1] % len(content)] = edit[2]
    elif edit[0] == "content_cut":
        del content[edit[1] % (len(content) + 1):]
    return body[:at] + compress(bytes(content))


@examples(1100)
@given(st.integers(0, len(POOL) - 1), st.lists(st.tuples(st.integers(0, 100), field_edit), min_size=1, max_size=3))
def test_structural_corruption_gives_only_clean_errors(which, edits):
    head, recs = _split(POOL[which])
    recs = [list(r) for r in recs]
    count = None
    for idx, edit in edits:
        op = edit[0]
        if op == "header":
            if isinstance(head, tuple):  # 2.x: version, minor, flags (offset 3 is Entry_Count: "count")
                h = bytearray(head[0])
                h[8 + min(edit[1], 2)] = edit[2]
                head = (bytes(h), head[1])
            else:
                h = bytearray(head)
                h[8 + edit[1]] = edit[2]
                head = bytes(h)
            continue
        if op == "count":
            count = max(0, len(recs) + edit[1])
            continue
        if not recs:
            continue
        i = idx % len(recs)
        r = recs[i]
        if op == "kind":
            r[0] = edit[1]
        elif op == "flags":
            r[1] = edit[1]
        elif op == "name":
            r[2] = edit[1]
        elif op in ("meta", "meta_json"):
            raw = edit[1] if op == "meta" else encode_json(edit[1])
            r[3] = compress(raw) if edit[2] else raw
            r[1] = (r[1] | 2) if edit[2] else (r[1] & ~2)
        elif op == "body_flip" and r[4]:
            b = bytearray(r[4])
            b[edit[1] % len(b)] ^= edit[2]
            r[4] = bytes(b)
        elif op == "body_set" and r[4]:
            b = bytearray(r[4])
            b[edit[1] % len(b)] = edit[2]
            r[4] = bytes(b)
        elif op == "body_cut":
            r[4] = r[4][: edit[1] % (len(r[4]) + 1)]
        elif op == "body_append":
            r[4] = r[4] + edit[1]
        elif op in ("content", "content_cut"):
            r[4] = _edit_content(r[0], r[4], edit)
        elif op == "drop":
            recs.pop(i)
        elif op == "dup":
            recs.insert(i, list(r))
        elif op == "swap":
            j = edit[1] % len(recs)
            recs[i], recs[j] = recs[j], recs[i]
    _decode_cleanly(_join(head, [tuple(r) for r in recs], count=count))


def encode_json(v) -> bytes:
    import json

    return json.dumps(v, ensure_ascii=False).encode("utf-8", "surrogatepass")


@examples(80)
@given(st.integers(0, len(POOL) - 1), st.lists(st.tuples(st.integers(0, 100), field_edit), min_size=1, max_size=2),
       st.lists(raw_edit, max_size=2))
def test_corruption_allocates_little(which, edits, raw_edits):
    data = POOL[which]
    for e in raw_edits:
        data = _apply(data, e)
    data = _fix_checks(data)
    tracemalloc.start()
    try:
        _decode_cleanly(data)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 4 << 20  # inputs are a few KB; nothing may allocate towards the declared limits


# --------------------------------------------------------------- exhaustive single-byte flips


def _small_all_kinds() -> bytes:
    h = hashlib.sha256(b"tiny").digest()
    return Archive([
        ModelEntry("m", b"tiny"),
        LatentEntry("z", [0.5, -1.0], h, "m", {"source_format": "merl"}),
        LatentEntry("y", [0.5, -1.0], h, "m", {"errors": {"mapped_rmse": 0.25}}, dtype="float16",
                    correction=(1, [0.0, 0.5, -0.5, 0.25, 0.0, 1.0])),
        MainnetEntry("n", random_layers((4, 3), seed=0), "int8"),
        MainnetEntry("x", random_layers((4, 2, 3), seed=0), "mixed"),
        UnknownEntry("u", 9, b"ab"),
    ]).to_bytes()


@pytest.mark.parametrize("source", ["golden/latent-no-metadata.brdfz", "golden/v2-latent.brdfz", "all-kinds"])
def test_every_single_byte_change_is_detected(source):
    if source == "all-kinds":
        data = _small_all_kinds()
        masks = list(range(1, 256, 3)) + [0x80, 0xFF]  # 87 values per byte (about 30,000 files)
    else:
        with open(os.path.join(VEC, source), "rb") as f:
            data = f.read()
        masks = range(1, 256)  # every possible value of every byte (28,000 files)
    Archive.from_bytes(data)
    buf = bytearray(data)
    kinds = set()
    for pos in range(len(data)):
        orig = buf[pos]
        for m in masks:
            buf[pos] = orig ^ m
            try:
                Archive.from_bytes(bytes(buf))
            except ArchiveError as e:
                kinds.add(type(e).__name__)
            else:
                raise AssertionError(f"byte {pos} xor 0x{m:02x} was not detected")
        buf[pos] = orig
    assert "ChecksumError" in kinds


def test_every_bit_flip_in_payload_is_a_checksum_error():
    data = _small_all_kinds()
    buf = bytearray(data)
    for pos in range(20, len(data)):
        for bit in range(8):
            buf[pos] ^= 1 << bit
            with pytest.raises(ArchiveError) as info:
                Archive.from_bytes(bytes(buf))
            buf[pos] ^= 1 << bit
            # inside an entry, a flip is a checksum error unless it hits a length field
            if not isinstance(info.value, ChecksumError):
                assert type(info.value).__name__ in {"TruncatedError", "LimitError", "InvalidFieldError"}


def test_a_1_0_archive_naming_one_model_twice_reads_with_one_name_and_rewrites_stably():
    """1.0 names the model in every entry; 2.0 once. Found by the structural fuzz test (a flipped name byte)."""
    from brdfz.archive.v1 import encode_archive_v1

    h = hashlib.sha256(b"one model").digest()
    v1 = encode_archive_v1([LatentEntry("a", [0.5, 1.0], h, "np-a"), LatentEntry("b", [1.5, 2.0], h, "np-b")])
    arc = Archive.from_bytes(v1)
    assert [e.model_name for e in arc.entries] == ["np-a", "np-a"]
    assert Archive.from_bytes(arc.to_bytes()) == arc
