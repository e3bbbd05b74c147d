"""Format 2.0: model table, float16 latents, correction blocks, compact and library metadata, varints,
1.x compatibility (reading, and add/rm rewriting a mixed library), storage sizes, and the CLI's
--metadata / --latent-dtype / --dtype mixed options."""

from __future__ import annotations

import hashlib
import json
import os
import shutil

import numpy as np
import pytest

from brdfz.archive import (
    Archive, InvalidEntryError, LatentEntry, MainnetEntry, ModelEntry, read_archive, write_archive,
)
from brdfz.archive.v1 import encode_archive_v1
from brdfz.archive.compact import COMPACT_KEYS, compact_metadata, decode_compact, encode_compact, is_compact
from brdfz.archive.weights import decode_weights, encode_weights, payload_size
from brdfz.archive.sizes import archive_costs, entry_cost, header_costs, standalone_size
from brdfz.archive.storage import DEFAULT_LATENT_DTYPE, stored_form
from brdfz.archive.varint import VarintError, decode_varint, encode_varint
from brdfz.mainnet import random_layers
from helpers import analytic_files, cli

VEC = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "spec", "vectors")
SHA = hashlib.sha256(b"a model").digest()
SHA2 = hashlib.sha256(b"another model").digest()
Z = np.array([0.8125, -1.5, 0.0, 2.25, -0.375, 1e-3, -3.0], np.float32)


def run(*args):
    r = cli(*args)
    return r.exit_code, r.output


# --------------------------------------------------------------------------------- varints


@pytest.mark.parametrize("v", [0, 1, 127, 128, 255, 16383, 16384, 2 ** 21, 2 ** 28 - 1])
def test_varint_round_trip_and_minimal(v):
    b = encode_varint(v)
    assert decode_varint(b, 0) == (v, len(b)) and len(b) == max(1, (v.bit_length() + 6) // 7)
    assert b[-1] != 0 or len(b) == 1


def test_varint_rejects_non_minimal_long_and_cut():
    for raw, truncated in [(b"\x80\x00", False), (b"\x80\x80\x80\x80\x01", False), (b"\x80", True), (b"", True)]:
        with pytest.raises(VarintError) as e:
            decode_varint(raw, 0)
        assert e.value.truncated is truncated
    with pytest.raises(ValueError):
        encode_varint(2 ** 28)


# ------------------------------------------------------------------------------- entries


def test_float16_latent_is_rounded_at_construction_and_read_back_equal():
    z = np.array([0.1, -1e-5, 3.14159, 70000.0 / 2], np.float32)
    e = LatentEntry("a", z, SHA, "m", dtype="float16")
    assert e.z.dtype == np.float32 and np.array_equal(e.z, z.astype(np.float16).astype(np.float32))
    back = Archive.from_bytes(Archive([e]).to_bytes())["a"]
    assert back == e and back.dtype == "float16" and back.z.tobytes() == e.z.tobytes()
    with pytest.raises(InvalidEntryError, match="float16 range"):
        LatentEntry("a", [70000.0], SHA, "m", dtype="float16")
    with pytest.raises(InvalidEntryError, match="dtype"):
        LatentEntry("a", [1.0], SHA, "m", dtype="int8")


def test_default_latent_dtype_is_one_constant():
    from brdfz.archive.entries import DEFAULT_LATENT_DTYPE as D

    assert DEFAULT_LATENT_DTYPE == D == "float16"


def test_correction_block_round_trip_and_validation():
    v = np.array([0.1, -0.2, 0.3, 0.5, -0.25, 0.0])
    e = LatentEntry("a", Z, SHA, "m", correction=(1, v))
    back = Archive.from_bytes(Archive([e]).to_bytes())["a"]
    assert back.correction[0] == 1 and np.array_equal(back.correction[1], v.astype(np.float16).astype(np.float32))
    assert back == e
    for bad, msg in [((4, v), "unknown correction kind 4"), ((1, v[:5]), "needs 6 values"), ((2, v), "needs 0 values"),
                     ((1, [np.nan] * 6), "NaN"), ((0, v), "1 to 255"), ("x", "kind, values")]:
        with pytest.raises(InvalidEntryError, match=msg):
            LatentEntry("a", Z, SHA, "m", correction=bad)


def test_model_table_names_each_model_once():
    es = [LatentEntry(f"e{i}", Z, SHA if i % 2 else SHA2, "np-7d" if i % 2 else "other", dtype="float16")
          for i in range(100)]
    data = Archive(es).to_bytes()
    assert data.count(SHA[:16]) == 1 and data.count(SHA2[:16]) == 1 and data.count(b"np-7d") == 1
    back = Archive.from_bytes(data)
    # magic, version, minor, flags, three 1-byte varints, two models (ID, name length, 5-byte name), check
    assert back.entries == es and back.header_size == 8 + 3 + 3 + 2 * (16 + 1 + 5) + 4
    assert [e.model_name for e in back.latents()][:2] == ["other", "np-7d"]


def test_unnamed_and_named_entries_of_one_model_share_the_name():
    a = LatentEntry("a", Z, SHA, "")
    b = LatentEntry("b", Z, SHA, "np-7d")
    back = Archive.from_bytes(Archive([a, b]).to_bytes())
    assert [e.model_name for e in back.latents()] == ["np-7d", "np-7d"]  # the table's name
    assert back["a"].matches_model(SHA) and not back["a"].matches_model(SHA2)


def test_embedded_model_matches_16_byte_ids():
    onnx = b"model bytes"
    lat = LatentEntry("z", Z, hashlib.sha256(onnx).digest(), "m")
    arc = Archive.from_bytes(Archive([ModelEntry("m", onnx), lat]).to_bytes())
    assert len(arc["z"].model_hash) == 16 and arc.model_for(arc["z"]).name == "m" and arc.is_self_contained()


def test_mixed_mainnet_dtype_layout_and_round_trip():
    widths = (4, 16, 32, 32, 16, 3)
    layers = random_layers(widths, seed=7)
    raw = encode_weights(layers, "mixed")
    # first and last layer float16 (80 + 51 parameters), W2-W4 int8 (2,048) with 80 float16 column
    # scales, their 80 biases float16
    assert len(raw) == payload_size(widths, "mixed") == 2 * 80 + 2 * 51 + 2048 + 2 * 80 + 2 * 80 == 2630
    back = decode_weights(raw, widths, "mixed")
    for k in (0, 4):
        assert np.array_equal(back[k][0], layers[k][0].astype(np.float16).astype(np.float32))
    for (W, b), (W2, b2) in zip(layers[1:4], back[1:4]):
        col = np.max(np.abs(W), axis=0)
        assert np.all(np.max(np.abs(W - W2), axis=0) <= col / 254 * 1.002)  # per-column int8 rounding
        assert np.array_equal(b2, b.astype(np.float16).astype(np.float32))
    # the column scales are the canonical float16 ones: re-encoding the decoded weights is exact
    assert encode_weights(back, "mixed") == raw
    at = 2 * 80  # W2's 32 float16 scales, then its int8 values
    scales = np.frombuffer(raw, "<f2", 32, at).astype(np.float32)
    q = np.frombuffer(raw, np.int8, 16 * 32, at + 64).reshape(16, 32)
    assert np.array_equal(back[1][0], scales[None, :] * q.astype(np.float32))
    assert np.all(np.abs(q).max(axis=0) == 127)
    e = MainnetEntry("n", layers, "mixed")
    data = Archive([e]).to_bytes()
    assert Archive.from_bytes(data)["n"] == e and Archive.from_bytes(data).to_bytes() == data
    with pytest.raises(InvalidEntryError, match="1.0 has no mainnet dtype mixed"):
        encode_archive_v1([e])


def test_mixed8_mainnet_dtype_layout_and_round_trip():
    widths = (4, 16, 32, 32, 16, 3)
    layers = random_layers(widths, seed=8)
    raw = encode_weights(layers, "mixed8")
    # layer 1 float16 (80 parameters); W2-W5 int8 (2,096) with 83 float16 column scales; b2-b4
    # int8 (80) with one float16 scale each (3); b5 float16 (3)
    assert len(raw) == payload_size(widths, "mixed8") == 2 * 80 + 2096 + 2 * 83 + 80 + 2 * 3 + 2 * 3 == 2514
    back = decode_weights(raw, widths, "mixed8")
    assert np.array_equal(back[0][0], layers[0][0].astype(np.float16).astype(np.float32))
    assert np.array_equal(back[0][1], layers[0][1].astype(np.float16).astype(np.float32))
    assert np.array_equal(back[4][1], layers[4][1].astype(np.float16).astype(np.float32))
    for (W, b), (W2, b2) in zip(layers[1:], back[1:]):
        col = np.max(np.abs(W), axis=0)
        assert np.all(np.max(np.abs(W - W2), axis=0) <= col / 254 * 1.002)
    for (_, b), (_, b2) in zip(layers[1:4], back[1:4]):
        assert np.max(np.abs(b - b2)) <= np.max(np.abs(b)) / 254 * 1.002  # per-tensor int8 bias
        assert not np.array_equal(b2, b.astype(np.float16).astype(np.float32))
    assert encode_weights(back, "mixed8") == raw  # canonical float16 scales: re-encoding is exact
    at = 2 * 80 + 2 * 32 + 16 * 32  # b2: one float16 scale, then 32 int8 values
    scale = np.frombuffer(raw, "<f2", 1, at).astype(np.float32)[0]
    q = np.frombuffer(raw, np.int8, 32, at + 2)
    assert np.array_equal(back[1][1], scale * q.astype(np.float32)) and np.abs(q).max() == 127
    e = MainnetEntry("n", layers, "mixed8")
    data = Archive([e]).to_bytes()
    assert Archive.from_bytes(data)["n"] == e and Archive.from_bytes(data).to_bytes() == data
    with pytest.raises(InvalidEntryError, match="1.0 has no mainnet dtype mixed8"):
        encode_archive_v1([e])


@pytest.mark.parametrize("dtype", ["mixed", "mixed8", "int8", "float16"])
def test_qat_rounding_is_the_stored_rounding(dtype):
    torch = pytest.importorskip("torch")
    from brdfz.runtime.mainnet import qat_round, qat_round_torch, quantize_layers

    for seed in range(3):
        layers = random_layers(seed=seed)
        stored = quantize_layers(layers, dtype)
        for i, ((W, b), (Ws, bs)) in enumerate(zip(layers, stored)):
            assert np.array_equal(qat_round(W, dtype, True, i, 5), Ws)
            assert np.array_equal(qat_round_torch(torch.tensor(W), dtype, True, i, 5).numpy(), Ws)
            assert np.array_equal(qat_round(b, dtype, False, i, 5), bs)
            assert np.array_equal(qat_round_torch(torch.tensor(b), dtype, False, i, 5).numpy(), bs)


# ------------------------------------------------------------------------------ metadata


def test_compact_metadata_items_and_fallback_to_json():
    meta = {"errors": {"check_psnr": 48.0, "mapped_rmse": 0.0400390625}}
    assert is_compact(meta) and len(encode_compact(meta)) == 6
    assert decode_compact(encode_compact(meta)) == meta
    assert not is_compact({"errors": {"check_psnr": 48.01}})  # not a float16 value: stored as JSON
    assert not is_compact({"errors": {"check_psnr": 48.0}, "source_file": "x"})
    assert not is_compact({"errors": {"unregistered": 0.5}})
    for m in [meta, {"errors": {"check_psnr": 48.01}}, {"source_file": "x", "errors": {"psnr_db": 1.0}}]:
        e = LatentEntry("a", Z, SHA, "m", m)
        assert Archive.from_bytes(Archive([e]).to_bytes())["a"].metadata == m
    full = {"source_file": "x.binary", "encoder": {"mode": "latent"},
            "errors": {"check_psnr": 48.0123, "encoder_check_psnr": 46.0, "refine_energy_ratio": 0.5}}
    assert compact_metadata(full) == {"errors": {"check_psnr": float(np.float16(48.0123))}}
    assert compact_metadata({"source_file": "x"}) == {}
    assert set(COMPACT_KEYS.values()) >= {"check_psnr", "mainnet_mapped_rmse", "table_rmse_log"}


def test_repeated_library_metadata_costs_little():
    """100 entries with the same full-metadata keys: one zstd frame in the header, so each entry adds
    far less than its JSON text."""
    metas = [{"source_file": f"material-{i:03d}.binary", "source_format": "merl",
              "encoder": {"mode": "latent", "refine": True, "refine_iterations": 4, "seed": 0},
              "errors": {"check_psnr": 40.0 + i / 7}} for i in range(100)]
    es = [LatentEntry(f"material-{i:03d}", Z, SHA, "m", m, dtype="float16") for i, m in enumerate(metas)]
    data = Archive(es).to_bytes()
    text = sum(len(json.dumps(m, separators=(",", ":"))) for m in metas)
    bare = len(Archive([LatentEntry(e.name, e.z, SHA, "m", dtype="float16") for e in es]).to_bytes())
    assert (len(data) - bare) < text / 4
    assert Archive.from_bytes(data).entries == es


# ---------------------------------------------------------------------------------- sizes


def test_single_latent_file_and_library_sizes():
    name = "gold-metallic-paint2"  # 20 characters
    meta = {"errors": {"check_psnr": 48.0}}
    e = stored_form(LatentEntry(name, Z, SHA, "npbrdf-zheng2021", meta))
    assert standalone_size(e) <= 96
    assert standalone_size(e) == len(Archive([e]).to_bytes())
    lib = [stored_form(LatentEntry(f"m{i:03d}-{name[:6]}", Z + i, SHA, "npbrdf-zheng2021", meta)) for i in range(100)]
    data = Archive(lib).to_bytes()
    per_entry = (len(data) - sum(len(x.name.encode()) for x in lib)) / 100
    assert per_entry <= 30
    costs = archive_costs(lib)
    assert abs(sum(costs) - len(data)) < 1e-6
    shared, own = header_costs(e)
    assert own == 0 and entry_cost(e, 1) == standalone_size(e)
    assert entry_cost(e, 100) == pytest.approx(standalone_size(e) - shared * 0.99)


def test_stored_form_modes():
    meta = {"source_file": "a.binary", "encoder": {"mode": "latent"}, "errors": {"check_psnr": 40.123}}
    e = LatentEntry("a", Z, SHA, "np-7d", meta)
    c = stored_form(e)
    assert c.dtype == "float16" and c.model_name == "" and c.metadata == {"errors": {"check_psnr": float(np.float16(40.123))}}
    f = stored_form(e, "full", "float32")
    assert f.dtype == "float32" and f.model_name == "np-7d" and f.metadata["source_file"] == "a.binary"
    assert f.metadata["encoder"]["latent_dtype"] == "float32" and np.array_equal(f.z, e.z)
    with pytest.raises(InvalidEntryError):
        stored_form(e, "none")
    m = MainnetEntry("n", random_layers((4, 5, 3)), "mixed", {"errors": {"mainnet_mapped_rmse": 0.05}})
    assert stored_form(m).quantized_bytes == m.quantized_bytes


# ------------------------------------------------------------------------ 1.x compatibility, CLI


def test_add_and_rm_rewrite_a_mixed_library_into_2_0(tmp_path):
    lib = tmp_path / "lib.brdfz"
    shutil.copy(os.path.join(VEC, "golden", "library.brdfz"), lib)  # 1.0
    old = read_archive(str(lib))
    assert old.version == (1, 0)
    code, out = run("add", lib, os.path.join(VEC, "golden", "v2-latent-correction.brdfz"))
    assert code == 0, out
    new = read_archive(str(lib))
    assert new.version == (2, 0) and new.names() == old.names() + ["gold+"]
    for a, b in zip(old.entries, new.entries):
        assert a == b and a.metadata == b.metadata
    assert new["gold+"].correction is not None
    code, out = run("rm", lib, "materials/red")
    assert code == 0, out
    again = read_archive(str(lib))
    assert again.version == (2, 0) and "materials/red" not in again
    assert os.path.getsize(lib) < os.path.getsize(os.path.join(VEC, "golden", "library.brdfz"))


def test_info_of_a_2_0_file(tmp_path):
    # a model nobody has (the golden vectors' placeholder model would be tried by the energy check)
    p = tmp_path / "a.brdfz"
    meta = {"errors": {"mapped_rmse": 0.0400390625, "check_psnr": 48.0}}
    write_archive(Archive([LatentEntry("gold+", Z, SHA2, "", meta, dtype="float16",
                                       correction=(1, [0.0, 0.5, -0.5, 0.25, 0.0, 1.0]))]), str(p))
    code, out = run("info", p, "--json")
    d = json.loads(out)
    assert code == 0 and d["format_version"] == "2.0" and d["file_bytes"] == os.path.getsize(p)
    e = d["entries"][0]
    assert e["dtype"] == "float16" and e["model_sha256"] == SHA2[:16].hex() and e["correction"]["kind"] == 1
    assert e["metadata"] == meta
    code, out = run("info", p)
    assert code == 0 and "format 2.0" in out and "7-D float16" in out and "correction: kind 1" in out
    assert "model id:  " + SHA2[:16].hex() in out and "(name not recorded)" in out


def test_write_read_v2_file_on_disk(tmp_path):
    p = str(tmp_path / "a.brdfz")
    write_archive(Archive([LatentEntry("a", Z, SHA, "m", dtype="float16")]), p)
    with open(p, "rb") as f:
        assert f.read(10)[8:] == b"\x02\x00"
    with pytest.raises(Exception, match="exists"):
        write_archive(Archive(), p)


@pytest.fixture(scope="module")
def analytic(tmp_path_factory):
    return analytic_files(tmp_path_factory.mktemp("v2cli"), ["lambert-terracotta"])[0]


def test_encode_metadata_and_latent_dtype_options(analytic, tmp_path):
    compact, full = tmp_path / "c.brdfz", tmp_path / "f.brdfz"
    code, out = run("encode", analytic, "-o", compact, "--no-refine", "-q")
    assert code == 0, out
    code, out = run("encode", analytic, "-o", full, "--no-refine", "-q", "--metadata", "full", "--latent-dtype", "float32")
    assert code == 0, out
    c, f = read_archive(str(compact)), read_archive(str(full))
    assert c.version == f.version == (2, 0)
    ec, ef = c.latents()[0], f.latents()[0]
    assert ec.dtype == "float16" and ef.dtype == "float32"
    assert np.array_equal(ec.z, ef.z.astype(np.float16).astype(np.float32))
    assert set(ec.metadata) <= {"errors"} and ec.model_name == ""
    assert ef.metadata["source_file"] == "lambert-terracotta.binary" and ef.model_name
    assert os.path.getsize(compact) <= 96 < os.path.getsize(full)


def _spec_dump(after: str) -> bytes:
    """The bytes of the first hex dump in spec/FORMAT.md after the line containing ``after``."""
    with open(os.path.join(os.path.dirname(VEC), "FORMAT.md"), encoding="utf-8") as f:
        text = f.read()
    block = text[text.index(after):].split("```", 2)[1]
    return bytes.fromhex("".join(line.split(":", 1)[1].split("  ")[0] for line in block.strip().splitlines()))


@pytest.mark.parametrize("heading,vector", [("## 17. Worked example", "v2-latent.brdfz"),
                                            ("### A.1 Worked example (1.0)", "latent-no-metadata.brdfz")])
def test_spec_worked_examples_are_the_golden_files(heading, vector):
    with open(os.path.join(VEC, "golden", vector), "rb") as f:
        assert _spec_dump(heading) == f.read()
