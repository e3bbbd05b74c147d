"""brdfz explore: the static explorer site, and the page itself in headless Chromium (Playwright)."""

import json
import re

import numpy as np
import pytest

from brdfz.archive import read_archive
from brdfz.bench.png import read_png_size
from brdfz.edit.explore import MARKER, pca_2d
from brdfz.edit.viewer import DECODED_GRID
from helpers import brdfz, cli

MATERIALS = ["lambert-white", "lambert-terracotta", "ggx-red-plastic", "ggx-blue-gloss", "beckmann-gray-rough"]
SMALL = ["--resolution", "20", "--step-resolution", "12", "--lights", "4", "--pairs", "1", "--steps", "2",
         "--neighbours", "3"]


run = cli


@pytest.fixture(scope="module")
def library(tmp_path_factory):
    from edit_data import encode_analytic

    d = tmp_path_factory.mktemp("explore")
    encode_analytic(d, MATERIALS, library="lib.brdfz")
    return d / "lib.brdfz"


@pytest.fixture(scope="module")
def site(library):
    out = library.parent / "site"
    r = run("explore", library, "-o", out, *SMALL, "--json")
    assert r.exit_code == 0, r.output
    return out, json.loads(r.output)


def page_data(site_dir):
    html = (site_dir / "index.html").read_text()
    m = re.search(r'<script id="data" type="application/json">(.*?)</script>', html, re.S)
    return json.loads(m.group(1))


def test_site_holds_the_map_thumbnails_and_neighbours(library, site):
    out, doc = site
    data = page_data(out)
    arc = read_archive(str(library))
    Z = np.stack([e.z for e in arc.latents()]).astype(np.float64)
    assert [e["name"] for e in data["entries"]] == MATERIALS and doc["entries"] == 5
    xy, _ = pca_2d(Z)
    np.testing.assert_allclose([[e["x"], e["y"]] for e in data["entries"]], xy, atol=1e-4)
    for i, e in enumerate(data["entries"]):
        assert read_png_size((out / e["thumb"]).read_bytes()) == (20, 20)
        d = np.linalg.norm(Z - Z[i], axis=1)
        d[i] = np.inf
        assert [n["index"] for n in e["neighbours"]] == list(np.argsort(d, kind="stable")[:3])
        assert 0 < e["albedo_max"] < 1.5
    # each entry's nearest neighbour has a precomputed blend of 2 steps
    for i, e in enumerate(data["entries"]):
        j = e["neighbours"][0]["index"]
        steps = data["interpolations"][f"{min(i, j)}-{max(i, j)}"]
        assert len(steps) == 2 and all(read_png_size((out / s).read_bytes()) == (12, 12) for s in steps)
    total = sum(p.stat().st_size for p in out.rglob("*") if p.is_file())
    nu, nv, nw = DECODED_GRID
    grid = 4 * (nu * nv * nw * 3 * 2) // 3  # a latent's decoded grid, float16 RGB in base64
    assert doc["bytes"] <= total < 120_000 + len(MATERIALS) * grid
    # the white Lambertian reflects more than the terracotta one: the energy colours say so
    alb = {e["name"]: e["albedo_max"] for e in data["entries"]}
    assert alb["lambert-white"] > alb["lambert-terracotta"]


def test_site_is_deterministic(library, site, tmp_path):
    out, _ = site
    again = tmp_path / "again"
    assert run("explore", library, "-o", again, *SMALL).exit_code == 0
    assert (again / "index.html").read_bytes() == (out / "index.html").read_bytes()


def test_output_folder_rules(library, tmp_path):
    out = tmp_path / "s"
    assert run("explore", library, "-o", out, *SMALL).exit_code == 0
    r = cli("explore", library, "-o", out, *SMALL, catch_exceptions=True)
    assert r.exit_code != 0 and "already exists" in str(r.exception)
    assert run("explore", library, "-o", out, *SMALL, "-f").exit_code == 0  # its own site: replaced
    assert (out / MARKER).exists()
    foreign = tmp_path / "mine"
    foreign.mkdir()
    (foreign / "precious.txt").write_text("keep")
    r = cli("explore", library, "-o", foreign, "-f", *SMALL, catch_exceptions=True)
    assert r.exit_code != 0 and "did not write" in str(r.exception)
    assert (foreign / "precious.txt").read_text() == "keep"
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temp folder left


def test_pca_is_deterministic_and_centred():
    rng = np.random.default_rng(0)
    Z = rng.normal(size=(30, 7)) * np.array([3, 1, 0.5, 0.1, 0.1, 0.1, 0.1])
    xy, ratio = pca_2d(Z)
    np.testing.assert_allclose(xy.mean(axis=0), 0, atol=1e-9)
    assert ratio[0] > ratio[1] > 0
    xy2, _ = pca_2d(Z[::-1])
    np.testing.assert_allclose(xy2[::-1], xy, atol=1e-9)  # same signs whatever the order


@pytest.mark.slow
def test_page_in_headless_chromium(site, tmp_path):
    """Load the page from disk, click an entry, check the neighbours shown, blend, screenshot."""
    from brdfz.edit.browser import unavailable, visit

    why = unavailable()
    if why:
        pytest.skip(why)
    out, _ = site
    data = page_data(out)
    i = 2
    entry = data["entries"][i]
    shot = tmp_path / "explorer.png"
    seen = visit(str(out), entry["name"], str(shot), blend_step=1)
    assert seen["console_errors"] == [] and seen["images_broken"] == 0
    assert seen["selected"] == entry["name"]
    assert seen["neighbours"] == [data["entries"][n["index"]]["name"] for n in entry["neighbours"]]
    j = entry["neighbours"][0]["index"]
    steps = data["interpolations"][f"{min(i, j)}-{max(i, j)}"]
    assert seen["blend_src"] == (steps[0] if i < j else steps[-1])
    assert seen["blend_t"] == "t = 0.33"
    w, h = read_png_size(shot.read_bytes())
    assert (w, h) == (1180, 900)


def test_mainnet_entries_are_shown_off_the_map(library, tmp_path):
    """A library of mainNet entries only: no map, neighbours by rendering PSNR, every network in the page."""
    from brdfz.archive import Archive, MainnetEntry, write_archive
    from brdfz.edit.viewer import entry_net, pack_net

    arc = read_archive(str(library))
    mains = [MainnetEntry(f"{e.name}-m", entry_net(e, arc).layers, "float16") for e in arc.latents()[:3]]
    lib = tmp_path / "mains.brdfz"
    write_archive(Archive(mains), str(lib))
    out = tmp_path / "site"
    r = run("explore", lib, "-o", out, *SMALL, "--json")
    assert r.exit_code == 0, r.output
    data = page_data(out)
    assert [e["kind"] for e in data["entries"]] == ["mainnet"] * 3 and data["interpolations"] == {}
    for i, e in enumerate(data["entries"]):
        assert "x" not in e and len(e["neighbours"]) == 2
        assert [n["distance"] for n in e["neighbours"]] == [None, None]
        assert e["neighbours"][0]["psnr_db"] >= e["neighbours"][1]["psnr_db"]
        import base64
        flat, groups = pack_net(entry_net(read_archive(str(lib)).entries[i]))
        assert base64.b64decode(e["net"]) == flat.tobytes() and e["groups"] == groups


def test_a_library_without_brdf_entries_is_refused(tmp_path):
    from brdfz.archive import Archive, write_archive

    lib = tmp_path / "empty.brdfz"
    write_archive(Archive([]), str(lib))
    r = brdfz("explore", lib, "-o", tmp_path / "s")
    assert r.returncode == 1 and r.stdout == ""
    assert r.stderr.count("\n") == 1 and str(lib) in r.stderr and "no latent or mainnet entry" in r.stderr
    assert not (tmp_path / "s").exists()
