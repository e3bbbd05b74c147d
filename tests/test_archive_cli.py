"""``brdfz info|ls|add|extract|rm`` through the real entry point (``brdfz.cli.main.main``)."""

from __future__ import annotations

import hashlib
import json
import os
import shutil

import numpy as np
import pytest

from brdfz.archive import Archive, LatentEntry, MainnetEntry, ModelEntry, read_archive, write_archive
from brdfz.mainnet import random_layers
from helpers import brdfz, run_main

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
LIBRARY = os.path.join(ROOT, "spec", "vectors", "golden", "library.brdfz")
MODEL = b"fake onnx bytes for tests" * 4
SHA = hashlib.sha256(MODEL).digest()


def run(args, input=None):
    """(exit code, stdout bytes, stderr text) of ``brdfz ARGS`` run in-process."""
    r = run_main(*args, input=input, text=False)
    return r.returncode, r.stdout, r.stderr.decode()


@pytest.fixture
def files(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    write_archive(Archive([
        ModelEntry("np-v1", MODEL, {"source_format": "onnx"}),
        LatentEntry("gold", np.arange(7) / 7, SHA, "np-v1", {"source_format": "merl", "source_file": "gold.binary"}),
        LatentEntry("blue", -np.arange(7) / 7, SHA, "np-v1"),
    ]), "a.brdfz")
    write_archive(Archive([MainnetEntry("gold.mlp", random_layers(seed=1), "int8")]), "b.brdfz")
    write_archive(Archive([LatentEntry("gold", np.ones(7), SHA, "np-v1")]), "gold2.brdfz")
    return tmp_path


def _listing(folder):
    return sorted(os.listdir(folder))


def _assert_one_line_error(err, *parts):
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("brdfz: error: "), err
    assert "Traceback" not in err
    for p in parts:
        assert p in lines[0], (p, lines[0])


# ---------------------------------------------------------------------------------- info, ls


def test_info_human():
    code, out, err = run(["info", LIBRARY])
    text = out.decode()
    assert code == 0 and err == ""
    assert "brdfz archive, format 1.0, 5 entries, 1,163 bytes" in text
    for word in ["kind:      latent", "kind:      model", "kind:      mainnet", "brdfz-np-7d-v1", "int8",
                 "not embedded", "source_file:", "sha256:", "used by:"]:
        assert word in text, word


def test_info_json():
    code, out, _ = run(["info", "--json", LIBRARY])
    assert code == 0
    doc = json.loads(out)
    assert doc["format_version"] == "1.0" and doc["entry_count"] == 5
    assert doc["file_bytes"] == os.path.getsize(LIBRARY) == 20 + sum(e["size_bytes"] for e in doc["entries"])
    kinds = [e["kind"] for e in doc["entries"]]
    assert kinds == ["model", "latent", "latent", "latent", "mainnet"]
    lat = doc["entries"][1]
    assert lat["dim"] == 7 and lat["model_embedded"] and lat["model_name"] == "brdfz-np-7d-v1" and len(lat["model_sha256"]) == 64
    assert doc["entries"][3]["model_embedded"] is False and not doc["self_contained"]
    net = doc["entries"][4]
    assert net["dtype"] == "int8" and net["widths"] == [4, 8, 8, 3] and net["params"] == 139
    assert doc["entries"][0]["used_by"] == ["gold-metallic-paint", "blue-acrylic"]


def test_ls_variants():
    code, out, _ = run(["ls", LIBRARY])
    assert code == 0 and out.decode().splitlines() == [
        "brdfz-np-7d-v1", "gold-metallic-paint", "blue-acrylic", "materials/red", "blue-acrylic.mlp"]
    code, out, _ = run(["ls", "-l", LIBRARY])
    lines = out.decode().splitlines()
    assert code == 0 and lines[0].startswith("model") and "int8 4-8-8-3" in lines[-1]
    code, out, _ = run(["ls", "--json", LIBRARY])
    rows = json.loads(out)
    assert [r["kind"] for r in rows][:2] == ["model", "latent"] and all(r["size_bytes"] > 0 for r in rows)


def test_info_reads_stdin():
    with open(LIBRARY, "rb") as f:
        code, out, _ = run(["ls", "-"], input=f.read())
    assert code == 0 and b"materials/red" in out


@pytest.mark.parametrize("content,message", [
    (b"", "truncated file header"),
    (b"hello", "not a brdfz archive"),
    (None, "checksum mismatch"),
])
def test_info_on_bad_files(tmp_path, content, message):
    p = tmp_path / "bad.brdfz"
    if content is None:
        data = bytearray(open(LIBRARY, "rb").read())
        data[300] ^= 0x04
        content = bytes(data)
    p.write_bytes(content)
    for cmd in (["info"], ["ls"], ["info", "--json"]):
        code, out, err = run(cmd + [str(p)])
        assert code == 1 and out == b""
        _assert_one_line_error(err, "bad.brdfz: ", message)


def test_missing_file(tmp_path):
    code, _, err = run(["info", str(tmp_path / "nope.brdfz")])
    assert code == 1
    _assert_one_line_error(err, "nope.brdfz: cannot read")


# ---------------------------------------------------------------------------------------- add


def test_add_creates_and_merges(files):
    code, _, err = run(["add", "lib.brdfz", "a.brdfz", "b.brdfz"])
    assert code == 0 and err == ""
    lib = read_archive("lib.brdfz")
    assert lib.names() == ["np-v1", "gold", "blue", "gold.mlp"] and lib.is_self_contained()
    assert _listing(files) == ["a.brdfz", "b.brdfz", "gold2.brdfz", "lib.brdfz"]


def test_add_refuses_duplicates_without_f(files):
    run(["add", "lib.brdfz", "a.brdfz"])
    before = open("lib.brdfz", "rb").read()
    code, out, err = run(["add", "lib.brdfz", "b.brdfz", "gold2.brdfz"])
    assert code == 1
    _assert_one_line_error(err, "lib.brdfz: entry 'gold' (from gold2.brdfz) already exists; use -f to replace it")
    assert open("lib.brdfz", "rb").read() == before  # nothing written, b.brdfz not half-added
    assert _listing(files) == ["a.brdfz", "b.brdfz", "gold2.brdfz", "lib.brdfz"]


def test_add_f_replaces_in_place_and_models_are_not_duplicated(files):
    run(["add", "lib.brdfz", "a.brdfz"])
    code, _, err = run(["add", "-f", "lib.brdfz", "gold2.brdfz", "a.brdfz", "gold2.brdfz"])
    assert code == 0, err
    lib = read_archive("lib.brdfz")
    assert lib.names() == ["np-v1", "gold", "blue"]
    assert np.all(lib.get("gold").z == 1) and len(lib.models()) == 1
    code, _, _ = run(["add", "lib.brdfz", "a.brdfz"])
    assert code == 1  # gold/blue exist; the model alone would have been skipped silently


def test_add_bad_source_leaves_nothing(files):
    open("junk.brdfz", "wb").write(b"junk")
    code, _, err = run(["add", "new.brdfz", "a.brdfz", "junk.brdfz"])
    assert code == 1
    _assert_one_line_error(err, "junk.brdfz: not a brdfz archive")
    assert not os.path.exists("new.brdfz")
    assert not [f for f in os.listdir(files) if f.endswith(".tmp")]


def test_add_to_a_non_archive_library_is_refused(files):
    open("notes.txt", "wb").write(b"my notes")
    code, _, err = run(["add", "notes.txt", "a.brdfz"])
    assert code == 1
    _assert_one_line_error(err, "notes.txt: not a brdfz archive")
    assert open("notes.txt", "rb").read() == b"my notes"


# ------------------------------------------------------------------------------------ extract


def test_extract_brings_needed_models(files):
    run(["add", "lib.brdfz", "a.brdfz", "b.brdfz"])
    code, _, err = run(["extract", "lib.brdfz", "gold", "-o", "gold.brdfz"])
    assert code == 0, err
    out = read_archive("gold.brdfz")
    assert out.names() == ["np-v1", "gold"] and out.is_self_contained()
    code, _, _ = run(["extract", "lib.brdfz", "gold.mlp", "-o", "mlp.brdfz"])
    assert read_archive("mlp.brdfz").names() == ["gold.mlp"]
    code, _, _ = run(["extract", "lib.brdfz", "-o", "all.brdfz"])
    assert read_archive("all.brdfz") == read_archive("lib.brdfz")


def test_extract_never_overwrites_without_f(files):
    run(["add", "lib.brdfz", "a.brdfz"])
    open("gold.brdfz", "wb").write(b"precious")
    code, _, err = run(["extract", "lib.brdfz", "gold", "-o", "gold.brdfz"])
    assert code == 1
    _assert_one_line_error(err, "gold.brdfz: already exists; use -f to overwrite")
    assert open("gold.brdfz", "rb").read() == b"precious"
    code, _, _ = run(["extract", "-f", "lib.brdfz", "gold", "-o", "gold.brdfz"])
    assert code == 0 and read_archive("gold.brdfz").names() == ["np-v1", "gold"]


def test_extract_missing_name(files):
    run(["add", "lib.brdfz", "a.brdfz"])
    code, out, err = run(["extract", "lib.brdfz", "gold", "nope", "-o", "x.brdfz"])
    assert code == 1 and out == b""
    _assert_one_line_error(err, "lib.brdfz: entry 'nope' not found")
    assert not os.path.exists("x.brdfz")


def test_extract_to_stdout(files):
    code, out, err = run(["extract", "a.brdfz", "blue", "-o", "-"])
    assert code == 0 and err == ""
    assert Archive.from_bytes(out).names() == ["np-v1", "blue"]


def test_extract_warns_when_model_is_not_embedded(files):
    code, _, err = run(["extract", LIBRARY, "materials/red", "-o", "red.brdfz"])
    assert code == 0 and "warning" in err and "not embedded" in err
    assert read_archive("red.brdfz").names() == ["materials/red"]


# ----------------------------------------------------------------------------------------- rm


def test_rm(files):
    run(["add", "lib.brdfz", "a.brdfz", "b.brdfz"])
    code, _, err = run(["rm", "lib.brdfz", "gold", "gold.mlp"])
    assert code == 0, err
    assert read_archive("lib.brdfz").names() == ["np-v1", "blue"]
    before = open("lib.brdfz", "rb").read()
    code, _, err = run(["rm", "lib.brdfz", "blue", "gold"])
    assert code == 1
    _assert_one_line_error(err, "lib.brdfz: entry 'gold' not found")
    assert open("lib.brdfz", "rb").read() == before  # all or nothing: 'blue' is still there


def test_rm_needs_names(files):
    code, _, _ = run(["rm", "a.brdfz"])
    assert code == 2  # usage error


# ---------------------------------------------------------------------------------- atomicity


def test_failed_write_leaves_no_temp_file_and_keeps_the_library(files, monkeypatch):
    run(["add", "lib.brdfz", "a.brdfz"])
    before = open("lib.brdfz", "rb").read()

    def boom(src, dst):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr("brdfz.fileio.os.replace", boom)
    code, _, err = run(["rm", "lib.brdfz", "gold"])
    assert code == 1
    _assert_one_line_error(err, "lib.brdfz: cannot write: No space left on device")
    assert open("lib.brdfz", "rb").read() == before
    assert _listing(files) == ["a.brdfz", "b.brdfz", "gold2.brdfz", "lib.brdfz"]


def test_real_process_exit_codes(tmp_path):
    shutil.copy(LIBRARY, tmp_path / "lib.brdfz")
    env = {"PYTHONPATH": ROOT + os.pathsep + os.environ.get("PYTHONPATH", "")}
    ok = brdfz("ls", "lib.brdfz", cwd=tmp_path, env=env)
    assert ok.returncode == 0 and "blue-acrylic" in ok.stdout
    bad = brdfz("rm", "lib.brdfz", "nope", cwd=tmp_path, env=env)
    assert bad.returncode == 1 and bad.stdout == ""
    assert bad.stderr == "brdfz: error: lib.brdfz: entry 'nope' not found\n"
    assert _listing(tmp_path) == ["lib.brdfz"]
