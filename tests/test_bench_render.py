"""Rendering protocol of ``brdfz bench``: determinism, PSNR, orientation, EXR/PNG I/O."""

import struct
import zlib

import numpy as np
import pytest

from brdfz.bench.envmap import (SUN_DIR, Envmap, _dir, default_envmap, direction_to_pixel, load_envmap,
                                median_cut_lights, pixel_directions, pixel_solid_angles)
from brdfz.bench.exr import read_exr, write_exr
from brdfz.bench.png import png_bytes, read_png_size
from brdfz.bench.render import (CAMERA_RIGHT, CAMERA_UP, LitSphere, ReferenceScorer, Sphere, lookup_values,
                                mirror_image, psnr, table_rmse)
from brdfz.brdf import MerlTable
from brdfz.errors import BrdfzError, FormatError

RES, LIGHTS = 64, 128


from helpers import cached_analytic_table as _table  # noqa: E402

pytestmark = pytest.mark.usefixtures("memoized_analytic_tables")


@pytest.fixture(scope="module")
def glossy():
    return _table("ggx-red-plastic")


@pytest.fixture(scope="module")
def scene():
    return LitSphere(default_envmap(), RES, LIGHTS)


def test_default_envmap_is_deterministic_with_sun_and_sky():
    a, b = default_envmap(), default_envmap()
    assert a.pixels.shape == (128, 256, 3) and a.pixels.dtype == np.float32
    assert np.array_equal(a.pixels, b.pixels) and a.digest() == b.digest()
    lum = a.pixels @ np.array([0.2126, 0.7152, 0.0722], dtype=np.float32)
    v, u = np.unravel_index(np.argmax(lum), lum.shape)
    sv, su = direction_to_pixel(_dir(*SUN_DIR), 128, 256)
    assert abs(v - sv) <= 1 and abs(u - su) <= 1  # the sun is the sharp maximum
    assert lum.max() > 500 * np.median(lum)  # sharp light...
    assert lum[:64].mean() > lum[64:].mean()  # ...sky above, darker ground below


def test_median_cut_conserves_energy_and_needs_power_of_two():
    env = default_envmap()
    lights = median_cut_lights(env.pixels, 64)
    total = (env.pixels.astype(np.float64) * pixel_solid_angles(128, 256)[..., None]).sum(axis=(0, 1))
    assert np.allclose(lights.irradiance.sum(axis=0), total, rtol=1e-9)
    assert 1 <= len(lights) <= 64
    assert np.allclose(np.linalg.norm(lights.directions, axis=1), 1.0)
    assert np.isclose(pixel_solid_angles(128, 256).sum() * 256, 4 * np.pi)
    with pytest.raises(BrdfzError):
        median_cut_lights(env.pixels, 100)


def test_render_is_deterministic(glossy, scene):
    a = scene.render(glossy)
    b = LitSphere(default_envmap(), RES, LIGHTS).render(glossy)
    assert np.array_equal(a, b)
    assert a.shape == (RES, RES, 3) and np.all(a[~scene.sphere.mask] == 0) and a.max() > 0


def test_psnr_self_is_inf_and_drops_with_noise(glossy, scene):
    ref = scene.render(glossy)
    mask = scene.sphere.mask
    assert psnr(ref, ref, mask) == float("inf")
    assert table_rmse(glossy, glossy) == 0.0
    rng = np.random.default_rng(0)
    noise = rng.standard_normal(glossy.stored.shape)
    values, errors = [], []
    for sigma in (0.01, 0.05, 0.2):
        noisy = MerlTable(np.where(glossy.stored >= 0, np.clip(glossy.stored * (1 + sigma * noise), 0, None),
                                   glossy.stored))
        values.append(psnr(ref, scene.render(noisy), mask))
        errors.append(table_rmse(glossy, noisy))
    assert values[0] > values[1] > values[2] and values[0] > 30
    assert errors[0] < errors[1] < errors[2]


def test_missing_reference_entries_count_as_zero_for_both(glossy, scene):
    flat = lookup_values(glossy)
    assert np.all(np.isfinite(flat)) and np.all(flat >= 0)
    half = glossy.valid.copy()
    half[:, :45] = False
    assert np.all(lookup_values(glossy, half).reshape(90, 90, 180, 3)[:, :45] == 0)


def test_reference_scorer_matches_rendering_both_tables_with_the_reference_mask(glossy, scene):
    """The scorer is the bench's comparison: entries the reference lacks are left out of the candidate too."""
    half = glossy.stored.copy()
    half[:, :45] = -1.0  # the reference lacks these bins
    reference = MerlTable(half)
    other = MerlTable(np.where(glossy.stored >= 0, glossy.stored * 1.1, glossy.stored))
    scorer = ReferenceScorer(reference, [scene, scene])
    got = scorer.psnrs(other, digits=6)
    want = psnr(scene.render(reference), scene.render(lookup_values(other, reference.valid)), scene.sphere.mask)
    assert got == [round(want, 6)] * 2 and 20 < want < 60
    assert scorer.psnrs(reference) == [float("inf")] * 2
    # Scoring the whole candidate instead would count the bins the reference lacks.
    assert psnr(scene.render(reference), scene.render(other), scene.sphere.mask) < want


def _spot_env(az_deg, el_deg, h=64, w=128):
    d = pixel_directions(h, w)
    ang = np.degrees(np.arccos(np.clip(d @ _dir(az_deg, el_deg), -1, 1)))
    img = np.where(ang < 4.0, 100.0, 0.0)[..., None] * np.ones(3)
    return Envmap("spot", img.astype(np.float32))


@pytest.mark.parametrize("az,el", [(200.0, 30.0), (150.0, -20.0)])
def test_orientation_glossy_highlight_and_mirror_agree(glossy, az, el):
    """A small light at (azimuth, elevation) makes the highlight where n = normalize(w_o + w_l)."""
    env = _spot_env(az, el)
    ls = LitSphere(env, RES, 16)
    img = ls.render(glossy).sum(axis=-1)
    wl = _dir(az, el)
    n = Sphere.create(RES).wo + wl
    n /= np.linalg.norm(n)
    col = (n @ CAMERA_RIGHT + 1) / 2 * RES - 0.5
    row = (1 - n @ CAMERA_UP) / 2 * RES - 0.5
    r, c = np.unravel_index(np.argmax(img), img.shape)
    assert abs(r - row) <= 1.5 and abs(c - col) <= 1.5
    m = mirror_image(env, RES).sum(axis=-1)
    ys, xs = np.nonzero(m > 0)
    assert abs(ys.mean() - row) <= 1.5 and abs(xs.mean() - col) <= 1.5
    # azimuth 200 deg lies right of the camera's azimuth (180): highlight right of centre
    assert (c > RES / 2) == (az > 180)
    assert (r < RES / 2) == (el > 0)


def test_mirror_sphere_shows_sky_on_top_and_map_centre_in_the_middle():
    h, w = 64, 128
    img = np.zeros((h, w, 3), np.float32)
    img[: h // 2, :, 0] = 1.0  # sky red
    img[h // 2:, :, 2] = 1.0  # ground blue
    img[:, w // 2 - 2: w // 2 + 2, 1] = 5.0  # a green stripe at azimuth 180 (map centre)
    m = mirror_image(Envmap("t", img), 32)
    assert m[4, 16, 0] > 0 and m[4, 16, 2] == 0
    assert m[27, 16, 2] > 0 and m[27, 16, 0] == 0
    assert m[16, 16, 1] == 5.0 and m[16, 3, 1] == 0


def test_exr_round_trip_keeps_pixels_and_channel_order(tmp_path):
    h, w = 6, 10
    img = np.zeros((h, w, 3), np.float32)
    img[..., 0] = np.arange(w)[None, :]  # R varies along x
    img[..., 1] = np.arange(h)[:, None] * 10.0  # G along y
    img[..., 2] = 1000.0 + np.arange(h * w).reshape(h, w)  # B unique
    view = np.asarray(img[:, ::-1])[:, ::-1]  # a non-contiguous view of the same pixels
    p = tmp_path / "x.exr"
    write_exr(str(p), view)
    back = read_exr(str(p))
    assert back.dtype == np.float32 and np.array_equal(back, img)
    import OpenEXR

    with OpenEXR.File(str(p)) as f:  # the merged default view agrees: R, G, B in that order
        assert np.array_equal(f.channels()["RGB"].pixels, img)
    with pytest.raises(Exception):
        write_exr(str(p), img)  # exists, no force


def test_bad_exr_and_bad_envmap_are_format_errors(tmp_path):
    bad = tmp_path / "bad.exr"
    bad.write_bytes(b"\x76\x2f\x31\x01" + b"\0" * 64)
    with pytest.raises(FormatError):
        read_exr(str(bad))
    with pytest.raises(FormatError):
        read_exr(str(tmp_path / "missing.exr"))
    sq = tmp_path / "square.exr"
    write_exr(str(sq), np.ones((8, 8, 3), np.float32))
    with pytest.raises(FormatError):
        load_envmap(str(sq))
    black = tmp_path / "black.exr"
    write_exr(str(black), np.zeros((8, 16, 3), np.float32))
    with pytest.raises(FormatError):
        load_envmap(str(black))


def test_png_writer_round_trip():
    rgb = (np.arange(4 * 5 * 3) % 256).astype(np.uint8).reshape(4, 5, 3)
    data = png_bytes(rgb)
    assert read_png_size(data) == (5, 4)
    # parse the IDAT chunk back
    pos, idat = 8, b""
    while pos < len(data):
        n, kind = struct.unpack(">I4s", data[pos:pos + 8])
        if kind == b"IDAT":
            idat += data[pos + 8:pos + 8 + n]
        assert zlib.crc32(data[pos + 4:pos + 8 + n]) & 0xFFFFFFFF == struct.unpack(">I", data[pos + 8 + n:pos + 12 + n])[0]
        pos += 12 + n
    raw = np.frombuffer(zlib.decompress(idat), np.uint8).reshape(4, 1 + 15)
    assert np.all(raw[:, 0] == 0) and np.array_equal(raw[:, 1:].reshape(4, 5, 3), rgb)


def test_shared_light_probe_orientation_if_available():
    from brdfz.bench.paths import shared_path

    p = shared_path("data", "envmaps", "grace.exr")
    if p is None:
        pytest.skip("shared light probes not found ($BRDFZ_SHARED or ../shared/data/envmaps)")
    env = load_envmap(p)
    assert env.pixels.shape == (128, 256, 3)
    lum = env.pixels @ np.array([0.2126, 0.7152, 0.0722], dtype=np.float32)
    assert lum[:10].mean() > 0 and np.isfinite(lum).all()
