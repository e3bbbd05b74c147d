"""The brdfz BSDF in Mitsuba 3: agreement with the numpy reference, chi-square, orientation, CLI.

Needs Mitsuba 3 (``pip install 'brdfz[render]'``; CI installs it). The llvm_ad_rgb tests also need
LLVM >= 16 (CI installs Debian's libllvm19); without it they skip with the reason. The fast tier
checks the plugin on a table and a mainnet entry, one chi-square test each way, the orientation
and the CLI's errors; --full adds the latent entry, every material, the scalar variant, previews,
the render cache and the bench with Mitsuba as its renderer.
"""

import os

import numpy as np
import pytest

pytest.importorskip("mitsuba", reason="needs Mitsuba 3 (pip install 'brdfz[render]')")

from helpers import REPO, analytic_files, cli, need_shared, run_main  # noqa: E402

import brdfz.mitsuba as bm  # noqa: E402


@pytest.fixture(autouse=True)
def _render_cache(tmp_path_factory, monkeypatch):
    """Decoded tables of latent entries go to a folder of this test session, not the checkout's cache."""
    monkeypatch.setenv("BRDFZ_CACHE", str(tmp_path_factory.getbasetemp() / "cache"))


def _llvm():
    problem = bm.llvm_problem()
    if problem:
        pytest.skip(f"llvm_ad_rgb unavailable: {problem}")
    bm.set_variant("llvm_ad_rgb")
    import mitsuba as mi

    return mi


_run = cli

# What the plugin reads is an entry, whatever its fit: the library's entries are encoded with few
# settings (a mainnet: the hyperNet's network, no fine-tuning; a latent: the encoder's own).
FAST_MAINNET = ["--no-refine", "--finetune-steps", "0"]
FAST_LATENT = ["--no-refine", "--no-correction"]


@pytest.fixture(scope="module")
def tables(tmp_path_factory):
    d = tmp_path_factory.mktemp("tables")
    names = ("lambert-terracotta", "ggx-red-plastic", "ggx-gold")
    return {name: str(p) for name, p in zip(names, analytic_files(d, names))}


@pytest.fixture(scope="module")
def library(tables, tmp_path_factory):
    """A library with a mainnet and a latent entry, made with the CLI (the real encoder)."""
    d = tmp_path_factory.mktemp("lib")
    parts = []
    for name, mode, fast in (("ggx-red-plastic", "mainnet", FAST_MAINNET), ("lambert-terracotta", "latent", FAST_LATENT)):
        out = d / f"{name}-{mode}.brdfz"
        r = _run("encode", "--mode", mode, *fast, tables[name], "-o", out, catch_exceptions=True)
        assert r.exit_code == 0, r.output
        parts.append(out)
    lib = d / "lib.brdfz"
    r = _run("add", lib, *parts)
    assert r.exit_code == 0, r.output
    return str(lib)


def _directions(n, seed):
    rng = np.random.default_rng(seed)
    v = rng.normal(size=(n, 3))
    v[:, 2] = np.abs(v[:, 2]) + 0.05
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def _plugin_arrays(mi, bsdf, wi, wo, u1, u2):
    import drjit as dr

    n = wi.shape[0]
    si = dr.zeros(mi.SurfaceInteraction3f, n)
    si.wi = mi.Vector3f(wi.T.astype(np.float32))
    ctx = mi.BSDFContext()
    value, pdf = bsdf.eval_pdf(ctx, si, mi.Vector3f(wo.T.astype(np.float32)))
    bs, weight = bsdf.sample(ctx, si, mi.Float(u1.astype(np.float32)), mi.Point2f(u2.T.astype(np.float32)))
    return (np.array(value).T, np.array(pdf), np.array(bsdf.eval(ctx, si, mi.Vector3f(wo.T.astype(np.float32)))).T,
            np.array(bsdf.pdf(ctx, si, mi.Vector3f(wo.T.astype(np.float32)))), np.array(bs.wo).T,
            np.array(bs.pdf), np.array(weight).T)


@pytest.mark.parametrize("source", ["table", "mainnet", pytest.param("latent", marks=pytest.mark.slow)])
def test_llvm_plugin_matches_the_numpy_reference(source, tables, library):
    mi = _llvm()
    from brdfz.mitsuba import plugin

    if source == "table":
        props = {"type": "brdfz", "filename": tables["ggx-gold"]}
    else:
        props = {"type": "brdfz", "filename": library,
                 "entry": "ggx-red-plastic" if source == "mainnet" else "lambert-terracotta"}
    bsdf = mi.load_dict(props)
    brdf, sampler = plugin.load_material(props["filename"], props.get("entry"), "linear", "tabulated")
    n = 4000
    wi, wo = _directions(n, 1), _directions(n, 2)
    rng = np.random.default_rng(3)
    u1, u2 = rng.random(n), rng.random((n, 2))
    value, pdf, value2, pdf2, s_wo, s_pdf, weight = _plugin_arrays(mi, bsdf, wi, wo, u1, u2)
    ref = brdf.eval(wi, wo) * wo[:, 2:3]
    np.testing.assert_allclose(value, ref, rtol=2e-3, atol=1e-6 * ref.max())
    np.testing.assert_allclose(value2, value)  # eval == eval_pdf's value
    np.testing.assert_allclose(pdf2, pdf)  # pdf == eval_pdf's pdf
    close = np.isclose(pdf, sampler.pdf(wi, wo), rtol=2e-3)
    assert close.mean() > 0.995  # the rest: directions on a table cell's edge, rounded across it
    ref_wo, ref_pdf = sampler.sample(wi, u1, u2)
    ok = (ref_pdf > 0) & (s_pdf > 0)
    assert ok.mean() > 0.95
    assert np.percentile(np.abs(s_wo[ok] - ref_wo[ok]).max(axis=1), 99) < 1e-4
    # sample's weight is eval / pdf at the sampled direction
    si_value, si_pdf, *_ = _plugin_arrays(mi, bsdf, wi[ok], s_wo[ok], u1[ok], u2[ok])
    np.testing.assert_allclose(weight[ok], si_value / si_pdf[:, None], rtol=1e-3, atol=1e-6)


@pytest.mark.parametrize("name", [pytest.param("lambert-terracotta", marks=pytest.mark.slow), "ggx-red-plastic",
                                  pytest.param("ggx-gold", marks=pytest.mark.slow)])
def test_chi2_of_the_tabulated_sampler(name, tables):
    """Mitsuba's own chi-square test of sample() against pdf(): diffuse, glossy, metallic, up to 80 deg.

    The test integrates pdf() over each histogram cell by the trapezoid rule; the tabulated density
    has sharp cells near the highlight that its default 4 x 4 points per cell misjudge, the more so
    at grazing incidence (brdfz.mitsuba.chi2): 16 x 16 points at 0.3 and 1.0 rad, and at 1.4 rad
    64 x 64 then 256 x 256 points in the cells where pdf() varies (Mitsuba's chi2 with a finer rule).
    """
    _llvm()
    from brdfz.mitsuba.chi2 import pdf_adapter, run_chi2

    for theta, ires, fine in ((0.3, 16, None), (1.0, 16, None), (1.4, 64, 256)):
        wi = [float(np.sin(theta)), 0.0, float(np.cos(theta))]
        test = run_chi2(*pdf_adapter({"type": "brdfz", "filename": tables[name]}, wi), ires=ires, ires_fine=fine)
        assert test.passed, f"{name} at theta_i = {theta}: {test.messages[-400:]}"


def test_chi2_rejects_a_wrong_pdf(tables):
    """The same test fails when pdf() is off by 10% on one side of the plane of incidence."""
    _llvm()
    import drjit as dr

    from brdfz.mitsuba.chi2 import pdf_adapter, run_chi2

    wi = [float(np.sin(1.0)), 0.0, float(np.cos(1.0))]
    sample, pdf = pdf_adapter({"type": "brdfz", "filename": tables["ggx-red-plastic"]}, wi)
    test = run_chi2(sample, lambda wo, *a: pdf(wo) * dr.select(wo.y > 0, 1.1, 0.9), ires=16)
    assert not test.passed


def test_mirror_sphere_matches_the_benchs_orientation():
    mi = _llvm()  # noqa: F841
    from brdfz.bench.envmap import default_envmap
    from brdfz.bench.render import mirror_image, psnr
    from brdfz.mitsuba.scene import render_scene, sphere_mask, sphere_scene

    env = default_envmap()
    img = render_scene(sphere_scene({"type": "conductor", "material": "none"}, env.pixels, 48, 8))
    ref = mirror_image(env, 48)
    c = (np.arange(48) + 0.5) / 24 - 1
    inner = sphere_mask(48) & (c[None, :] ** 2 + c[:, None] ** 2 < 0.8)
    good = psnr(ref, img, inner)
    assert good > 25
    for flipped in (img[:, ::-1], img[::-1]):
        assert psnr(ref, flipped, inner) < good - 3


@pytest.mark.slow
def test_scalar_variant_agrees_with_llvm(tables):
    from brdfz.mitsuba.scene import render_scene, sphere_mask, sphere_scene
    from brdfz.bench.envmap import default_envmap
    from brdfz.bench.render import psnr

    env = default_envmap()
    props = {"type": "brdfz", "filename": tables["ggx-red-plastic"]}
    bm.set_variant("scalar_rgb")
    scalar = render_scene(sphere_scene(props, env.pixels, 12, 16))
    _llvm()
    llvm = render_scene(sphere_scene(props, env.pixels, 12, 16))
    llvm_other_seed = render_scene(sphere_scene(props, env.pixels, 12, 16, seed=7), seed=7)
    m = sphere_mask(12)
    assert np.all(np.isfinite(scalar)) and scalar[m].mean() > 0
    floor = psnr(llvm, llvm_other_seed, m)  # noise alone
    assert psnr(llvm, scalar, m) > floor - 3


@pytest.mark.slow
def test_render_cli_writes_previews(library, tmp_path):
    _llvm()
    sheet = tmp_path / "sheet.png"
    r = _run("render", library, "--sheet", "-o", sheet, "--resolution", 24, "--spp", 4)
    assert r.exit_code == 0, r.output
    assert sheet.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    from brdfz.bench.png import read_png_size

    assert read_png_size(sheet.read_bytes()) == (2 * 24 + 4, 24)
    assert "ggx-red-plastic: mainnet" in r.output and "lambert-terracotta: table" in r.output
    exr = tmp_path / "one.exr"
    r = _run("render", library, "--entry", "ggx-red-plastic", "-o", exr, "--resolution", 16, "--spp", 4)
    assert r.exit_code == 0, r.output
    from brdfz.bench.exr import read_exr

    img = read_exr(str(exr))
    assert img.shape == (16, 16, 3) and img.max() > 0
    folder = tmp_path / "each"
    r = _run("render", library, "-o", folder, "--resolution", 16, "--spp", 2)
    assert r.exit_code == 0, r.output
    assert sorted(os.listdir(folder)) == ["ggx-red-plastic.png", "lambert-terracotta.png"]


def test_render_cli_errors_are_one_line(library, tmp_path):
    out = tmp_path / "x.png"
    out.write_bytes(b"keep")
    for target, args, needle in ((tmp_path / "y.png", ["--entry", "nope"], "nope"), (out, ["--entry", "ggx-red-plastic"], "already exists")):
        p = run_main("render", library, "-o", target, *args, "--resolution", 8, "--spp", 1)
        assert p.returncode == 1
        lines = p.stderr.strip().splitlines()
        assert len(lines) == 1 and needle in lines[0] and "Traceback" not in p.stderr
    assert out.read_bytes() == b"keep" and not (tmp_path / "y.png").exists()


@pytest.mark.slow
def test_latent_tables_are_cached_by_content(library, tmp_path, monkeypatch):
    import copy

    from brdfz.archive import read_archive
    from brdfz.render import cache
    from brdfz.render.material import brdf_from_entry

    monkeypatch.setenv("BRDFZ_CACHE", str(tmp_path / "c"))
    arc = read_archive(library)
    e = arc["lambert-terracotta"]
    first = brdf_from_entry(e, arc)
    files = os.listdir(tmp_path / "c" / "render")
    assert files == [cache.entry_key(e) + ".npy"]
    again = brdf_from_entry(e, arc)
    np.testing.assert_array_equal(again.padded, first.padded)
    other = copy.copy(e)  # the same entry (decoding options included) with another latent / name
    other.z = np.asarray(e.z) + np.float32(0.25)
    assert cache.entry_key(other) != cache.entry_key(e)
    renamed = copy.copy(e)
    renamed.name = "another-name"
    assert cache.entry_key(renamed) == cache.entry_key(e)
    monkeypatch.setenv("BRDFZ_RENDER_CACHE", "0")
    (tmp_path / "c" / "render" / files[0]).write_bytes(b"not a table")
    assert np.array_equal(brdf_from_entry(e, arc).padded, first.padded)  # decoded again, not read


@pytest.mark.slow
def test_bench_with_mitsuba_as_the_renderer(tmp_path):
    """RGL input: Mitsuba's own measured plugin is the reference; a noise-floor row comes with it."""
    import json

    _llvm()
    rgl = need_shared("data", "rgl", "cardboard_rgb.bsdf")
    out = tmp_path / "bench.json"
    r = _run("bench", rgl, "--renderer", "mitsuba", "--spp", 4, "--resolution", 16, "--methods", "npf",
             "--json", out, "-q")
    assert r.exit_code == 0, r.output
    rep = json.loads(out.read_text())
    assert rep["protocol"]["renderer"].startswith("mitsuba llvm_ad_rgb")
    rows = {row["method"]: row for row in rep["results"]}
    assert set(rows) == {"noise-floor", "reference-table", "npf"}
    floor, npf = rows["noise-floor"]["psnr"]["default"], rows["npf"]["psnr"]["default"]
    assert 5 < floor < 60 and 5 < npf < 60
    assert [s["method"] for s in rep["summary"]] == ["noise-floor", "reference-table", "npf"]
    assert 5 < rows["reference-table"]["psnr"]["default"] < 80


@pytest.mark.slow
def test_bench_with_mitsuba_renders_brdfz_entries_through_the_plugin(tmp_path):
    """A brdfz row is the entry path-traced through the plugin, with its fireflies and energy."""
    import json

    _llvm()
    demo = os.path.join(REPO, "brdfz", "demo", "irid_flake_paint2_rgb.bsdf")
    out = tmp_path / "bench.json"
    r = _run("bench", demo, "--renderer", "mitsuba", "--spp", 4, "--resolution", 16,
             "--methods", "brdfz-latent", "--json", out, "-q")
    assert r.exit_code == 0, r.output
    rep = json.loads(out.read_text())
    assert "path, max_depth 2" in rep["protocol"]["renderer"]
    row = next(row for row in rep["results"] if row["method"] == "brdfz-latent")
    assert 0.2 < row["peak_ratio"]["default"] < 2.0  # no fireflies
    assert row["energy"]["energy_ok"] and row["energy"]["albedo_max"] < 1.0


@pytest.mark.slow
def test_the_firefly_entry_renders_fireflies_on_the_silhouette():
    """The path-traced scene reaches the grazing angles where the regression entry invents energy
    (the guard of brdfz.runtime.plausible rejects it before it is stored)."""
    _llvm()
    from brdfz.bench.envmap import default_envmap
    from brdfz.mitsuba.scene import pathtraced_mask, pathtraced_scene, render_scene

    path = need_shared("data", "regress", "firefly-mainnet.brdfz")
    env = default_envmap().pixels
    img = render_scene(pathtraced_scene({"type": "brdfz", "filename": path}, env, 64, 16, 4), seed=4)
    mask = pathtraced_mask(64)
    plain = render_scene(pathtraced_scene({"type": "diffuse"}, env, 64, 16, 4), seed=4)
    assert img[mask].max() > 1e4 * plain[mask].max()  # 1.6e6 times here; 1e7 at 128x128 and 256 spp
