"""``render -j`` and ``bench -j``: the same images and numbers for every N, a failing entry alone."""

from __future__ import annotations

import json
import os

import pytest

from helpers import analytic_files, brdfz as _brdfz, run_main

FAST = ["--no-refine", "--no-correction", "--fraction", "0.01"]
SMALL = ["--resolution", "16", "--spp", "2"]


def brdfz(*args, cwd, cache):
    """A real process: -j N starts worker processes of its own."""
    return _brdfz(*args, cwd=cwd, env={"BRDFZ_CACHE": str(cache)})


@pytest.fixture(scope="module")
def work(tmp_path_factory):
    d = tmp_path_factory.mktemp("render-bench")
    analytic_files(d, ["lambert-terracotta", "ggx-red-plastic"])
    return d


@pytest.fixture(scope="module")
def library(work):
    """Two latent entries, and a copy with an entry between them whose model exists nowhere."""
    from brdfz.archive import Archive, LatentEntry, read_archive, write_archive

    r = run_main("encode", *FAST, "-q", "-o", "lib.brdfz", "lambert-terracotta.binary", "ggx-red-plastic.binary",
                 cwd=work, env={"BRDFZ_CACHE": str(work / "cache")})
    assert r.returncode == 0, r.stderr
    good = read_archive(str(work / "lib.brdfz")).entries
    broken = LatentEntry("broken", good[0].z, b"\x01" * 16, "", None, "float16")
    write_archive(Archive([good[0], broken, good[1]]), str(work / "bad.brdfz"))
    return work / "lib.brdfz"


def _mitsuba():
    pytest.importorskip("mitsuba", reason="needs Mitsuba 3 (pip install 'brdfz[render]')")


@pytest.mark.slow
def test_render_j2_gives_the_images_of_j1(work, library):
    _mitsuba()
    cache = work / "cache"
    outs = {}
    for j in (2, 1):  # -j 2 first: its workers decode the tables, -j 1 then reads them from the cache
        r = brdfz("render", library, *SMALL, "-j", j, "-o", f"each-j{j}", cwd=work, cache=cache)
        assert r.returncode == 0, r.stderr
        s = brdfz("render", library, *SMALL, "-j", j, "--sheet", "-o", f"sheet-j{j}.exr", cwd=work, cache=cache)
        assert s.returncode == 0, s.stderr
        folder = work / f"each-j{j}"
        outs[j] = ({f: (folder / f).read_bytes() for f in sorted(os.listdir(folder))},
                   (work / f"sheet-j{j}.exr").read_bytes())
    assert sorted(outs[1][0]) == ["ggx-red-plastic.png", "lambert-terracotta.png"]
    assert outs[1] == outs[2]
    from brdfz.bench.exr import read_exr

    sheet = read_exr(str(work / "sheet-j1.exr"))
    assert sheet.shape == (16, 2 * 16 + 4, 3) and sheet.max() > 0


@pytest.mark.slow
def test_a_failing_entry_is_named_and_the_others_are_written(work, library):
    _mitsuba()
    r = brdfz("render", "bad.brdfz", *SMALL, "-j", 2, "--json", "-o", "bad-previews", cwd=work, cache=work / "cache")
    assert r.returncode == 1
    assert "Traceback" not in r.stderr
    errors = [ln for ln in r.stderr.splitlines() if ln.startswith("brdfz: error: ")]
    assert len(errors) == 2
    assert errors[0].startswith("brdfz: error: bad.brdfz: entry 'broken'") and "model" in errors[0]
    assert errors[1] == "brdfz: error: bad.brdfz: 1 of 3 entries failed (2 rendered)"
    assert sorted(os.listdir(work / "bad-previews")) == ["ggx-red-plastic.png", "lambert-terracotta.png"]
    rows = json.loads(r.stdout)
    assert [x["status"] for x in rows] == ["rendered", "failed", "rendered"]
    assert rows[1]["entry"] == "broken" and rows[0]["output"] == os.path.join("bad-previews", "lambert-terracotta.png")


BENCH = ["--methods", "npf", "--resolution", "16", "--lights", "8"]


@pytest.mark.slow
def test_bench_j2_gives_the_numbers_of_j1(work):
    inputs = ["lambert-terracotta.binary", "ggx-red-plastic.binary"]
    reports = {}
    for j in (1, 2):
        r = brdfz("bench", *inputs, *BENCH, "-j", j, "-q", "--json", f"bench-j{j}.json", cwd=work, cache=work / "cache")
        assert r.returncode == 0, r.stderr
        reports[j] = json.loads((work / f"bench-j{j}.json").read_text())

    def untimed(rows):
        return [{k: v for k, v in row.items() if not k.endswith("_s")} for row in rows]

    for key in ("results", "summary"):
        assert untimed(reports[1][key]) == untimed(reports[2][key])
    assert [(x["material"], x["method"]) for x in reports[2]["results"]] == [
        ("lambert-terracotta", "npf"), ("ggx-red-plastic", "npf")]
    assert all(x["psnr"]["default"] is None or x["psnr"]["default"] > 20 for x in reports[2]["results"])
    assert reports[1]["notes"] == reports[2]["notes"] and reports[1]["protocol"] == reports[2]["protocol"]


@pytest.mark.parametrize("j", [pytest.param(1, marks=pytest.mark.slow), 2])
def test_bench_stops_on_a_bad_input_with_one_line_for_every_j(work, j):
    (work / "trunc.binary").write_bytes((work / "ggx-red-plastic.binary").read_bytes()[:5000])
    r = brdfz("bench", "lambert-terracotta.binary", "trunc.binary", *BENCH, "-j", j, "-q", cwd=work,
              cache=work / "cache")
    assert r.returncode == 1 and "Traceback" not in r.stderr
    assert r.stderr.startswith("brdfz: error: trunc.binary: truncated MERL file")
    assert len(r.stderr.strip().splitlines()) == 1
