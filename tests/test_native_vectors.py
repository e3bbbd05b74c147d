"""brdfz/native against spec/vectors: every golden file reads to its expected contents through the
C library (brdfzc info --json: entries, kinds, names, latents bit-exact, weights bit-exact (latent
residual networks' too), metadata; libbrdfz.so: the evaluation at the vectors' angles, of mainNets
and of residual networks), every malformed file fails with the category its manifest gives, with a
one-line message naming the file; hostile residual networks fail as brdfz's Python reader says."""

from __future__ import annotations

import json
import os
import struct
import subprocess

import numpy as np
import pytest

from native_support import VECTORS, NativeError, build_native, make, python_verdict, v2_file, v2_records

GOLDEN_MANIFEST = json.load(open(os.path.join(VECTORS, "golden", "manifest.json")))
GOLDEN = GOLDEN_MANIFEST["golden"]
RESIDUAL_VECTORS = [v for v in GOLDEN if "residual" in v["file"]]
MALFORMED = json.load(open(os.path.join(VECTORS, "malformed", "manifest.json")))["malformed"]


@pytest.fixture(scope="module")
def native(tmp_path_factory):
    return build_native(tmp_path_factory)


def _dump(native, path) -> dict:
    r = subprocess.run([native.brdfzc, "info", "--json", path], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout)


def _f32(values) -> np.ndarray:
    return np.asarray(values, dtype=np.float64).astype(np.float32)


def _expected_layers(entry) -> list[tuple[np.ndarray, np.ndarray]]:
    out = []
    for layer in entry["layers"]:
        if "W_q" in layer:  # int8: value = float32(scale) * q, one float32 multiplication
            W = np.float32(layer["W_scale"]) * np.asarray(layer["W_q"], np.float32)
            b = np.float32(layer["b_scale"]) * np.asarray(layer["b_q"], np.float32)
        else:
            W, b = _f32(layer["W"]), _f32(layer["b"])
        out.append((W.astype(np.float32), b.astype(np.float32)))
    return out


def _check_net(got: dict, want: dict) -> None:
    """A mainnet entry's network or a latent's residual network: dtype, widths, weights bit-exact."""
    assert got["dtype"] == want["dtype"]
    assert got["widths"] == want["widths"]
    assert sum(a * b + b for a, b in zip(got["widths"][:-1], got["widths"][1:])) == want["params"]
    assert len(got["layers"]) == len(want["layers"]) == len(want["widths"]) - 1
    for (W, b), layer in zip(_expected_layers(want), got["layers"]):
        assert _f32(layer["W"]).tobytes() == W.tobytes()
        assert _f32(layer["b"]).tobytes() == b.tobytes()


def _check_entry(got: dict, want: dict) -> None:
    assert got["name"] == want["name"]
    assert got["kind"] == want["kind"]
    assert json.loads(json.dumps(got["metadata"])) == want["metadata"]
    if want["kind"] == "latent":
        assert got["dim"] == want["dim"]
        z = _f32(got["z"])
        assert struct.pack(f"<{z.size}f", *z).hex() == want["z_le_hex"]  # bit-exact
        assert got["model_name"] == want["model_name"]
        if "model_sha256" in want:
            assert got["model_sha256"] == want["model_sha256"]
            assert got["model_id"] == want["model_sha256"][:32]
        else:
            assert got["model_id"] == want["model_id"]
            assert got["dtype"] == want["dtype"]
        corr, res = want.get("correction"), want.get("residual")
        if corr is None:
            assert "correction" not in got
        else:
            assert got["correction"]["kind"] == corr["kind"]
            assert _f32(got["correction"]["values"]).tobytes() == _f32(corr["values"]).tobytes()
        # the stored Correction_Kind: the correction's kind, plus 4 with a residual network
        assert got["correction_kind"] == (corr["kind"] if corr else 0) | (4 if res else 0)
        if res is None:
            assert "residual" not in got
        else:
            _check_net(got["residual"], res)
    elif want["kind"] == "mainnet":
        _check_net(got, want)
    elif want["kind"] == "model":
        assert got["sha256"] == want["sha256"]
        assert got["model_bytes"] == want["model_bytes"]
        assert got["content_hex"] == want["content_hex"]


@pytest.mark.parametrize("vector", GOLDEN, ids=[v["file"] for v in GOLDEN])
def test_golden_vector_reads_to_its_expected_contents(native, vector):
    want = json.load(open(os.path.join(VECTORS, vector["expected"])))
    got = _dump(native, os.path.join(VECTORS, vector["file"]))
    assert got["format_version"].split(".")[0] == want["format_version"].split(".")[0]
    known = [e for e in got["entries"] if e["kind"] != "unknown"]
    skipped = [{"index": i, "kind": e["kind_code"], "name": e["name"]}
               for i, e in enumerate(got["entries"]) if e["kind"] == "unknown"]
    assert skipped == want["skipped"]
    assert [e["name"] for e in known] == [e["name"] for e in want["entries"]]
    for g, w in zip(known, want["entries"]):
        _check_entry(g, w)
    if "entry_sizes" in want:
        assert [e["record_bytes"] for e in got["entries"]] == want["entry_sizes"]


@pytest.mark.parametrize("vector", [v for v in GOLDEN if "mainnet" in v["file"] or "library" in v["file"]],
                         ids=lambda v: v["file"])
def test_golden_mainnet_eval_within_the_spec_tolerance(native, vector):
    """f_r at the vectors' six angle triples within 1e-4 relative (spec section 16); the
    below-horizon triple gives exactly 0."""
    want = json.load(open(os.path.join(VECTORS, vector["expected"])))
    data = open(os.path.join(VECTORS, vector["file"]), "rb").read()
    with native.lib.open(data) as arc:
        index = {e["name"]: i for i, e in enumerate(_dump(native, os.path.join(VECTORS, vector["file"]))["entries"])}
        checked = 0
        for e in want["entries"]:
            if e["kind"] != "mainnet":
                continue
            ref = np.asarray(e["eval"]["f_r"], np.float64)
            got = arc.eval_angles(index[e["name"]], np.asarray(e["eval"]["angles"], np.float64)).astype(np.float64)
            np.testing.assert_allclose(got, ref, rtol=1e-4, atol=0)
            assert np.all((ref == 0) == (got == 0))
            checked += 1
        assert checked


def _within(got, ref, tol: dict) -> None:
    got, ref = np.asarray(got, np.float64), np.asarray(ref, np.float64)
    bad = np.abs(got - ref) > tol["rel"] * np.abs(ref) + tol["abs"]
    assert not bad.any(), f"{bad.sum()} values off: got {got[bad]}, expected {ref[bad]}"


@pytest.mark.parametrize("vector", RESIDUAL_VECTORS, ids=lambda v: v["file"])
def test_golden_residual_eval_within_the_spec_tolerance(native, vector):
    """A latent's residual network r (no ReLU after the last layer) at the vectors' six angle
    triples, below the horizon too, within section 16's tolerance of y; and from the direction
    pairs of those angles (trig-free features) within the same tolerance."""
    from brdfz.geometry import rusinkiewicz_to_dirs

    tol = GOLDEN_MANIFEST["eval_tolerance"]["y"]
    assert tol == {"rel": 1e-5, "abs": 1e-5}
    want = json.load(open(os.path.join(VECTORS, vector["expected"])))
    data = open(os.path.join(VECTORS, vector["file"]), "rb").read()
    checked = 0
    with native.lib.open(data) as arc:
        for index, e in enumerate(want["entries"]):
            if not e.get("residual"):
                continue
            ev = e["residual"]["eval"]
            angles, ref = np.asarray(ev["angles"], np.float64), np.asarray(ev["r"], np.float64)
            assert (ref < 0).any()  # the point of no last ReLU
            net = arc.residual(index)
            assert native.lib.c.brdfz_mainnet_is_residual(net) == 1
            got = arc.residual_eval_angles(net, angles)
            _within(got, ref, tol)
            assert np.all(np.sign(got) == np.sign(ref))
            for phi_h in (0.0, 0.7, -2.0):
                wi, wo = (a.astype(np.float32) for a in rusinkiewicz_to_dirs(*angles.T, phi_h))
                _within(arc.residual_eval(net, wi, wo), ref, tol)
            # block boundaries: 100 points, the same values in every block
            many = np.tile(angles, (17, 1))[:100]
            np.testing.assert_array_equal(arc.residual_eval_angles(net, many), np.tile(got, (17, 1))[:100])
            checked += 1
    assert checked


def test_residual_and_mainnet_networks_are_not_interchangeable(native):
    """brdfz_get_residual: not_found for a latent without one, bad_argument for a mainnet entry;
    each evaluator refuses the other kind of network."""
    path = os.path.join(VECTORS, "golden", "v2-library.brdfz")
    with native.lib.open(open(path, "rb").read()) as arc:
        entries = _dump(native, path)["entries"]
        latent = next(i for i, e in enumerate(entries) if e["kind"] == "latent")
        mainnet = next(i for i, e in enumerate(entries) if e["kind"] == "mainnet")
        with pytest.raises(NativeError) as e:
            arc.residual(latent)
        assert e.value.category == "not_found" and "has no residual network" in e.value.message
        with pytest.raises(NativeError) as e:
            arc.residual(mainnet)
        assert e.value.category == "bad_argument"
        with pytest.raises(NativeError) as e:
            arc.residual_eval_angles(arc._net(mainnet), np.zeros((1, 3)))
        assert e.value.category == "bad_argument" and "not a residual network" in e.value.message
    with native.lib.open(open(os.path.join(VECTORS, "golden", "v2-latent-residual.brdfz"), "rb").read()) as arc:
        net = arc.residual(0)
        for call in (lambda: arc.eval_angles(0, np.zeros((1, 3)), net=net),
                     lambda: arc.eval(0, np.array([0, 0, 1.0]), np.array([0, 0, 1.0]), net=net)):
            with pytest.raises(NativeError) as e:
                call()
            assert e.value.category == "bad_argument" and "residual network" in e.value.message
        with pytest.raises(NativeError) as e:
            arc._net(0)
        assert e.value.category == "bad_argument"  # a latent entry is not a mainnet entry


# ------------------------------------------------------------------------------ hostile residuals


def _residual_fields(dtype: int, widths, payload: bytes, arch: int = 1, layers: int | None = None) -> bytes:
    from brdfz.archive.frames import compress

    head = bytes([arch, dtype, len(widths) - 1 if layers is None else layers])
    return head + b"".join(struct.pack("<H", w) for w in widths) + compress(payload)


def _int8_payload(widths, scales=None, q=None) -> bytes:
    """dtype 3: 2L float32 scales (W, b per layer), then every tensor's int8 values."""
    n = sum(a * b + b for a, b in zip(widths[:-1], widths[1:]))
    scales = [0.01] * (2 * (len(widths) - 1)) if scales is None else scales
    q = [(7 * i) % 200 - 100 for i in range(n)] if q is None else q
    return struct.pack(f"<{len(scales)}f", *scales) + struct.pack(f"<{n}b", *q)


def _hostile_cases():
    """(id, Correction_Kind and values, residual fields, expected category, message substring)."""
    w = (4, 6, 5, 3)
    n = sum(a * b + b for a, b in zip(w[:-1], w[1:]))
    f16 = np.linspace(-1, 1, n).astype("<f2").tobytes()
    good = _residual_fields(2, w, f16)
    six = bytes([6]) + np.zeros(6, "<f2").tobytes()
    q = [1] * n
    q[40] = -128
    return [
        ("int8-minus-128", 4, b"\0", _residual_fields(3, w, _int8_payload(w, q=q)), "invalid_field",
         "invalid residual weights: int8 value -128 is reserved"),
        ("int8-negative-scale", 4, b"\0", _residual_fields(3, w, _int8_payload(w, scales=[0.01, 0.01, -0.5, 0.01, 0.01, 0.01])),
         "invalid_field", "invalid residual weights"),
        ("int8-inf-scale", 4, b"\0", _residual_fields(3, w, _int8_payload(w, scales=[0.01, float("inf"), 0.01, 0.01, 0.01, 0.01])),
         "invalid_field", "invalid residual weights"),
        ("dtype-6", 4, b"\0", _residual_fields(6, w, f16), "invalid_field", "unknown residual dtype code 6"),
        ("dtype-0", 4, b"\0", _residual_fields(0, w, f16), "invalid_field", "unknown residual dtype code 0"),
        ("layer-count-0", 4, b"\0", _residual_fields(2, w, f16, layers=0), "invalid_field", "invalid residual layer count 0"),
        ("layer-count-33", 4, b"\0", _residual_fields(2, w, f16, layers=33), "invalid_field", "invalid residual layer count 33"),
        ("widths-cut", 4, b"\0", bytes([1, 2, 3]) + struct.pack("<3H", 4, 6, 5), "invalid_field",
         "residual body size mismatch"),
        ("two-bytes", 4, b"\0", bytes([1, 2]), "invalid_field", "residual body size mismatch"),
        ("width-0", 4, b"\0", _residual_fields(2, (4, 0, 5, 3), b""), "invalid_field", "invalid residual widths"),
        ("over-the-parameter-limit", 4, b"\0", _residual_fields(2, (4, 1000, 1000, 3), b""), "limit",
         "invalid residual widths"),
        ("payload-not-zstd", 4, b"\0", good[:11] + f16, "compression", "not a zstd frame"),
        ("payload-trailing-bytes", 4, b"\0", good + b"\0\0\0", "trailing_data", "trailing bytes"),
        ("payload-corrupt", 4, b"\0", good[:-1] + bytes([good[-1] ^ 0x55]), "compression", "residual payload"),
        ("kind-5-without-values", 5, b"\0", good, "invalid_field", "has 0 values, it needs 6"),
        ("kind-6-with-values", 6, six, good, "invalid_field", "has 6 values, it needs 0"),
        ("kind-5", 5, six, good, "ok", ""),
        ("kind-6", 6, b"\0", good, "ok", ""),
    ]


@pytest.mark.parametrize("case", _hostile_cases(), ids=lambda c: c[0])
def test_hostile_residual_networks_fail_as_the_python_reader_says(native, case):
    """Residual fields spliced into the golden kind-4 latent (every check value recomputed): the C
    library gives the category and message of brdfz's Python reader; the valid ones read back."""
    name, kind, values, fields, category, message = case
    header, records = v2_records(open(os.path.join(VECTORS, "golden", "v2-latent-residual.brdfz"), "rb").read())
    body = records[0]["body"]
    need = 1 + 2 + body[1] * (4 if body[2] == 1 else 2)  # Model_Index (one byte here), d, Z_Dtype, Z
    assert body[0] < 0x80 and body[need] == 4 and body[need + 1] == 0
    records[0]["body"] = body[:need] + bytes([kind]) + values + fields
    data = v2_file(header, records)
    py_category, py_message = python_verdict(data)
    assert (py_category, message in py_message) == (category, True), py_message
    if category == "ok":
        with native.lib.open(data) as arc:
            net = arc.residual(0)
            got = arc.residual_eval_angles(net, np.array([[0.1, 0.2, 0.3]]))
            assert np.all(np.isfinite(got))
        return
    with pytest.raises(NativeError) as e:
        native.lib.open(data)
    assert e.value.category == category, e.value.message
    assert message in e.value.message
    assert "residual" in e.value.message or "correction" in e.value.message


@pytest.mark.parametrize("vector", MALFORMED, ids=[v["file"] for v in MALFORMED])
def test_malformed_vector_fails_with_its_category(native, vector):
    path = os.path.join(VECTORS, vector["file"])
    with pytest.raises(NativeError) as e:
        native.lib.open(open(path, "rb").read())
    assert e.value.category == vector["error"], e.value.message
    if "residual" in vector["file"] or "correction" in vector["file"]:
        assert vector["message"] in e.value.message  # the field is named as brdfz names it
    r = subprocess.run([native.brdfzc, "info", path], capture_output=True, text=True)
    assert r.returncode == 1 and r.stdout == ""
    assert r.stderr.count("\n") == 1 and r.stderr.startswith(f"brdfzc: {path}: {vector['error']}: ")


def test_make_check_passes_out_of_tree(native):
    """`make check` (the library's own run over spec/vectors) in the session's build folder."""
    r = make(native.folder, "check")
    assert f"golden/manifest.json: {len(GOLDEN)} files, 0 failures" in r.stdout
    assert f"malformed/manifest.json: {len(MALFORMED)} files, 0 failures" in r.stdout
    assert "FAIL" not in r.stdout
