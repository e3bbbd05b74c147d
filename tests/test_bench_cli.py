"""``brdfz bench`` on the command line."""

import json
import os

import numpy as np
import pytest

from helpers import cached_analytic_table as _table, run_main

pytestmark = pytest.mark.usefixtures("memoized_analytic_tables")


def run(argv):
    """(exit code, stdout, stderr) of ``brdfz ARGV`` through the entry point, in this process."""
    r = run_main(*argv)
    return r.returncode, r.stdout, r.stderr


FAST = ["--resolution", "40", "--lights", "64"]


@pytest.fixture
def unavailable_method():
    from brdfz.bench.methods import METHODS, MethodUnavailable, register_method

    def factory(ctx):
        raise MethodUnavailable("needs weights that are not here")

    register_method("unavailable-test", factory, default=False)
    yield "unavailable-test"
    METHODS.pop("unavailable-test")


def test_bench_without_files_runs_on_the_analytic_corpus(tmp_path, monkeypatch, unavailable_method):
    monkeypatch.setenv("BRDFZ_CACHE", str(tmp_path / "cache"))
    j, md = tmp_path / "r.json", tmp_path / "r.md"
    code, out, err = run(["bench", "--analytic", "ggx-red-plastic", "--methods", "npf,pca-k2,unavailable-test",
                          "--pca-train", "analytic", "--reference", str(tmp_path / "absent.npz"),
                          "--json", str(j), "--markdown", str(md)] + FAST)
    assert code == 0, err
    assert "embedded analytic corpus" in err
    report = json.loads(j.read_text())  # strict JSON (no NaN/Infinity)
    assert [m["name"] for m in report["materials"]] == ["ggx-red-plastic"]
    assert {s["method"] for s in report["summary"]} == {"npf", "pca-k2"}
    by = {r["method"]: r for r in report["results"]}
    assert by["npf"]["bytes"] == 3264 and by["npf"]["psnr"]["default"] > 50
    assert by["pca-k2"]["bytes"] == 24 and by["pca-k2"]["shared_bytes"] > 4 * 1_000_000 * 4
    assert by["npf"]["encode_s"] >= 0 and by["npf"]["decode_s"] >= 0 and by["npf"]["table_rmse"] < 0.05
    assert {s["name"] for s in report["skipped"]} == {"unavailable-test"}
    assert any("leaving out" in n for n in report["notes"])
    assert report["protocol"]["resolution"] == 40 and report["protocol"]["envmaps"][0]["name"] == "default"
    text = md.read_text()
    assert "| method | bytes/BRDF |" in text and "ggx-red-plastic" in text and "Command:" in text
    assert "MEAN (1)" in out and "PSNR default" in out
    assert "skipped unavailable-test: needs weights" in out
    # outputs exist: refused without -f, before any work
    code, _, err = run(["bench", "--analytic", "ggx-red-plastic", "--methods", "npf", "--json", str(j)])
    assert code == 1 and "already exists" in err


def test_repeated_runs_give_identical_psnrs(tmp_path, monkeypatch):
    monkeypatch.setenv("BRDFZ_CACHE", str(tmp_path / "cache"))
    from brdfz.bench.envmap import load_envmap
    from brdfz.bench.methods import BenchContext, Encoded, Method, METHODS, register_method
    from brdfz.bench.runner import BenchOptions, collect_materials, run_bench

    class Halve(Method):
        name = "halve-test"

        def encode(self, table):
            return Encoded(table.stored.copy(), 8)

        def decode(self, enc):
            from brdfz.brdf import MerlTable

            return MerlTable(np.where(enc.payload >= 0, enc.payload * 0.9, enc.payload))

    class Identity(Halve):
        name = "identity-test"

        def decode(self, enc):
            from brdfz.brdf import MerlTable

            return MerlTable(enc.payload)

    register_method("halve-test", Halve)
    register_method("identity-test", Identity)
    try:
        mats = collect_materials([], ["lambert-white"])
        reports = [run_bench(mats, [load_envmap("default")], ["halve-test,identity-test"], BenchContext(),
                             BenchOptions(32, 32)) for _ in range(2)]
    finally:
        METHODS.pop("halve-test")
        METHODS.pop("identity-test")
    a, b = ([r["psnr"] for r in rep["results"]] for rep in reports)
    assert a == b
    assert a[1]["default"] is None  # identity: infinite PSNR, written as null in JSON
    assert 15 < a[0]["default"] < 30  # 10 % darker everywhere: 20 log10(1 / 0.1) = 20 dB
    from brdfz.bench.report import text_table

    assert " inf " in text_table(reports[0])


def test_bad_envmap_is_a_one_line_error(tmp_path):
    bad = tmp_path / "bad.exr"
    bad.write_bytes(b"this is no exr")
    code, out, err = run(["bench", "--envmap", str(bad), "--methods", "npf"])
    assert code == 1
    assert err.count("\n") == 1 and err.startswith("brdfz: error:") and "bad.exr" in err
    code, out, err = run(["bench", "--envmap", str(tmp_path / "missing.exr")])
    assert code == 1 and err.count("\n") == 1
    code, out, err = run(["bench", "--methods", "no-such-method", "--analytic", "lambert-white"])
    assert code == 1 and "unknown method" in err
    code, out, err = run(["bench", "--analytic", "no-such-material"])
    assert code == 1 and "unknown analytic material" in err


def test_folder_input_ignores_stray_files_and_writes_images(tmp_path, monkeypatch):
    monkeypatch.setenv("BRDFZ_CACHE", str(tmp_path / "cache"))
    from brdfz.bench.exr import read_exr
    from brdfz.bench.png import read_png_size
    from brdfz.formats.merl import write_merl

    data = tmp_path / "data"
    data.mkdir()
    write_merl(_table("lambert-terracotta"), str(data / "terracotta.binary"))
    (data / "README.txt").write_text("not a BRDF")
    env = tmp_path / "env.exr"
    from brdfz.bench.envmap import default_envmap
    from brdfz.bench.exr import write_exr

    write_exr(str(env), default_envmap().pixels[::2, ::2])  # a user file, 128x64
    images = tmp_path / "img"
    plot = tmp_path / "plot.png"
    code, out, err = run(["bench", str(data), "--methods", "npf", "--envmap", str(env), "--envmap", "default",
                          "--images", str(images), "--plot", str(plot), "-v", "--resolution", "32",
                          "--lights", "32"])
    assert code == 0, err
    assert "ignoring" in err and "README.txt" in err
    assert "PSNR env" in out and "PSNR default" in out and "terracotta" in out
    names = sorted(os.listdir(images))
    assert names == sorted(["terracotta__env__reference.exr", "terracotta__env__npf.exr", "terracotta__env__npf.png",
                            "terracotta__default__reference.exr", "terracotta__default__npf.exr",
                            "terracotta__default__npf.png"])
    ref = read_exr(str(images / "terracotta__default__reference.exr"))
    assert ref.shape == (32, 32, 3) and ref.max() > 0
    assert read_png_size((images / "terracotta__default__npf.png").read_bytes()) == (3 * 32 + 4, 32)
    try:
        import matplotlib  # noqa: F401

        assert plot.is_file()
    except ImportError:
        assert "matplotlib is not installed" in err and not plot.exists()
    # images exist now: refused without -f
    code, _, err = run(["bench", str(data), "--methods", "npf", "--images", str(images)])
    assert code == 1 and "already exists" in err


def test_list_methods():
    code, out, _ = run(["bench", "--list-methods"])
    assert code == 0
    for name in ("npf", "pca", "paper-np", "brdfz-latent", "brdfz-mainnet"):
        assert name in out


@pytest.mark.slow  # the demo's 9 materials
def test_bench_with_no_arguments_is_a_labelled_demo(tmp_path, monkeypatch):
    from brdfz.bench.demo import DEMO_ANALYTIC, DEMO_MEASURED, DEMO_METHODS, OOD_SPLIT, SEEN_SPLIT

    monkeypatch.setenv("BRDFZ_CACHE", str(tmp_path / "cache"))
    j = tmp_path / "r.json"
    code, out, err = run(["bench", "--methods", "npf", "--json", str(j)] + FAST)
    assert code == 0, err
    assert "a demo on 3 real measurements shipped with brdfz" in err and "saw in training" in err
    assert "Out-of-distribution check" in err and "README" in err
    report = json.loads(j.read_text())
    assert [m["name"] for m in report["materials"]] == list(DEMO_MEASURED + DEMO_ANALYTIC)
    assert [(m["source"], m["split"]) for m in report["materials"]] == \
        [("rgl", SEEN_SPLIT)] * len(DEMO_MEASURED) + [("analytic", OOD_SPLIT)] * len(DEMO_ANALYTIC)
    # one mean row per group, labelled, besides the overall mean
    assert f"MEAN {SEEN_SPLIT} ({len(DEMO_MEASURED)})" in out and f"MEAN {OOD_SPLIT} ({len(DEMO_ANALYTIC)})" in out
    assert set(DEMO_METHODS[0].split(",")) == {"npf", "pca-k5", "brdfz-latent", "brdfz-mainnet"}
