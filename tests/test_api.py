"""The Python API at the package top (brdfz.open, brdfz.encode, brdfz.Archive, brdfz.Entry) and the
runnable examples of docs/python.md."""

import os
import re

import numpy as np
import pytest

import brdfz
from brdfz.archive import LatentEntry, read_archive
from brdfz.archive.lock import library_lock
from brdfz.bench.demo import demo_file
from brdfz.brdf import merl_grid_angles
from brdfz.geometry import rusinkiewicz_to_dirs
from brdfz.runtime.model import shipped_models

from helpers import REPO, cached_analytic_table, ok, run_main

PAINT = demo_file("colodur_azure_4e_rgb")


def _shipped_latent(name, value):
    """A latent entry of the shipped npbrdf model, without running the encoder."""
    sha = bytes.fromhex(shipped_models()["npbrdf"])
    return LatentEntry(name, np.full(7, value, np.float32), sha, "npbrdf", {"source_format": "merl"},
                       dtype="float16")


@pytest.fixture
def library(tmp_path):
    path = tmp_path / "lib.brdfz"
    brdfz.Archive([_shipped_latent("a", 0.1), _shipped_latent("b", -0.2)]).save(path)
    return path


@pytest.fixture(scope="module")
def latent_paint():
    return brdfz.encode(PAINT, refine=False, correction=False)


def test_open_finds_entries_by_name(library):
    lib = brdfz.open(library)
    assert lib.names() == ["a", "b"] and len(lib) == 2 and "a" in lib and "c" not in lib
    assert [e.name for e in lib] == ["a", "b"]
    a = lib["a"]
    assert a.kind == "latent" and a.metadata == {"source_format": "merl"}
    assert np.allclose(a.raw.z, 0.1, atol=1e-3)
    with pytest.raises(brdfz.EntryNotFoundError, match="'c' not found"):
        lib["c"]
    with pytest.raises(LookupError):  # the usual mapping error for pipelines that catch it
        lib["c"]
    assert lib.get("c") is None


def test_open_reports_a_corrupt_file_by_name(tmp_path, library):
    data = bytearray(library.read_bytes())
    data[-3] ^= 0xFF
    bad = tmp_path / "bad.brdfz"
    bad.write_bytes(bytes(data))
    with pytest.raises(brdfz.ArchiveError) as e:
        brdfz.open(bad)
    assert str(bad) in str(e.value) and "checksum" in str(e.value)
    with pytest.raises(brdfz.BrdfzError, match="cannot read"):
        brdfz.open(tmp_path / "missing.brdfz")


def test_save_refuses_to_replace_another_file_unless_asked(tmp_path, library):
    other = tmp_path / "other.brdfz"
    brdfz.Archive([_shipped_latent("x", 0.0)]).save(other)
    before = other.read_bytes()
    lib = brdfz.open(library)
    with pytest.raises(brdfz.OutputExistsError, match="overwrite=True"):
        lib.save(other)
    assert other.read_bytes() == before
    lib.save(other, overwrite=True)
    assert brdfz.open(other).names() == ["a", "b"]
    assert other.read_bytes() == library.read_bytes()  # canonical: same entries, same bytes
    with pytest.raises(brdfz.BrdfzError, match="give save"):
        brdfz.Archive().save()


def test_add_remove_and_save_in_place(library):
    lib = brdfz.open(library)
    lib.add(_shipped_latent("c", 0.3))
    lib.remove("a")
    with pytest.raises(brdfz.InvalidEntryError, match="already exists"):
        lib.add(_shipped_latent("b", 0.0))
    with pytest.raises(brdfz.EntryNotFoundError):
        lib.remove("zzz")
    lib.save()
    assert read_archive(str(library)).names() == ["b", "c"]
    lib.add(_shipped_latent("b", 0.5), replace=True)
    lib.save()
    assert np.allclose(brdfz.open(library)["b"].raw.z, 0.5, atol=1e-3)


def test_saving_in_place_keeps_what_another_writer_saved_meanwhile(library):
    first, second = brdfz.open(library), brdfz.open(library)
    first.add(_shipped_latent("from-first", 0.0))
    second.add(_shipped_latent("from-second", 0.0))
    second.remove("a")
    first.save()
    second.save()
    assert brdfz.open(library).names() == ["b", "from-first", "from-second"]
    assert second.names() == ["b", "from-first", "from-second"]  # the archive holds what it wrote


def test_a_conflicting_in_place_save_writes_nothing(library):
    first, second = brdfz.open(library), brdfz.open(library)
    first.remove("a")
    first.save()
    before = library.read_bytes()
    second.remove("a")  # gone from the file already
    with pytest.raises(brdfz.EntryNotFoundError):
        second.save()
    assert library.read_bytes() == before


def test_save_waits_for_the_library_lock_and_gives_up(library):
    lib = brdfz.open(library)
    lib.add(_shipped_latent("c", 0.0))
    before = library.read_bytes()
    with library_lock(str(library)):
        with pytest.raises(brdfz.LockTimeoutError):
            lib.save(wait=0.2)
    assert library.read_bytes() == before


def test_encode_rejects_bad_input_with_typed_errors(tmp_path):
    with pytest.raises(brdfz.FormatError) as e:
        brdfz.encode(tmp_path / "missing.binary")
    assert str(tmp_path / "missing.binary") in str(e.value)
    junk = tmp_path / "junk.binary"
    junk.write_bytes(b"\x01\x02\x03\x04" * 5)
    with pytest.raises(brdfz.FormatError, match="junk.binary"):
        brdfz.encode(junk)
    with pytest.raises(brdfz.FormatError, match="shape"):
        brdfz.encode(np.zeros((90, 90, 3)))
    with pytest.raises(brdfz.BrdfzError, match="unknown mode"):
        brdfz.encode(PAINT, mode="pca")
    with pytest.raises(brdfz.BrdfzError, match="cannot encode a dict"):
        brdfz.encode({})


def test_encode_writes_what_the_cli_writes(tmp_path, latent_paint):
    out = tmp_path / "cli.brdfz"
    ok(run_main("encode", PAINT, "-o", out, "--no-refine", "--no-correction", "-q", cwd=REPO))
    api = tmp_path / "api.brdfz"
    brdfz.Archive([latent_paint]).save(api)
    assert latent_paint.name == "colodur_azure_4e_rgb" and latent_paint.kind == "latent"
    assert api.read_bytes() == out.read_bytes()


def test_encode_of_a_files_bytes_is_the_encode_of_the_file(latent_paint):
    with open(PAINT, "rb") as f:
        data = f.read()
    from_bytes = brdfz.encode(data, refine=False, correction=False, filename=PAINT)
    assert from_bytes.raw == latent_paint.raw
    assert from_bytes.encoding["observations"] == latent_paint.encoding["observations"] > 0
    with pytest.raises(brdfz.FormatError, match="cut.binary"):
        brdfz.encode(data[:1000], filename="cut.binary")


def test_encode_settings_refuse_contradictions():
    from brdfz.api import encode_settings

    with pytest.raises(brdfz.BrdfzError, match="correction is for latent"):
        encode_settings("mainnet", correction=True)
    with pytest.raises(brdfz.BrdfzError, match="choose the representation"):
        encode_settings("mainnet", level="small")
    with pytest.raises(brdfz.BrdfzError, match="give either"):
        encode_settings(level="small", max_bytes=500)
    with pytest.raises(brdfz.BrdfzError, match="unknown level"):
        encode_settings(level="huge")
    # a level's own fine-tuning unless steps are asked for; the mode's 1,500 otherwise
    assert encode_settings(level="small").level_steps is None
    assert encode_settings(level="small", finetune_steps=50).level_steps == 50
    assert encode_settings("mainnet").finetune_steps == 1500


@pytest.mark.slow  # two table decodes
def test_the_cli_decodes_what_the_api_decodes(tmp_path, latent_paint):
    lib = tmp_path / "one.brdfz"
    brdfz.Archive([latent_paint]).save(lib)
    out = tmp_path / "one.npy"
    ok(run_main("decode", lib, "--format", "npy", "-o", out, "-q", cwd=REPO))
    np.testing.assert_array_equal(np.load(out), latent_paint.table())


def test_a_latent_entry_decodes_to_a_table_and_evaluates_at_directions(latent_paint):
    rgb = latent_paint.table()
    assert rgb.shape == (90, 90, 180, 3) and rgb.dtype == np.float32
    valid = np.all(np.isfinite(rgb), axis=-1)
    assert 0.5 < valid.mean() < 1 and np.all(rgb[valid] >= 0)
    # a blue wall paint: blue reflects most near normal incidence
    assert rgb[5, 5, 90, 2] > rgb[5, 5, 90, 0]
    # eval at bin centres reproduces the table (trilinear interpolation at the sample points)
    th, td, pd = merl_grid_angles()
    idx = (np.array([10, 30, 60]), np.array([5, 40, 20]), np.array([90, 45, 170]))
    wi, wo = rusinkiewicz_to_dirs(th[idx], td[idx], pd[idx])
    np.testing.assert_allclose(latent_paint.eval(wi, wo), rgb[idx], rtol=1e-3, atol=1e-6)
    below = latent_paint.eval(np.array([[0.0, 0.6, -0.8]]), np.array([[0.0, 0.0, 1.0]]))
    assert np.all(below == 0)


@pytest.mark.slow
def test_a_mainnet_entry_from_an_array_evaluates_its_own_network():
    gold = cached_analytic_table("ggx-gold")
    entry = brdfz.encode(gold.rgb, mode="mainnet", name="gold", refine=False, finetune_steps=30)
    assert entry.kind == "mainnet" and entry.name == "gold"
    wi = np.array([[0.0, 0.6, 0.8], [0.3, 0.0, 0.954]])
    wo = np.array([[0.0, -0.6, 0.8], [0.0, 0.0, 1.0]])
    f = entry.eval(wi, wo)
    assert f.shape == (2, 3) and np.all(np.isfinite(f)) and np.all(f >= 0)
    assert f[0, 0] > f[0, 2]  # gold: red over blue at the mirror direction
    table = entry.table()
    assert table.shape == (90, 90, 180, 3)
    with pytest.raises(brdfz.BrdfzError, match="correction is for latent"):
        brdfz.encode(gold.rgb, mode="mainnet", correction=True)


def _doc_blocks():
    text = open(os.path.join(REPO, "docs", "python.md"), encoding="utf-8").read()
    return re.findall(r"```python\n(.*?)```", text, flags=re.S)


def test_docs_python_md_has_examples():
    assert len(_doc_blocks()) >= 3


@pytest.mark.slow  # the examples encode at full settings
def test_docs_python_md_examples_run(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("BRDFZ_CACHE", str(tmp_path / "cache"))
    scope: dict = {}
    for i, block in enumerate(_doc_blocks()):  # one namespace: later blocks use earlier names
        exec(compile(block, f"docs/python.md block {i + 1}", "exec"), scope)
