"""brdfz/native against spec/vectors: every golden file reads to its expected contents through the
C library (brdfzc info --json: entries, kinds, names, latents bit-exact, weights bit-exact,
metadata; libbrdfz.so: the evaluation at the vectors' angles), every malformed file fails with the
category its manifest gives, with a one-line message naming the file."""

from __future__ import annotations

import json
import os
import struct
import subprocess

import numpy as np
import pytest

from native_support import VECTORS, NativeError, build_native, make

GOLDEN = json.load(open(os.path.join(VECTORS, "golden", "manifest.json")))["golden"]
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
        corr = want.get("correction")
        if corr is None:
            assert "correction" not in got
        else:
            assert got["correction"]["kind"] == corr["kind"]
            assert _f32(got["correction"]["values"]).tobytes() == _f32(corr["values"]).tobytes()
    elif want["kind"] == "mainnet":
        assert got["dtype"] == want["dtype"]
        assert got["widths"] == want["widths"]
        assert sum(a * b + b for a, b in zip(got["widths"][:-1], got["widths"][1:])) == want["params"]
        for (W, b), layer in zip(_expected_layers(want), got["layers"]):
            assert _f32(layer["W"]).tobytes() == W.tobytes()
            assert _f32(layer["b"]).tobytes() == b.tobytes()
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


@pytest.mark.parametrize("vector", MALFORMED, ids=[v["file"] for v in MALFORMED])
def test_malformed_vector_fails_with_its_category(native, vector):
    path = os.path.join(VECTORS, vector["file"])
    with pytest.raises(NativeError) as e:
        native.lib.open(open(path, "rb").read())
    assert e.value.category == vector["error"], e.value.message
    r = subprocess.run([native.brdfzc, "info", path], capture_output=True, text=True)
    assert r.returncode == 1 and r.stdout == ""
    assert r.stderr.count("\n") == 1 and r.stderr.startswith(f"brdfzc: {path}: {vector['error']}: ")


def test_make_check_passes_out_of_tree(native):
    """`make check` (the library's own run over spec/vectors) in the session's build folder."""
    r = make(native.folder, "check")
    assert "golden/manifest.json: 28 files, 0 failures" in r.stdout or "0 failures" in r.stdout
    assert "FAIL" not in r.stdout
