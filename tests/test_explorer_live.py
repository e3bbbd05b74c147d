"""The explorer's live view, polar plot and slice in headless Chromium (software WebGL2), against the
Python model of the page (``brdfz.edit.viewer``: a latent's decoded grid, a mainNet entry's own
network) in the same scene, and a latent's live view against its own decoder evaluated per pixel.

One page, one browser for the module (software WebGL is slow on a loaded machine); the live
sphere is 96 x 96 under 16 lights here (then the 128-light cut added up in batches). Entries of
each kind: latents of analytic tables (one with a gain/offset correction, so the page's post-step
is exercised), an RGL latent (mean-cos form) and mainNet entries of an RGL file and of an analytic
table (``brdfz encode --mode mainnet``).
"""

import json
import re

import numpy as np
import pytest

from brdfz.archive import Archive, LatentEntry, read_archive, write_archive
from brdfz.archive.entries import CORRECTION_GAIN_OFFSET
from brdfz.bench.envmap import default_envmap
from brdfz.bench.render import psnr
from brdfz.cli.main import cli
from brdfz.edit.viewer import (
    DECODED_GRID, GridNet, entry_decoder, entry_net, entry_view, grid_b64, incidence_plane, live_lights, point_lights,
    render_live, slice_angles,
)
from helpers import cli, shared_path

pytestmark = pytest.mark.slow  # a browser (headless Chromium, software WebGL2)

LIVE = ["--live-resolution", "96", "--live-lights", "16"]
SMALL = ["--resolution", "20", "--step-resolution", "12", "--lights", "4", "--pairs", "1", "--steps", "1",
         "--neighbours", "3"]
RGL = "cardboard_rgb.bsdf"
MIN_DB = 35.0
# A latent's live view against its decoder per pixel (96 px, 16 lights): 54.6-65.9 dB measured on
# this module's latents; the hyperNet's mainNet on the page's grid, which the page used to show,
# was 15.0-36.7 dB from it
DECODER_DB = 45.0


def run(*args):
    r = cli(*args)
    assert r.exit_code == 0, r.output
    return r


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    from edit_data import encode_analytic

    from brdfz.edit.browser import unavailable

    why = unavailable()
    if why:
        pytest.skip(why)
    d = tmp_path_factory.mktemp("live")
    lat = encode_analytic(d, ["lambert-white", "ggx-blue-gloss", "ggx-red-plastic"])
    e = lat[2]
    lat[2] = LatentEntry("ggx-red-corrected", e.z, e.model_hash, e.model_name, dict(e.metadata),
                         correction=(CORRECTION_GAIN_OFFSET, [0.3, -0.2, 0.1, 0.4, -0.5, 0.2]))
    entries = list(lat)
    run("encode", d / "ggx-red-plastic.binary", "-o", d / "red-m.brdfz", "--mode", "mainnet",
        "--finetune-steps", "0", "--dtype", "float16", "--name", "ggx-red-mainnet", "-q")
    entries.append(read_archive(str(d / "red-m.brdfz")).entries[0])
    rgl = shared_path("data", "rgl", RGL)
    import os
    if os.path.exists(rgl):
        run("encode", rgl, "-o", d / "rgl-l.brdfz", "--no-refine", "--name", "cardboard-latent", "-q")
        run("encode", rgl, "-o", d / "rgl-m.brdfz", "--mode", "mainnet", "--finetune-steps", "0",
            "--dtype", "float16", "--name", "cardboard-mainnet", "-q")
        entries += [read_archive(str(d / "rgl-l.brdfz")).entries[0], read_archive(str(d / "rgl-m.brdfz")).entries[0]]
    lib = d / "lib.brdfz"
    write_archive(Archive(entries), str(lib), force=True)
    out = d / "site"
    run("explore", lib, "-o", out, *SMALL, *LIVE)
    html = (out / "index.html").read_text()
    data = json.loads(re.search(r'<script id="data" type="application/json">(.*?)</script>', html, re.S).group(1))
    return lib, out, data


@pytest.fixture(scope="module")
def page(site):
    from brdfz.edit.browser import ExplorerPage

    with ExplorerPage(str(site[1])) as p:
        yield p


@pytest.fixture(scope="module")
def archive(site):
    return read_archive(str(site[0]))


@pytest.fixture(scope="module")
def nets(archive):
    """Each entry as the page shows it, in numpy."""
    return {e.name: entry_view(e, archive) for e in archive.entries}


def rgl_latent(archive):
    """The RGL latent's name (an RGL input decodes in mean-cos form)."""
    if "cardboard-latent" not in {e.name for e in archive.entries}:
        pytest.skip(f"needs ../shared/data/rgl/{RGL}")
    return "cardboard-latent"


def lights(st=None):
    """The light set the page last drew (the full frame's 16, or the fine set's 128 added up)."""
    kind = st["drawn"]["lights"] if st else "environment"
    return point_lights() if kind == "point" else live_lights(default_envmap(), 128 if kind == "fine" else 16)


def compare(page, net, light_set=None, min_db=MIN_DB):
    st = page.state()
    light_set = light_set or lights(st)
    img = page.linear()
    assert np.all(img[..., 3][img[..., 3] > 0] == 1.0)
    ref = render_live(net, light_set, st["rotation"], img.shape[0])
    got = img[..., :3].astype(np.float64)
    inside = img[..., 3] > 0
    np.testing.assert_array_equal(inside, np.any(ref != 0, axis=-1) | inside)  # nothing lit outside the disc
    db = psnr(ref, got, inside)
    assert db >= min_db, f"{net.source}: {db:.1f} dB"
    return db, got


def test_page_data_carries_every_kind(site, nets):
    _, out, data = site
    kinds = {e["name"]: e["kind"] for e in data["entries"]}
    assert kinds["ggx-red-mainnet"] == "mainnet" and kinds["lambert-white"] == "latent"
    assert data["live"]["decoded_grid"] == list(DECODED_GRID)
    nu, nv, nw = DECODED_GRID
    for e in data["entries"]:
        assert (e["kind"] == "latent") == ("live_psnr_db" in e) == ("x" in e) == ("grid" in e) != ("net" in e)
        if e["kind"] == "latent":  # the decoder's values, float16 RGB, as the Python model has them
            assert len(e["grid"]) == 4 * (nu * nv * nw * 3 * 2) // 3 and e["grid"] == grid_b64(nets[e["name"]])
            assert e["post"][3] == float(nets[e["name"]].mean_cos)
            assert e["live_psnr_db"] >= DECODER_DB  # the thumbnail from the grid against the decoder's
        else:
            assert len(e["net"]) < 12_500  # 2,259 weights + 8 post values, float32, base64
    assert data["live"]["resolution"] == 96 and len(data["live"]["environment"]["directions"]) == 16
    assert len(data["live"]["quick"]["directions"]) == 4
    assert data["live"]["fine"] == live_lights(default_envmap(), 128)  # dark regions of the cut are dropped


def test_live_view_matches_the_python_render(page, site, nets):
    """Every entry kind: the page's float target against render_live of the same scene (a latent
    through its decoded grid, a mainNet entry through its network evaluated per pixel)."""
    names = [e["name"] for e in site[2]["entries"]]
    dbs = {}
    for name in names:
        page.select(name)
        st = page.state()
        assert st["error"] is None and st["drawn"]["a"] == name and not st["drawn"]["quick"]
        assert st["drawn"]["lights"] == "fine" and st["drawn"]["n_lights"] == len(lights(st)["directions"]) > 16
        dbs[name], _ = compare(page, nets[name])
    assert page.errors == []
    print("live view vs Python (dB):", {k: round(v, 1) for k, v in dbs.items()})


def test_latent_live_view_is_its_decoder(page, site, archive, nets):
    """A latent's live view against the entry's own decoder (what brdfz decode gives) evaluated at
    every pixel for every light: close, where the hyperNet's mainNet the page used to show is not."""
    latents = [e for e in archive.entries if e.kind == "latent"]
    assert {"ggx-red-corrected", rgl_latent(archive)} <= {e.name for e in latents}
    assert nets["cardboard-latent"].mean_cos and not np.all(nets["ggx-red-corrected"].gain == 1)
    page.js("window.savedFine = LIVE.fine; LIVE.fine = null")  # the full frame's 16 lights, not 113
    try:
        dbs, old = {}, {}
        for e in latents:
            page.select(e.name)
            st = page.state()
            assert st["drawn"]["lights"] == "environment" and st["drawn"]["a"] == e.name
            img = page.linear()
            inside = img[..., 3] > 0
            dec = render_live(entry_decoder(e, archive), lights(st), st["rotation"], img.shape[0])
            dbs[e.name] = psnr(dec, img[..., :3].astype(np.float64), inside)
            old[e.name] = psnr(dec, render_live(GridNet(entry_net(e, archive)), lights(st), st["rotation"],
                                                img.shape[0]), inside)
    finally:
        page.js("LIVE.fine = window.savedFine")
    print("latent live view vs its decoder (dB):", {k: round(v, 1) for k, v in dbs.items()},
          "the hyperNet's mainNet on the grid:", {k: round(v, 1) for k, v in old.items()})
    assert min(dbs.values()) >= DECODER_DB, dbs
    assert max(old.values()) < DECODER_DB, old  # each would fail through the hyperNet's mainNet
    assert page.errors == []


def test_drag_rotates_the_lights(page, nets):
    page.select("ggx-blue-gloss")
    _, before = compare(page, nets["ggx-blue-gloss"])
    page.drag(80, -30)
    st = page.state()
    assert st["drawn"]["yaw"] == pytest.approx(0.8, abs=0.02)
    assert st["drawn"]["pitch"] == pytest.approx(-0.3, abs=0.02)
    _, after = compare(page, nets["ggx-blue-gloss"])
    inside = np.any(before != 0, axis=-1)
    assert psnr(before, after, inside) < 30  # the highlight moved (a match is above 45 dB)
    page.point_light()
    assert page.state()["drawn"]["mode"] == "point"
    compare(page, nets["ggx-blue-gloss"], point_lights())
    page.point_light(False)
    page.js("live.yaw = 0; live.pitch = 0")


def test_difference_and_split_views(page, nets):
    page.select("lambert-white")
    page.compare("ggx-red-corrected", view=3)
    st = page.state()
    assert st["drawn"]["view"] == 3 and st["drawn"]["b"] == "ggx-red-corrected"
    assert st["drawn"]["lights"] == "environment"  # a difference is not added up in batches
    img = page.linear()
    a = render_live(nets["lambert-white"], lights(st), st["rotation"], img.shape[0])
    b = render_live(nets["ggx-red-corrected"], lights(st), st["rotation"], img.shape[0])
    inside = img[..., 3] > 0
    assert psnr(np.abs(a - b), img[..., :3].astype(np.float64), inside) >= MIN_DB
    page.compare("ggx-red-corrected", view=2)
    st = page.state()
    assert st["drawn"]["lights"] == "fine"
    img = page.linear()
    a = render_live(nets["lambert-white"], lights(st), st["rotation"], img.shape[0])
    b = render_live(nets["ggx-red-corrected"], lights(st), st["rotation"], img.shape[0])
    half = img.shape[1] // 2
    split = np.concatenate([a[:, :half], b[:, half:]], axis=1)
    assert psnr(split, img[..., :3].astype(np.float64), inside) >= MIN_DB
    page.compare(None)


def test_exposure_changes_the_picture_not_the_radiance(page):
    page.select("ggx-blue-gloss")
    lin, shot = page.linear(), page.live_png()
    settled = page.state()["settled"]
    page.set_range("exposure", 2)
    assert page.live_png() != shot
    assert page.state()["settled"] == settled  # only the tone map ran again
    np.testing.assert_array_equal(page.linear(), lin)
    page.set_range("exposure", 0)


@pytest.mark.parametrize("log", [False, True])
def test_polar_plot_values_are_the_grids(page, archive, nets, log):
    """A latent's plot reads its decoded grid (what the sphere renders), a mainNet entry's its network."""
    page.select("ggx-red-corrected")
    page.compare("ggx-red-mainnet")
    plot = page.polar(30, log=log)
    assert plot["theta_i_deg"] == 30 and plot["log"] == log
    assert [s["name"] for s in plot["series"]] == ["ggx-red-corrected", "ggx-red-mainnet"]
    wi, wo = incidence_plane(30, plot["theta_o_deg"])
    for s in plot["series"]:
        want = nets[s["name"]].fr(wi, wo)
        got = np.array(s["fr"])
        np.testing.assert_allclose(got, want, rtol=2e-4, atol=1e-6 * want.max())
        assert want.max() > 0
        assert got[np.array(plot["theta_o_deg"]) == 30].max() > got[np.array(plot["theta_o_deg"]) == -30].max()
    # the grid, not the decoder: they differ by more than the tolerance between the grid's nodes
    dec = entry_decoder(next(e for e in archive.entries if e.name == "ggx-red-corrected"), archive).fr(wi, wo)
    assert np.max(np.abs(np.array(plot["series"][0]["fr"]) - dec)) > 1e-2 * dec.max()
    page.compare(None)


def test_slice_values_are_the_grids(page, archive, nets):
    """The slice of an analytic latent and of the RGL latent (mean-cos form) against their grids."""
    rgl = rgl_latent(archive)
    page.select("ggx-blue-gloss")
    page.compare(rgl)
    sl = page.slice(45)
    assert sl["phi_d_deg"] == 45 and sl["n"] == 90
    assert [s["name"] for s in sl["series"]] == ["ggx-blue-gloss", rgl]
    th, td, pd = slice_angles(90, 45)
    for s in sl["series"]:
        got = np.array(s["fr"]).reshape(-1, 3)
        want = nets[s["name"]].brdf(th, td, pd)
        np.testing.assert_allclose(got, want, rtol=2e-4, atol=1e-6 * want.max())
        assert want.max() > 0
    page.compare(None)
    assert page.errors == []
