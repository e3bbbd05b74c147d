"""The .brdfz archive format: golden and malformed vectors, limits, API, mainNet reference."""

from __future__ import annotations

import hashlib
import importlib.util
import io
import json
import os
import struct
import sys
import tracemalloc
import zlib

import numpy as np
import pytest
import zstandard as zstd

from brdfz.archive import (
    MAGIC, METADATA_SCHEMA, Archive, ArchiveError, BadMagicError, ChecksumError, CompressionError,
    EntryNotFoundError, InvalidEntryError, InvalidFieldError, LatentEntry, LimitError, MainnetEntry,
    MetadataError, ModelEntry, ModelHashError, ReservedBitError, TrailingDataError, TruncatedError,
    UnknownKindError, UnsupportedVersionError, entry_size, name_problem, read_archive, write_archive,
)
from brdfz.archive import layout as L
from brdfz.archive.entries import UnknownEntry
from brdfz.archive.metadata import SchemaViolation, decode_metadata, encode_metadata, validate_metadata
from brdfz.archive.v1 import encode_archive_v1
from brdfz.archive.v2 import encode_archive
from brdfz.archive.weights import dequantize_int8, int8_scale, quantize_int8
from brdfz.mainnet import (
    DEFAULT_WIDTHS, mainnet_brdf, mainnet_eval, mainnet_features, map_output, param_count, random_layers,
    residual_eval, unmap_output,
)
from brdfz.errors import BrdfzError, FormatError, OutputExistsError

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SPEC = os.path.join(ROOT, "spec")
VEC = os.path.join(SPEC, "vectors")

CATEGORIES = {
    "bad_magic": BadMagicError, "truncated": TruncatedError, "unsupported_version": UnsupportedVersionError,
    "checksum": ChecksumError, "reserved_bit": ReservedBitError, "limit": LimitError,
    "unknown_kind": UnknownKindError, "invalid_field": InvalidFieldError, "trailing_data": TrailingDataError,
    "compression": CompressionError, "metadata": MetadataError, "model_hash": ModelHashError,
}


def _load(name):
    with open(os.path.join(VEC, name), encoding="utf-8") as f:
        return json.load(f)


GOLDEN = _load("golden/manifest.json")
MALFORMED = _load("malformed/manifest.json")["malformed"]
SAME_ZSTD = GOLDEN["zstd_version"] == ".".join(map(str, zstd.ZSTD_VERSION))
H = hashlib.sha256(b"model").digest()


def _bytes(rel):
    with open(os.path.join(VEC, rel), "rb") as f:
        return f.read()


# ----------------------------------------------------------------------------- golden vectors


@pytest.mark.parametrize("row", GOLDEN["golden"], ids=lambda r: os.path.basename(r["file"]))
def test_golden_vector(row):
    data = _bytes(row["file"])
    assert hashlib.sha256(data).hexdigest() == row["sha256"]
    exp = _load(row["expected"])
    arc = Archive.from_bytes(data, path=row["file"])
    assert arc.version[0] == int(exp["format_version"][0])  # any minor of the vector's major version
    entries = [e for e in arc.entries if not isinstance(e, UnknownEntry)]
    assert [e.name for e in entries] == [d["name"] for d in exp["entries"]]
    skipped = [{"index": i, "name": e.name, "kind": e.kind_code} for i, e in enumerate(arc.entries) if isinstance(e, UnknownEntry)]
    assert skipped == exp["skipped"]
    for e, d in zip(entries, exp["entries"]):
        assert e.kind == d["kind"]
        assert e.metadata == d["metadata"]
        if d["kind"] == "latent":
            assert e.dim == d["dim"]
            assert e.z.astype("<f4").tobytes().hex() == d["z_le_hex"]
            assert e.z.tolist() == d["z"]
            assert e.model_hash.hex() == d.get("model_sha256", d.get("model_id")) and e.model_name == d["model_name"]
            if exp["format_version"] == "2.0":
                assert e.dtype == d["dtype"]
                if d["correction"] is None:
                    assert e.correction is None
                else:
                    assert e.correction[0] == d["correction"]["kind"]
                    assert e.correction[1].tolist() == d["correction"]["values"]
                if d.get("residual") is None:
                    assert e.residual is None
                else:
                    r, rd = e.residual, d["residual"]
                    assert r.dtype == rd["dtype"] and list(r.widths) == rd["widths"] and r.n_params == rd["params"]
                    assert hashlib.sha256(r.quantized_bytes).hexdigest() == rd["payload_sha256"]
                    for (W, b), ld in zip(r.layers, rd["layers"]):
                        assert np.array_equal(W, np.array(ld["W"], dtype=np.float32))
                        assert np.array_equal(b, np.array(ld["b"], dtype=np.float32))
                    ang = np.array(rd["eval"]["angles"])
                    x = mainnet_features(ang[:, 0], ang[:, 1], ang[:, 2])
                    got = residual_eval(r, x)
                    assert _within("y", got, rd["eval"]["r"])  # a residual's output, tolerance of y
                    assert (np.array(rd["eval"]["r"]) < 0).any()  # no last ReLU: negative values survive
        elif d["kind"] == "mainnet":
            assert e.dtype == d["dtype"] and list(e.widths) == d["widths"] and e.n_params == d["params"]
            assert hashlib.sha256(e.quantized_bytes).hexdigest() == d["payload_sha256"]
            for (W, b), ld in zip(e.layers, d["layers"]):
                if e.dtype == "int8":
                    wq = np.float32(ld["W_scale"]) * np.array(ld["W_q"], dtype=np.float32)
                    bq = np.float32(ld["b_scale"]) * np.array(ld["b_q"], dtype=np.float32)
                    assert np.array_equal(W, wq) and np.array_equal(b, bq)
                else:
                    assert np.array_equal(W, np.array(ld["W"], dtype=np.float32))
                    assert np.array_equal(b, np.array(ld["b"], dtype=np.float32))
            ev = d["eval"]
            ang = np.array(ev["angles"])
            x = mainnet_features(ang[:, 0], ang[:, 1], ang[:, 2])
            # brdfz's float32 reader meets the tolerance of spec section 16, as any reader must
            assert _within("x", x, ev["x"])
            assert _within("y", mainnet_eval(e, x), ev["y"])
            assert _within("f_r", mainnet_brdf(e, ang[:, 0], ang[:, 1], ang[:, 2]), ev["f_r"])
            assert ev["f_r"][-1] == [0.0, 0.0, 0.0]  # the below-horizon sample
        elif d["kind"] == "model":
            assert e.sha256_hex == d["sha256"] and len(e.onnx_bytes) == d["model_bytes"]
            assert e.onnx_bytes.hex() == d["content_hex"]
    assert len(data) == arc.header_size + sum(arc.sizes) == exp["file_bytes"]
    if exp["canonical"]:
        assert arc.sizes == exp["entry_sizes"]
        if SAME_ZSTD:  # canonical: read -> write (with the writer of the file's version) is byte-exact
            writer = encode_archive_v1 if exp["format_version"] == "1.0" else encode_archive
            assert writer(arc.entries) == data
    # any valid file: write -> read -> write is byte-exact and keeps the entries
    again = arc.to_bytes()
    assert Archive.from_bytes(again).to_bytes() == again
    assert Archive.from_bytes(again) == arc


def test_golden_archives_rebuilt_byte_exact():
    if not SAME_ZSTD:
        pytest.skip(f"vectors made with zstd {GOLDEN['zstd_version']}, this is {zstd.ZSTD_VERSION}")
    # from the generator's inputs (no reading back): the writer is deterministic
    mv = _generator()
    for name, (raw, _exp, _desc) in mv.golden().items():
        assert raw == _bytes(f"golden/{name}.brdfz"), name


def _generator():
    spec = importlib.util.spec_from_file_location("make_vectors", os.path.join(VEC, "make_vectors.py"))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_vectors_are_up_to_date(tmp_path):
    if not SAME_ZSTD:
        pytest.skip("different zstd version: compressed bytes may differ")
    _generator().write_all(str(tmp_path))
    for sub in ("golden", "malformed"):
        made = sorted(os.listdir(tmp_path / sub))
        assert made == sorted(f for f in os.listdir(os.path.join(VEC, sub)) if f.endswith((".brdfz", ".json")))
        for f in made:
            new, old = (tmp_path / sub / f).read_bytes(), _bytes(f"{sub}/{f}")
            if f.endswith(".brdfz"):  # archive bytes are the contract: exact
                assert new == old, f"{sub}/{f} is stale: rerun make_vectors.py"
            else:  # expected contents: the same values (eval numbers are exactly rounded, see exact_eval.py)
                assert json.loads(new) == json.loads(old), f"{sub}/{f} is stale: rerun make_vectors.py"
    assert (tmp_path / "README.md").read_text() == open(os.path.join(VEC, "README.md")).read()


def test_vector_eval_values_do_not_depend_on_numpy_simd(tmp_path):
    """The eval values come from decimal and rational arithmetic: regenerating them with numpy's
    SIMD paths switched off gives the same JSON (numpy's own float64 output may change there)."""
    env = dict(os.environ, NPY_DISABLE_CPU_FEATURES=_disable_simd(), OPENBLAS_CORETYPE="Prescott")
    if not env["NPY_DISABLE_CPU_FEATURES"]:
        pytest.skip("this numpy has no optional SIMD features to switch off")
    import subprocess
    subprocess.run([sys.executable, os.path.join(VEC, "make_vectors.py"), "--out", str(tmp_path)],
                   check=True, env=env, capture_output=True)
    for row in GOLDEN["golden"]:
        if "mainnet" in row["file"] or "library" in row["file"]:
            assert json.loads((tmp_path / row["expected"]).read_text()) == _load(row["expected"]), row["expected"]


def test_exact_eval_agrees_with_float64_arithmetic():
    """The decimal/rational reference of the vectors is the float64 computation, less its rounding."""
    sys.path.insert(0, VEC)
    import exact_eval

    rng = np.random.default_rng(3)
    ang = np.stack([rng.uniform(0, 1.5, 40), rng.uniform(0, 1.5, 40), rng.uniform(0, 3.1, 40)], -1)
    layers = random_layers(DEFAULT_WIDTHS, seed=11)
    ev = exact_eval.eval_at(layers, ang.tolist())
    x = mainnet_features(ang[:, 0], ang[:, 1], ang[:, 2])
    assert np.all(np.abs(np.array(ev["x"], np.float32).view(np.int32) - x.view(np.int32)) <= 1)  # <= 1 ulp
    h = np.array(ev["x"], np.float64)
    for W, b in layers:
        h = np.maximum(h @ W.astype(np.float64) + b, 0.0)
    np.testing.assert_allclose(ev["y"], h, rtol=1e-12, atol=1e-14)
    ci = np.cos(ang[:, 0]) * np.cos(ang[:, 1]) - np.sin(ang[:, 0]) * np.sin(ang[:, 1]) * np.cos(ang[:, 2])
    co = np.cos(ang[:, 0]) * np.cos(ang[:, 1]) + np.sin(ang[:, 0]) * np.sin(ang[:, 1]) * np.cos(ang[:, 2])
    above = (ci > 0) & (co > 0)
    assert 5 < above.sum() < 40
    f = np.where(above[:, None], unmap_output(np.array(ev["y"])), 0.0)
    np.testing.assert_allclose(ev["f_r"], f, rtol=1e-12, atol=0)


def _disable_simd() -> str:
    """numpy's dispatched (non-baseline) CPU features present on this machine."""
    from numpy._core._multiarray_umath import __cpu_baseline__, __cpu_dispatch__, __cpu_features__
    return " ".join(f for f in __cpu_dispatch__ if __cpu_features__.get(f) and f not in __cpu_baseline__)


def _within(quantity, got, expected) -> bool:
    tol = GOLDEN["eval_tolerance"][quantity]
    got, expected = np.asarray(got, np.float64), np.asarray(expected, np.float64)
    return bool(np.all(np.abs(got - expected) <= tol["rel"] * np.abs(expected) + tol["abs"]))


def test_vectors_are_small():
    total = sum(os.path.getsize(os.path.join(d, f)) for d, _, fs in os.walk(VEC) for f in fs if "__pycache__" not in d)
    assert total < 240_000  # 1.0 and 2.0 vectors (2.0 added about 30 KB)


# -------------------------------------------------------------------------- malformed vectors


@pytest.mark.parametrize("row", MALFORMED, ids=lambda r: os.path.basename(r["file"]))
def test_malformed_vector(row):
    data = _bytes(row["file"])
    cls = CATEGORIES[row["error"]]
    with pytest.raises(ArchiveError) as info:
        Archive.from_bytes(data, path=row["file"])
    assert type(info.value) is cls, f"{type(info.value).__name__}: {info.value}"
    assert row["message"] in str(info.value)
    assert str(info.value).startswith(row["file"] + ": ")
    assert isinstance(info.value, FormatError)


def test_every_category_has_vectors():
    assert {r["error"] for r in MALFORMED} == set(CATEGORIES)


def test_readme_lists_every_vector():
    readme = open(os.path.join(VEC, "README.md"), encoding="utf-8").read()
    for row in MALFORMED + GOLDEN["golden"]:
        assert f"`{row['file']}`" in readme


@pytest.mark.parametrize("name", ["decoded-total-oversized", "model-oversized", "mainnet-params-oversized",
                                  "metadata-zstd-oversized", "count-oversized"])
def test_hostile_sizes_allocate_nothing(name):
    data = _bytes(f"malformed/{name}.brdfz")
    tracemalloc.start()
    try:
        with pytest.raises(LimitError):
            Archive.from_bytes(data)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 1 << 20


# --------------------------------------------------------------------------------- layout


def test_magic_is_not_text():
    assert MAGIC == bytes.fromhex("9e42525a0d0a1a0a")
    with pytest.raises(UnicodeDecodeError):
        MAGIC.decode("utf-8")
    assert MAGIC[0] >= 0x80
    assert not 0xC2 <= MAGIC[0] <= 0xF4  # not a UTF-8 lead byte


def test_empty_archive_layout():
    data = encode_archive_v1([])
    assert data[:8] == MAGIC and data[8:10] == b"\x01\x00" and data[10:16] == bytes(6)
    assert struct.unpack("<I", data[16:20])[0] == zlib.crc32(data[:16])
    assert len(data) == 20
    assert Archive.from_bytes(data).entries == []
    data = Archive().to_bytes()  # 2.0: version, flags, three 1-byte varints (0 entries, 0 models, no metadata)
    assert data[:8] == MAGIC and data[8:14] == b"\x02\x00\x00\x00\x00\x00" and len(data) == 18
    assert struct.unpack("<I", data[14:18])[0] == zlib.crc32(data[:14])
    assert Archive.from_bytes(data).version == (2, 0)


def test_running_crc_layout():
    arc = Archive([LatentEntry("a", [1, 2], H, "m"), MainnetEntry("b", random_layers((4, 3)), "float16")])
    data = encode_archive_v1(arc.entries)
    arc = Archive.from_bytes(data)
    pos, crc = 20, zlib.crc32(data[:16])
    assert struct.unpack_from("<I", data, 16)[0] == crc
    for size in arc.sizes:
        crc = zlib.crc32(data[pos:pos + size - 4], crc)
        assert struct.unpack_from("<I", data, pos + size - 4)[0] == crc
        pos += size
    assert pos == len(data)
    assert crc == zlib.crc32(b"".join([data[:16]] + [data[p:p + s - 4] for p, s in _spans(arc)]))


def _spans(arc):
    pos = 20
    for s in arc.sizes:
        yield pos, s
        pos += s


def test_latent_body_layout():
    z = np.array([0.5, -2.0, 3.25], dtype=np.float32)
    e = LatentEntry("gold", z, H, "np-v1")
    data = encode_archive_v1([e])
    kind, flags, nlen, mlen, blen = struct.unpack_from("<BBBII", data, 20)
    assert (kind, flags, nlen, mlen, blen) == (1, 0, 4, 0, 34 + 5 + 12)
    body = data[35:35 + blen]
    assert body[0] == 3 and body[1] == 5 and body[2:34] == H and body[34:39] == b"np-v1"
    assert np.frombuffer(body[39:], "<f4").tolist() == z.tolist()
    assert Archive.from_bytes(data).sizes == [11 + 4 + blen + 4] == [len(data) - 20]


def test_mainnet_body_layout():
    layers = random_layers((4, 5, 3), seed=2)
    e = MainnetEntry("n", layers, "float32")
    data = encode_archive_v1([e])
    body = data[20 + 12:-4]
    assert body[:3] == bytes([1, 1, 2]) and struct.unpack_from("<3H", body, 3) == (4, 5, 3)
    payload = zstd.ZstdDecompressor().decompress(body[9:])
    expect = b"".join(np.asarray(t, "<f4").tobytes() for W, b in layers for t in (W, b))
    assert payload == expect and len(payload) == 4 * param_count((4, 5, 3))
    p = zstd.get_frame_parameters(body[9:])
    assert p.has_checksum and p.content_size == len(payload) and p.dict_id == 0


def test_int8_payload_layout():
    layers = random_layers((4, 2, 3), seed=3)
    e = MainnetEntry("n", layers, "int8")
    raw = e.quantized_bytes
    assert len(raw) == 4 * 4 + param_count((4, 2, 3))
    scales = np.frombuffer(raw[:16], "<f4")
    q = np.frombuffer(raw[16:24], np.int8).reshape(4, 2)
    assert np.array_equal(e.stored_layers()[0][0], scales[0] * q.astype(np.float32))
    assert np.abs(q).max() == 127 and -128 not in np.frombuffer(raw[16:], np.int8)


def test_unknown_kind_is_kept_and_rewritten():
    data = _bytes("golden/unknown-optional-kind.brdfz")
    arc = Archive.from_bytes(data)
    unk = arc.unknown()[0]
    assert unk.kind_code == 200 and unk.body.startswith(b"\x01\x02\x03")
    assert encode_archive_v1(arc.entries) == data or not SAME_ZSTD
    again = Archive.from_bytes(arc.to_bytes())  # and into 2.0, kept
    assert again.unknown()[0] == unk and again.version == (2, 0)


# ------------------------------------------------------------------------------------- limits


def _raw_archive(records, count=None):
    head = MAGIC + b"\x01\x00\x00\x00" + struct.pack("<I", len(records) if count is None else count)
    crc = zlib.crc32(head)
    out = [head, struct.pack("<I", crc)]
    for r in records:
        crc = zlib.crc32(r, crc)
        out += [r, struct.pack("<I", crc)]
    return b"".join(out)


def test_entry_count_limit_boundary():
    with pytest.raises(TruncatedError):  # at the limit: allowed, but the entries are missing
        Archive.from_bytes(_raw_archive([], count=L.MAX_ENTRIES))
    with pytest.raises(LimitError, match="65537 exceeds"):
        Archive.from_bytes(_raw_archive([], count=L.MAX_ENTRIES + 1))


def test_entry_count_limit_enforced(monkeypatch):
    monkeypatch.setattr(L, "MAX_ENTRIES", 3)
    entries = [LatentEntry(f"e{i}", [i], H, "m") for i in range(4)]
    Archive.from_bytes(Archive(entries[:3]).to_bytes())
    with pytest.raises(InvalidEntryError):
        Archive(entries)
    with pytest.raises(LimitError):
        Archive.from_bytes(_raw_archive([b"\x01\x00\x01" + bytes(8) + b"x"] * 4))


def test_decoded_total_limit(monkeypatch):
    arc = Archive([ModelEntry(f"m{i}", bytes([i]) * 1000) for i in range(3)])
    data = arc.to_bytes()
    monkeypatch.setattr(L, "MAX_DECODED_TOTAL", 2999)
    with pytest.raises(LimitError, match="3000 bytes in all"):
        Archive.from_bytes(data)
    with pytest.raises(InvalidEntryError):
        arc.to_bytes()


def test_file_size_limit_checked_before_reading(tmp_path):
    p = tmp_path / "huge.brdfz"
    with open(p, "wb") as f:
        f.truncate(L.MAX_FILE_SIZE + 1)  # sparse: nothing is written or read
    with pytest.raises(LimitError, match="exceeds|limit"):
        read_archive(str(p))


def test_name_and_size_limits_on_write():
    with pytest.raises(InvalidEntryError):
        LatentEntry("x" * 256, [0.0], H, "m")
    LatentEntry("é" * 127, [0.0], H, "m")  # 254 bytes
    with pytest.raises(InvalidEntryError):
        LatentEntry("é" * 128, [0.0], H, "m")  # 256 bytes
    with pytest.raises(InvalidEntryError):
        LatentEntry("z", np.zeros(65), H, "m")
    with pytest.raises(InvalidEntryError):
        LatentEntry("z", np.zeros(0), H, "m")
    with pytest.raises(InvalidEntryError):
        MainnetEntry("n", random_layers((4, 1000, 1000, 3)), "float16")
    with pytest.raises(InvalidEntryError):
        LatentEntry("z", [0.0], H, "m", {"extra": "x" * 70000})


# ----------------------------------------------------------------------------- entries & API


@pytest.mark.parametrize("name,ok", [
    ("gold", True), ("metals/gold", True), ("a b", True), ("Ünïcødé", True), ("..a", True), ("a.b", True),
    ("", False), ("/abs", False), ("a/", False), ("a//b", False), ("../x", False), ("a/../b", False),
    ("a/./b", False), (".", False), ("..", False), ("a\x00b", False), ("tab\t", False), ("\x7f", False),
    ("\x85", False), ("back\\slash", False), ("x" * 255, True), ("x" * 256, False), ("\ud800", False),
])
def test_entry_names(name, ok):
    assert (name_problem(name) is None) == ok


def test_archive_api():
    lat = LatentEntry("gold", np.arange(7), H, "np-7d")
    net = MainnetEntry("gold.mlp", random_layers(), "int8")
    model = ModelEntry("np-7d", b"model")
    arc = Archive([lat, net])
    assert arc.names() == ["gold", "gold.mlp"] and len(arc) == 2 and "gold" in arc
    assert arc.get("gold") is lat and arc.get("nope") is None and arc.get("nope", 5) == 5
    assert arc["gold"] is lat
    with pytest.raises(EntryNotFoundError, match="entry 'nope' not found"):
        arc["nope"]
    assert not arc.is_self_contained()
    arc.add(model)
    assert arc.model_for(lat) is model and arc.is_self_contained()
    assert arc.latents() == [lat] and arc.mainnets() == [net] and arc.models() == [model]
    with pytest.raises(InvalidEntryError, match="already exists"):
        arc.add(LatentEntry("gold", [1.0], H, "x"))
    new = LatentEntry("gold", [1.0], H, "x")
    arc.add(new, replace=True)
    assert arc.names() == ["gold", "gold.mlp", "np-7d"] and arc.get("gold") is new
    with pytest.raises(InvalidEntryError, match="same SHA-256"):
        arc.add(ModelEntry("other-name", b"model"))
    assert arc.remove("gold.mlp") is net and arc.names() == ["gold", "np-7d"]
    with pytest.raises(EntryNotFoundError):
        arc.remove("gold.mlp")
    assert issubclass(EntryNotFoundError, BrdfzError) and issubclass(InvalidEntryError, ValueError)
    back = Archive.from_bytes(arc.to_bytes())
    assert back == arc and back.sizes == arc.entry_sizes()


def test_entries_are_immutable_copies():
    z = np.arange(3, dtype=np.float32)
    e = LatentEntry("a", z, H, "m")
    z[0] = 99
    assert e.z[0] == 0
    with pytest.raises(ValueError):
        e.z[0] = 1
    layers = random_layers((4, 3))
    n = MainnetEntry("n", layers, "float32")
    with pytest.raises(ValueError):
        n.layers[0][0][0, 0] = 1


def test_entry_validation_errors():
    with pytest.raises(InvalidEntryError, match="32 bytes"):
        LatentEntry("a", [0.0], b"short", "m")
    with pytest.raises(InvalidEntryError, match="NaN"):
        LatentEntry("a", [np.nan], H, "m")
    with pytest.raises(InvalidEntryError, match="NaN"):
        LatentEntry("a", [1e39], H, "m")  # overflows float32
    with pytest.raises(InvalidEntryError, match="model name"):
        LatentEntry("a", [0.0], H, "m\n")
    with pytest.raises(InvalidEntryError, match="start with 4"):
        MainnetEntry("n", random_layers((5, 3)))
    with pytest.raises(InvalidEntryError, match="previous layer"):
        MainnetEntry("n", [random_layers((4, 5))[0], random_layers((4, 3))[0]])
    with pytest.raises(InvalidEntryError, match="float16 range"):
        MainnetEntry("n", [(np.full((4, 3), 70000.0), np.zeros(3))], "float16")
    with pytest.raises(InvalidEntryError, match="dtype"):
        MainnetEntry("n", random_layers((4, 3)), "bfloat16")
    with pytest.raises(InvalidEntryError, match="metadata"):
        LatentEntry("a", [0.0], H, "m", {"colour": "gold"})
    with pytest.raises(InvalidEntryError):
        ModelEntry("m", b"")


@pytest.mark.parametrize("dtype", ["float32", "float16", "int8"])
def test_mainnet_write_read_write_is_byte_identical(dtype):
    e = MainnetEntry("n", random_layers(seed=7), dtype)
    once = Archive([e]).to_bytes()
    back = Archive.from_bytes(once).get("n")
    assert Archive([back]).to_bytes() == once
    fresh = MainnetEntry("n", back.layers, dtype)  # a new entry from the dequantized floats
    assert Archive([fresh]).to_bytes() == once
    assert all(np.array_equal(a, b) for la, lb in zip(back.layers, e.stored_layers()) for a, b in zip(la, lb))


def test_int8_quantization():
    rng = np.random.default_rng(0)
    for t in [rng.normal(size=50).astype(np.float32), np.float32([1e-30, -3e-31]), np.zeros(5, np.float32),
              np.float32([65504.0, -1.0]), np.float32([2.0 ** -99, 0.0])]:
        s, q = quantize_int8(t)
        v = dequantize_int8(s, q)
        assert q.dtype == np.int8 and q.min() >= -127
        if s > 0:
            assert np.float32(s * np.float32(127)) >= np.abs(t).max()
            assert np.float32(np.nextafter(s, np.float32(0)) * np.float32(127)) < np.abs(t).max()
            assert np.all(np.abs(v - t) <= s * 0.5001)
        s2, q2 = quantize_int8(v)
        assert s2 == s and np.array_equal(q2, q)  # idempotent
    assert int8_scale(np.float32([2.0 ** -101])) == 0


def test_noncanonical_int8_payload_is_preserved():
    # a payload with a scale other than the canonical one is kept as is on rewrite
    layers = random_layers((4, 3), seed=1)
    s = np.float32(0.05)
    q = [np.clip(np.rint(t / s), -127, 127).astype(np.int8) for t in layers[0]]
    payload = np.float32([s, s]).astype("<f4").tobytes() + q[0].tobytes() + q[1].tobytes()
    e = MainnetEntry._from_payload("n", (4, 3), "int8", payload, {})
    data = Archive([e]).to_bytes()
    back = Archive.from_bytes(data).get("n")
    assert back.quantized_bytes == payload and Archive([back]).to_bytes() == data


def test_metadata_canonical_and_compressed_only_when_shorter():
    meta = {"source_format": "merl", "errors": {"psnr_db": 41.5}, "source_file": "é.binary"}
    raw = encode_metadata(meta)
    assert raw == '{"errors":{"psnr_db":41.5},"source_file":"é.binary","source_format":"merl"}'.encode()
    assert encode_metadata({}) == b""
    small = encode_archive_v1([LatentEntry("a", [0.0], H, "m", meta)])
    assert small[21] == 0 and raw in small
    big = {"description": "abc " * 200}
    data = encode_archive_v1([LatentEntry("a", [0.0], H, "m", big)])
    assert data[21] == 2 and Archive.from_bytes(data).get("a").metadata == big
    # 2.0: the metadata block of the header, raw JSON array when zstd is not shorter
    small = Archive([LatentEntry("a", [0.0], H, "m", meta)]).to_bytes()
    assert small[10] == 0 and b"[" + raw + b"]" in small
    data = Archive([LatentEntry("a", [0.0], H, "m", big)]).to_bytes()
    assert data[10] == 1 and Archive.from_bytes(data).get("a").metadata == big


def test_metadata_strictness():
    assert decode_metadata(b'{"extra": {"a": [1, 2.5, null, true, "x"]}}') == {"extra": {"a": [1, 2.5, None, True, "x"]}}
    for bad in [b"[]", b'{"a":1}', b'{"extra":1,"extra":2}', b'{"errors":{"x":NaN}}', b'{"errors":{"x":-Infinity}}',
                b'{"source_file":5}', b'{"errors":{"psnr_db":true}}', b"\xff", b'{"extra":"\\ud800"}',
                b'{"extra":' + b"[" * 32 + b"]" * 32 + b"}", b'{"source_format":"merl\\n"}', b""]:
        with pytest.raises(SchemaViolation):
            decode_metadata(bad)
    decode_metadata(b'{"extra":' + b"[" * 31 + b"]" * 31 + b"}")
    with pytest.raises(SchemaViolation):
        validate_metadata({"extra": {1: "non-string key"}})
    with pytest.raises(SchemaViolation):
        validate_metadata({"extra": (1, 2)})
    with pytest.raises(SchemaViolation):
        validate_metadata({"errors": {"psnr_db": float("inf")}})


def test_schema_file_matches_the_code():
    with open(os.path.join(SPEC, "metadata.schema.json"), encoding="utf-8") as f:
        assert json.load(f) == METADATA_SCHEMA
    assert METADATA_SCHEMA["$schema"] == "https://json-schema.org/draft/2020-12/schema"


def test_determinism():
    def make():
        return Archive([
            ModelEntry("np", b"onnx" * 100, {"source_format": "onnx"}),
            LatentEntry("a", [0.5, 0.25], hashlib.sha256(b"onnx" * 100).digest(), "np", {"encoder": {"b": 1, "a": 2}}),
            MainnetEntry("n", random_layers(seed=3), "int8", {"errors": {"psnr_db": 40.0}}),
        ]).to_bytes()
    assert make() == make()


# ---------------------------------------------------------------------------- read / write files


def test_write_archive_atomic_and_force(tmp_path):
    p = str(tmp_path / "a.brdfz")
    arc = Archive([LatentEntry("a", [1.0], H, "m")])
    write_archive(arc, p)
    assert read_archive(p) == arc
    with pytest.raises(OutputExistsError):
        write_archive(Archive(), p)
    assert read_archive(p) == arc
    write_archive(Archive(), p, force=True)
    assert len(read_archive(p)) == 0
    bad = Archive()
    bad.entries = [arc.entries[0], arc.entries[0]]  # duplicate names: refused before any write
    with pytest.raises(InvalidEntryError):
        write_archive(bad, p, force=True)
    assert sorted(os.listdir(tmp_path)) == ["a.brdfz"]


def test_read_errors_name_the_file(tmp_path):
    p = tmp_path / "x.brdfz"
    p.write_bytes(b"not an archive")
    with pytest.raises(BadMagicError, match=r"x\.brdfz: not a brdfz archive"):
        read_archive(str(p))
    with pytest.raises(BrdfzError, match="cannot read"):
        read_archive(str(tmp_path / "missing.brdfz"))


def test_stdin_and_stdout(monkeypatch):
    arc = Archive([LatentEntry("a", [1.0], H, "m")])
    data = arc.to_bytes()

    class Std:
        def __init__(self, b=b""):
            self.buffer = io.BytesIO(b)

        def isatty(self):
            return False

    monkeypatch.setattr(sys, "stdin", Std(data))
    assert read_archive("-") == arc
    out = Std()
    monkeypatch.setattr(sys, "stdout", out)
    write_archive(arc, "-")
    assert out.buffer.getvalue() == data


# ------------------------------------------------------------------------- mainNet reference


def test_features_match_the_spec():
    x = mainnet_features([0.0, np.pi / 2, np.pi / 8], [0.0, np.pi / 2, np.pi / 4], [0.0, np.pi / 4, np.pi / 2])
    assert x.dtype == np.float32 and x.shape == (3, 4)
    np.testing.assert_allclose(x[0], [0, 0, 0, 1], atol=1e-7)
    np.testing.assert_allclose(x[1], [1, 1, 1, 0], atol=1e-7)
    np.testing.assert_allclose(x[2], [0.5, 0.5, 0, -1], atol=1e-7)
    # reciprocity: phi_d and phi_d + pi give the same features
    np.testing.assert_allclose(mainnet_features(0.3, 0.4, 0.5), mainnet_features(0.3, 0.4, 0.5 + np.pi), atol=1e-6)


def test_output_mapping():
    y = np.array([0.0, 0.5, 1.0, 3.0])
    f = unmap_output(y)
    v = 0.15 * y
    for _ in range(4):
        v = np.exp(v) - 1
    np.testing.assert_allclose(f, v, rtol=1e-12)
    np.testing.assert_allclose(map_output(f), y, atol=1e-12)
    assert unmap_output(0.0) == 0.0 and np.isinf(unmap_output(100.0))


def test_mainnet_eval_relu_everywhere_and_horizon():
    layers = [(np.eye(4, dtype=np.float32)[:, :3] * -1, np.zeros(3, np.float32))]
    assert np.all(mainnet_eval(layers, np.ones((2, 4))) == 0)  # the last ReLU clamps
    layers = random_layers(DEFAULT_WIDTHS, seed=1)
    f = mainnet_brdf(layers, [1.2, 0.1], [1.0, 0.1], [0.0, 0.0])
    assert np.all(f[0] == 0)  # cos theta_i < 0
    y = np.maximum(np.maximum(np.maximum(np.maximum(np.maximum(
        mainnet_features(0.1, 0.1, 0) @ layers[0][0] + layers[0][1], 0) @ layers[1][0] + layers[1][1], 0)
        @ layers[2][0] + layers[2][1], 0) @ layers[3][0] + layers[3][1], 0) @ layers[4][0] + layers[4][1], 0)
    np.testing.assert_allclose(f[1], unmap_output(y)[0], rtol=1e-6)
    assert param_count(DEFAULT_WIDTHS) == 2259


def test_merl_grid_convention_matches_brdf_module():
    from brdfz.brdf import merl_bin_centres

    th, td, pd = merl_bin_centres()
    i, j, k = np.arange(90), np.arange(90), np.arange(180)
    np.testing.assert_allclose(th, ((i + 0.5) / 90) ** 2 * np.pi / 2, rtol=1e-15)
    np.testing.assert_allclose(td, (j + 0.5) / 90 * np.pi / 2, rtol=1e-15)
    np.testing.assert_allclose(pd, (k + 0.5) / 180 * np.pi, rtol=1e-15)


def test_storage_targets():
    name = "gold-metallic-paint"
    int8 = [entry_size(MainnetEntry(name, random_layers(seed=s), "int8")) for s in range(3)]
    fp16 = [entry_size(MainnetEntry(name, random_layers(seed=s), "float16")) for s in range(3)]
    assert max(int8) < 2600 and max(fp16) < 4500
    # 2.0 record: kind, flags, 3 one-byte varints, name, model index, dim, dtype, z, check
    assert entry_size(LatentEntry(name, np.zeros(7), H, "brdfz-np-7d-v1")) == 5 + 19 + 3 + 28 + 4
    assert entry_size(LatentEntry(name, np.zeros(7), H, "brdfz-np-7d-v1", dtype="float16")) == 5 + 19 + 3 + 14 + 4


def _shader(wi, wo, layers):
    """A line-by-line transcription of spec/FORMAT.md section 10: the directions -> features
    procedure, the layers and the output mapping."""
    from math import atan2, exp, pi, sqrt

    def expm1_(v):
        return v + 0.5 * v * v if abs(v) < 1e-3 else exp(v) - 1.0

    if wi[2] <= 0 or wo[2] <= 0:
        return [0.0, 0.0, 0.0]
    h = [wi[k] + wo[k] for k in range(3)]
    n = sqrt(sum(v * v for v in h))
    h = [v / n for v in h]
    r = sqrt(h[0] * h[0] + h[1] * h[1])
    theta_h = atan2(r, h[2]) if r > 0 else 0.0
    c, s = (h[0] / r, h[1] / r) if r > 0 else (1.0, 0.0)
    p = [(wi[k] - wo[k]) / 2 for k in range(3)]
    dx = h[2] * (c * p[0] + s * p[1]) - r * p[2]
    dy = -s * p[0] + c * p[1]
    dz = sum(wi[k] * h[k] for k in range(3))
    q = dx * dx + dy * dy
    theta_d = atan2(sqrt(q), dz) if q > 0 else 0.0
    sin2phi = 2 * dx * dy / q if q > 0 else 0.0
    cos2phi = (dx * dx - dy * dy) / q if q > 0 else 1.0
    a = [sqrt(theta_h / (pi / 2)), theta_d / (pi / 2), sin2phi, cos2phi]
    for W, B in layers:
        n_out = W.shape[1]
        flat = W.ravel()
        a = [max(float(B[j]) + sum(a[i] * float(flat[i * n_out + j]) for i in range(len(a))), 0.0) for j in range(n_out)]
    v = [0.15 * a[k] for k in range(3)]
    for _ in range(4):
        v = [expm1_(x) for x in v]
    return v


def test_shader_pseudocode_matches_the_reference():
    from brdfz.geometry import dirs_to_rusinkiewicz

    rng = np.random.default_rng(5)
    layers = MainnetEntry("n", random_layers(seed=9), "int8").stored_layers()
    layers[-1] = (layers[-1][0], layers[-1][1] + np.float32(1.0))  # keep the outputs away from 0
    v = rng.normal(size=(2, 200, 3))
    v[..., 2] = np.abs(v[..., 2]) * np.where(rng.random((2, 200)) < 0.1, -1, 1)  # some below the horizon
    wi, wo = v[0] / np.linalg.norm(v[0], axis=-1, keepdims=True), v[1] / np.linalg.norm(v[1], axis=-1, keepdims=True)
    th, td, pd = dirs_to_rusinkiewicz(wi, wo)
    ref = mainnet_brdf(layers, th, td, pd)
    ref[(wi[:, 2] <= 0) | (wo[:, 2] <= 0)] = 0.0  # the shader tests wi.z, wo.z directly
    got = np.array([_shader(wi[n], wo[n], layers) for n in range(200)])
    np.testing.assert_allclose(got, ref, rtol=2e-5, atol=1e-9)
    assert np.count_nonzero(got.sum(axis=1) == 0) >= 10
