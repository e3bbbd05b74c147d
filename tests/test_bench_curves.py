"""``brdfz bench --curves``: PSNR against bytes per entry, one line per method family, one panel per
set and environment; the same points in ``--json``; shared data kept apart from bytes per entry."""

import json
import math
import os
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from helpers import REPO, analytic_files, run_main

SVG = "{http://www.w3.org/2000/svg}"
FAST = ["--resolution", "16", "--lights", "8"]
DIM_BITS = (1, 2, 3)


def run(argv):
    """(exit code, stdout, stderr) of ``brdfz ARGV`` through the entry point, in this process."""
    r = run_main(*argv)
    return r.returncode, r.stdout, r.stderr


def _dim_family():
    """A cheap family of three points: the table darkened by 2^-b at 10^b bytes per entry, sharing
    1,000 b bytes; its points lie one decade apart on the x axis."""
    from brdfz.bench.methods import Encoded, Method, register_method
    from brdfz.brdf import MerlTable

    class Dim(Method):
        def __init__(self, ctx, name):
            self.name = name
            self.bits = int(name.rsplit("b", 1)[1])
            self.shared_bytes = 1000 * self.bits

        def encode(self, table):
            return Encoded(table.stored.copy(), 10 ** self.bits)

        def decode(self, enc):
            return MerlTable(np.where(enc.payload >= 0, enc.payload * (1 - 2.0 ** -self.bits), enc.payload))

    register_method("dim-test", Dim, default=False, pattern=r"dim-test-b\d+",
                    expand=lambda ctx: [f"dim-test-b{b}" for b in DIM_BITS])


@pytest.fixture(scope="module")
def work(tmp_path_factory):
    from brdfz.bench.demo import demo_file
    from brdfz.bench.envmap import default_envmap
    from brdfz.bench.exr import write_exr

    d = tmp_path_factory.mktemp("curves")
    analytic_files(d, ["ggx-red-plastic"])
    shutil.copy(demo_file("aurora_white_rgb"), d / "aurora_white_rgb.bsdf")
    write_exr(str(d / "dusk.exr"), default_envmap().pixels[::2, ::2] * 0.5)
    return d


@pytest.fixture(scope="module")
def bench_run(work):
    """One run on a MERL file (split 'user') and an RGL file (split 'rgl'), two environments."""
    from brdfz.bench.methods import METHODS

    _dim_family()
    argv = ["bench", "ggx-red-plastic.binary", "aurora_white_rgb.bsdf", "--methods", "npf,dim-test",
            "--envmap", "default", "--envmap", "dusk.exr", "--curves", "c.svg", "--json", "r.json",
            "--markdown", "report/r.md"] + FAST
    os.makedirs(work / "report", exist_ok=True)
    try:
        r = run_main(*argv, cwd=work, env={"BRDFZ_CACHE": str(work / "cache")})
    finally:
        METHODS.pop("dim-test")
    assert r.returncode == 0, r.stderr
    return work


def test_svg_draws_a_log_x_panel_per_set_and_environment_with_a_line_per_family(bench_run):
    root = ET.parse(bench_run / "c.svg").getroot()  # well-formed XML
    assert root.tag == SVG + "svg"
    panels = root.findall(f"{SVG}g[@class='panel']")
    assert sorted((p.get("data-set"), p.get("data-environment")) for p in panels) == \
        [("rgl", "default"), ("rgl", "dusk"), ("user", "default"), ("user", "dusk")]
    for p in panels:
        lines = p.findall(f"{SVG}polyline[@class='curve']")
        assert [ln.get("data-family") for ln in lines] == ["npf", "dim-test"]
        axis = p.find(f"{SVG}g[@class='x-axis']")
        assert axis.get("data-scale") == "log10"
        ticks = [(float(t.get("data-value")), float(t.get("x1"))) for t in axis.findall(f"{SVG}line[@class='tick']")]
        assert [v for v, _ in ticks] == [10.0 ** k for k in range(1, 1 + len(ticks))] and len(ticks) >= 4
        steps = np.diff([x for _, x in ticks])
        assert np.allclose(steps, steps[0]) and steps[0] > 0  # one decade, one width
        dim = [tuple(map(float, xy.split(","))) for xy in lines[1].get("points").split()]
        assert len(dim) == len(DIM_BITS)
        # 10, 100, 1,000 bytes: a decade apart, on the tick of each; brighter with more bits
        assert np.allclose([x for x, _ in dim], [x for v, x in ticks if v in (10, 100, 1000)])
        assert dim[0][1] > dim[1][1] > dim[2][1]  # SVG y grows downwards
    legend = " ".join(t.text for t in root.find(f"{SVG}g[@class='legend']").iter(f"{SVG}text"))
    assert "npf: no shared data" in legend
    assert "dim-test: shared 1 KB (b1) .. 3 KB (b3)" in legend


def test_json_holds_the_curves_and_they_are_the_means_of_the_results(bench_run):
    report = json.loads((bench_run / "r.json").read_text())
    curves = report["curves"]
    assert curves["environments"] == ["default", "dusk"]
    assert [g["name"] for g in curves["groups"]] == ["user", "rgl"]
    checked = 0
    for g in curves["groups"]:
        assert [f["family"] for f in g["families"]] == ["npf", "dim-test"]
        for f in g["families"]:
            for p in f["points"]:
                rows = [r for r in report["results"] if r["method"] == p["method"] and r["material"] in g["materials"]]
                assert p["n"] == len(rows) == 1
                assert p["bytes"] == np.mean([r["bytes"] for r in rows])
                assert p["shared_bytes"] == rows[0]["shared_bytes"]
                for e in curves["environments"]:
                    assert p["psnr"][e] == pytest.approx(np.mean([r["psnr"][e] for r in rows]), abs=1e-4)
                checked += 1
        dim = g["families"][1]
        # shared bytes stay apart: bytes per entry are the payload alone
        assert [(p["label"], p["bytes"], p["shared_bytes"]) for p in dim["points"]] == \
            [(f"b{b}", 10.0 ** b, 1000 * b) for b in DIM_BITS]
        assert dim["shared"] == "shared 1 KB (b1) .. 3 KB (b3)"
        assert g["families"][0]["points"][0]["bytes"] == 3264
    assert checked == 2 * (1 + len(DIM_BITS))
    assert {m["name"]: m["family"] for m in report["methods"]}["dim-test-b2"] == "dim-test"


def test_markdown_shows_the_figure_and_the_points(bench_run):
    text = (bench_run / "report" / "r.md").read_text()
    assert "![PSNR against bytes per entry](../c.svg)" in text  # relative to the markdown file
    assert "### rgl (1 material)" in text and "### user (1 material)" in text
    assert "| dim-test | b3 | 1,000 | 3 KB |" in text and "| npf | npf | 3,264 | none |" in text


def test_png_next_to_the_svg_or_a_note(bench_run):
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        assert not (bench_run / "c.png").exists()
        return
    assert (bench_run / "c.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_curves_output_is_refused_without_f(bench_run, monkeypatch):
    monkeypatch.chdir(bench_run)
    code, _, err = run(["bench", "ggx-red-plastic.binary", "--methods", "npf", "--curves", "c.svg"] + FAST)
    assert code == 1 and "c.svg" in err and "already exists" in err and err.count("\n") == 1
    code, _, err = run(["bench", "ggx-red-plastic.binary", "--methods", "npf", "--curves", "c.png"] + FAST)
    assert code == 1 and "c.png" in err and "SVG" in err and err.count("\n") == 1


def test_without_matplotlib_the_svg_comes_with_a_note(work, monkeypatch):
    import builtins

    real_import = builtins.__import__

    def no_matplotlib(name, *args, **kwargs):
        if name == "matplotlib" or name.startswith("matplotlib."):
            raise ImportError("no matplotlib here")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_matplotlib)
    monkeypatch.setenv("BRDFZ_CACHE", str(work / "cache"))
    monkeypatch.chdir(work)
    code, _, err = run(["bench", "--analytic", "lambert-white", "--methods", "npf", "--curves", "lone.svg"] + FAST)
    assert code == 0, err
    assert "matplotlib is not installed: lone.svg only, no PNG" in err
    assert (work / "lone.svg").is_file() and not (work / "lone.png").exists()


@pytest.mark.slow  # one latent encode in each command (about 15 s each on 2 cores)
def test_a_level_costs_the_bytes_of_the_file_brdfz_encode_writes(work, monkeypatch):
    monkeypatch.setenv("BRDFZ_CACHE", str(work / "cache"))
    monkeypatch.chdir(work)
    code, _, err = run(["encode", "ggx-red-plastic.binary", "--level", "tiny", "-o", "tiny.brdfz", "-q"])
    assert code == 0, err
    code, _, err = run(["bench", "ggx-red-plastic.binary", "--methods", "brdfz-level-tiny", "--json", "level.json",
                        "-q"] + FAST)
    assert code == 0, err
    report = json.loads((work / "level.json").read_text())
    (row,) = report["results"]
    assert row["method"] == "brdfz-level-tiny" and row["bytes"] == os.path.getsize(work / "tiny.brdfz")
    (fam,) = report["curves"]["groups"][0]["families"]
    (point,) = fam["points"]
    assert fam["family"] == "brdfz-level" and point["label"] == "tiny" and point["bytes"] == row["bytes"]
    assert point["shared_bytes"] > 3_000_000 and fam["shared"].startswith("shared 3.")  # the decoder, apart
    assert math.isfinite(point["psnr"]["default"]) and point["psnr"]["default"] > 30


def test_size_curve_script_draws_with_the_same_writer(tmp_path):
    src = os.path.join(REPO, "benchmarks", "results", "2026-12-18f-size-curve.json")
    doc = tmp_path / "size-curve.json"
    shutil.copy(src, doc)
    r = subprocess.run([sys.executable, os.path.join(REPO, "benchmarks", "size_curve.py"), "--json", str(doc),
                        "--svg", str(tmp_path / "s.svg"), "--from-json"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    root = ET.parse(tmp_path / "s.svg").getroot()
    panels = root.findall(f"{SVG}g[@class='panel']")
    assert len(panels) == 2 * 3  # NBRDF and RGL x default, Grace, Uffizi
    fams = [ln.get("data-family") for ln in panels[0].findall(f"{SVG}polyline[@class='curve']")]
    assert fams == ["brdfz-level", "pca", "released-latent", "npf", "brdfz-mainnet"]
    legend = " ".join(t.text for t in root.find(f"{SVG}g[@class='legend']").iter(f"{SVG}text"))
    assert "brdfz encode --level: shared 3." in legend and "(tiny, small); none (default, large, max)" in legend
