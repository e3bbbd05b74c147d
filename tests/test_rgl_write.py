"""``brdfz decode --format bsdf``: RGL adaptive-parameterization files written from entries
(brdfz/formats/rgl_write.py), read back by brdfz's own reader and by Mitsuba's ``measured`` plugin.

Tolerances (what the construction guarantees, and what the interpolation costs):

* at the file's own sample nodes (each slice's h x w grid pushed through its VNDF warp) the reader
  returns exactly the evaluated f_r: the stored value is f_r cos(theta_o) 4 sigma / D at that half
  vector and the reader multiplies D / (4 sigma) back with the same float32 tables, so only float32
  rounding is left (relative 1e-5; measured 6e-8);
* between nodes the reader interpolates bilinearly in the warped square and linearly over 8
  incident elevations: for the smooth GGX test material (alpha 0.3 plus a diffuse term) the
  relative L1 error of f_r cos(theta_o) over cosine-distributed direction pairs is 0.4% (alpha 0.1:
  0.6%); the test allows 2%;
* the NDF from the retro-reflection slice (power iteration) of a microfacet BRDF whose
  retro-reflection shadowing is G1 (the paper's assumption) is that BRDF's own NDF wherever it is
  above 1e-3 of its peak, away from grazing, within 1.1% (alpha 0.05; 0.2-0.4% for alpha 0.3 and
  0.6: piecewise-linear D and the integration of sigma); the test allows 2%.
"""

import os

import numpy as np
import pytest
from click.testing import CliRunner

from brdfz.archive import Archive, MainnetEntry, write_archive
from brdfz.cli.main import cli
from brdfz.formats.rgl import RglBsdf
from brdfz.formats.rgl_write import (Resolution, _luminance, _sph, derive_ndf, parse_resolution, rgl_bytes,
                                     rgl_fields)
from brdfz.formats.tensor_file import parse_tensor_file, tensor_file_bytes

from conftest import need_shared


def ggx(alpha=0.3, F=(0.9, 0.6, 0.3), kd=(0.05, 0.1, 0.2), retro_g1=False):
    """An isotropic GGX microfacet BRDF plus a Lambertian term (f_r, and its NDF D(cos theta_m)).
    ``retro_g1``: shadowing min(G1(wi), G1(wo)), which is G1 at retro-reflection."""
    F, kd = np.asarray(F, float), np.asarray(kd, float)

    def lam(c):
        c = np.clip(c, 1e-9, 1.0)
        return (-1 + np.sqrt(1 + alpha ** 2 * (1 - c * c) / (c * c))) / 2

    def D(c):
        c2 = c * c
        return 1 / (np.pi * alpha ** 2 * c2 * c2 * (1 + (1 - c2) / (c2 * alpha ** 2)) ** 2)

    def fr(wi, wo):
        wi, wo = np.asarray(wi, float).reshape(-1, 3), np.asarray(wo, float).reshape(-1, 3)
        h = wi + wo
        h /= np.maximum(np.linalg.norm(h, axis=1, keepdims=True), 1e-300)
        ci, co = wi[:, 2], wo[:, 2]
        G = (np.minimum(1 / (1 + lam(ci)), 1 / (1 + lam(co))) if retro_g1
             else 1 / (1 + lam(ci) + lam(co)))
        spec = D(h[:, 2]) * G / (4 * np.clip(ci, 1e-9, None) * np.clip(co, 1e-9, None))
        return np.where(((ci > 0) & (co > 0))[:, None], kd / np.pi + F * spec[:, None], 0.0)

    return fr, D


def cosine_dirs(rng, n):
    r, p = np.sqrt(rng.random(n)), 2 * np.pi * rng.random(n)
    x, y = r * np.cos(p), r * np.sin(p)
    return np.stack([x, y, np.sqrt(np.clip(1 - x * x - y * y, 1e-12, None))], 1)


@pytest.fixture(scope="module")
def ggx_file():
    fr, _ = ggx()
    return fr, rgl_bytes(fr, "ggx test material")


def _layers(seed, widths=(4, 16, 32, 16, 3)):
    """A small He-initialised mainNet (4 features in, RGB out)."""
    rng = np.random.default_rng(seed)
    return [(rng.normal(0, np.sqrt(2 / a), (a, b)).astype(np.float32), rng.normal(0.05, 0.05, b).astype(np.float32))
            for a, b in zip(widths[:-1], widths[1:])]


def _mainnet_archive(path, names=("a",)):
    write_archive(Archive([MainnetEntry(n, _layers(i), "float32") for i, n in enumerate(names)]), str(path))
    return str(path)


def _run(*args):
    return CliRunner().invoke(cli, [str(a) for a in args])


# ---------------------------------------------------------------------------------------------
# The container and the fields
# ---------------------------------------------------------------------------------------------

def test_tensor_file_round_trip():
    fields = {"a": np.arange(6, dtype=np.float32).reshape(2, 3), "b": np.array([1], np.uint8),
              "c": np.array([1, 0], np.uint32), "d": np.zeros((1, 2, 3, 1), np.float64)}
    back = parse_tensor_file(tensor_file_bytes(fields))
    assert list(back) == list(fields)
    for k, v in fields.items():
        assert back[k].dtype == v.dtype and np.array_equal(back[k], v)
    with pytest.raises(ValueError):
        tensor_file_bytes({"x": np.array(["no"])})


def test_fields_match_a_database_file(ggx_file):
    """Names, order, dtypes and ranks of a real RGL file (its shapes at the default resolution)."""
    real = parse_tensor_file(open(need_shared("data", "rgl", "chm_light_blue_rgb.bsdf"), "rb").read())
    ours = parse_tensor_file(ggx_file[1])
    assert list(ours) == list(real)
    for k in real:
        assert ours[k].dtype == real[k].dtype, k
        if k != "description":
            assert ours[k].shape == real[k].shape, k
    assert bytes(ours["description"]).decode() == "ggx test material"
    assert ours["theta_i"][0] == 0 and abs(ours["theta_i"][-1] - np.pi / 2) < 1e-6
    sig = ours["sigma"][0]
    assert sig[0] == pytest.approx(1.0, abs=1e-4) and np.all(np.diff(sig) <= 1e-6)  # normalised: sigma(0) = 1
    assert np.array_equal(ours["ndf"][0], ours["ndf"][1])


def test_resolution_option():
    assert parse_resolution(None) == Resolution(8, 128, 128, 32)
    assert parse_resolution("12") == Resolution(theta_i=12)
    assert parse_resolution("12x48") == Resolution(theta_i=12, samples=48)
    assert parse_resolution("4x64x32x16") == Resolution(4, 64, 32, 16)
    for bad in ("1", "8x1", "a", "8x8x8", "8x128x128x100000"):
        with pytest.raises(ValueError):
            parse_resolution(bad)
    fr, _ = ggx()
    f = rgl_fields(fr, "", Resolution(4, 64, 32, 16))
    assert f["ndf"].shape == (2, 64) and f["sigma"].shape == (2, 64)
    assert f["vndf"].shape == (1, 4, 32, 32) and f["rgb"].shape == (1, 4, 3, 16, 16)
    assert f["valid"].size == (4 * 16 * 16 + 7) // 8


# ---------------------------------------------------------------------------------------------
# Read back by brdfz's reader
# ---------------------------------------------------------------------------------------------

def test_nodes_reproduce_the_brdf_exactly(ggx_file):
    fr, data = ggx_file
    w = RglBsdf.from_bytes(data)
    assert not w.mask_inverted
    wi, wo, _, f, keep = w.native_samples()
    per = keep.size // w.theta_i.size
    keep[-per:] = False  # the grazing slice holds the slice before's values (module docstring)
    want = fr(wi[keep], wo[keep])
    big = want.max(axis=1) > 1e-6
    assert np.max(np.abs(f[keep][big] - want[big]) / want[big].max(axis=1, keepdims=True)) < 1e-5


def test_interpolation_error_of_a_smooth_material(ggx_file):
    fr, data = ggx_file
    w = RglBsdf.from_bytes(data)
    rng = np.random.default_rng(0)
    wi, wo = cosine_dirs(rng, 100_000), cosine_dirs(rng, 100_000)
    got, want = w.eval_cos(wi, wo), fr(wi, wo) * wo[:, 2:3]
    assert np.abs(got - want).sum() / np.abs(want).sum() < 0.02


@pytest.mark.parametrize("alpha", [0.05, 0.3, 0.6])
def test_ndf_from_retro_reflection(alpha):
    fr, D = ggx(alpha, kd=(0, 0, 0), retro_g1=True)

    def retro(theta):
        w = _sph(np.minimum(theta, np.pi / 2 - 1e-6), np.zeros_like(theta))
        return _luminance(fr(w, w))

    nd, got, _ = derive_ndf(retro, 128)
    want = D(np.cos(nd.theta))
    sel = (want > 1e-3 * want.max()) & (nd.theta < np.radians(85))
    assert np.max(np.abs(got[sel] / want[sel] - 1)) < 0.02
    assert nd.norm @ got == pytest.approx(1.0)


def test_black_brdf_writes_a_valid_file():
    data = rgl_bytes(lambda wi, wo: np.zeros((len(wi), 3)), "black")
    w = RglBsdf.from_bytes(data)
    assert np.all(w.rgb == 0) and np.all(np.isfinite(w.ndf)) and np.all(w.sigma > 0)


# ---------------------------------------------------------------------------------------------
# CLI
# ---------------------------------------------------------------------------------------------

def test_cli_writes_a_mainnet_entry(tmp_path):
    import brdfz

    arch = _mainnet_archive(tmp_path / "m.brdfz")
    r = _run("decode", arch, "--format", "bsdf")
    assert r.exit_code == 0, r.output
    out = tmp_path / "m.bsdf"
    w = RglBsdf.from_file(str(out))
    entry = brdfz.open(arch)["a"]
    wi, wo, _, f, keep = w.native_samples()
    keep[-(keep.size // w.theta_i.size):] = False
    want = np.maximum(entry.eval(wi[keep], wo[keep]), 0)
    big = want.max(axis=1) > 1e-6 * want.max()
    # a float32 network evaluated at the reader's recomputation of the same directions: 1e-3
    assert np.max(np.abs(f[keep][big] - want[big]) / want[big].max(axis=1, keepdims=True)) < 1e-3
    # refuses to overwrite without -f, and writes nothing half-way
    before = out.read_bytes()
    r = _run("decode", arch, "--format", "bsdf", "--bsdf-resolution", "4x16")
    assert r.exit_code == 1 and "already exists" in str(r.exception)
    assert out.read_bytes() == before
    r = _run("decode", arch, "--format", "bsdf", "--bsdf-resolution", "4x16", "-f")
    assert r.exit_code == 0, r.output
    assert parse_tensor_file(out.read_bytes())["rgb"].shape == (1, 4, 3, 16, 16)
    assert not [p for p in os.listdir(tmp_path) if p.endswith(".tmp")]


def test_cli_all_entries(tmp_path):
    arch = _mainnet_archive(tmp_path / "lib.brdfz", ("a", "b"))
    r = _run("decode", arch, "--all", "-o", tmp_path / "out", "--format", "bsdf", "--bsdf-resolution", "4x16",
             "-j", "1")
    assert r.exit_code == 0, r.output
    assert sorted(os.listdir(tmp_path / "out")) == ["a.bsdf", "b.bsdf"]
    for n in ("a", "b"):
        assert parse_tensor_file((tmp_path / "out" / f"{n}.bsdf").read_bytes())["rgb"].shape == (1, 4, 3, 16, 16)


@pytest.mark.parametrize("args, code, message", [
    (["--format", "nope"], 1, "unknown output format 'nope'"),
    (["--format", "npy", "--spectral"], 2, "are for --format bsdf"),
    (["--format", "binary", "--bsdf-resolution", "8"], 2, "are for --format bsdf"),
    (["--format", "bsdf", "--bsdf-resolution", "8x1"], 2, "Invalid value for --bsdf-resolution"),
    (["--format", "bsdf", "--bsdf-resolution", "eight"], 2, "Invalid value for --bsdf-resolution"),
])
def test_cli_errors(tmp_path, args, code, message):
    arch = _mainnet_archive(tmp_path / "m.brdfz")
    r = _run("decode", arch, *args, "-o", tmp_path / "x.bsdf")
    assert r.exit_code == code and message in (r.output + str(r.exception or "")), r.output
    assert not (tmp_path / "x.bsdf").exists()


def test_cli_missing_entry(tmp_path):
    arch = _mainnet_archive(tmp_path / "m.brdfz")
    r = _run("decode", arch, "-e", "zz", "--format", "bsdf")
    assert r.exit_code == 1 and "entry 'zz' not found" in str(r.exception)
    assert not os.path.exists(os.path.splitext(arch)[0] + ".bsdf")


# ---------------------------------------------------------------------------------------------
# Mitsuba's measured plugin
# ---------------------------------------------------------------------------------------------

@pytest.fixture(autouse=True)
def _keep_variant():
    """Tests here switch Mitsuba's variant; the next module finds the one it had."""
    try:
        import mitsuba as mi
    except ImportError:
        yield
        return
    before = mi.variant()
    yield
    if before and mi.variant() != before:
        mi.set_variant(before)


def _mitsuba(variant):
    pytest.importorskip("mitsuba", reason="needs Mitsuba 3 (pip install 'brdfz[render]')")
    from brdfz.mitsuba.variants import import_mitsuba, llvm_problem

    mi = import_mitsuba()
    if variant.startswith("llvm_") and llvm_problem():
        pytest.skip(f"{variant} unavailable: {llvm_problem()}")
    mi.set_variant(variant)
    return mi


class _Log:
    """Mitsuba's log messages above Info while active."""

    def __init__(self, mi):
        self.mi, self.messages = mi, []
        outer = self

        class Capture(mi.Appender):
            def append(self, level, text):
                if level > mi.LogLevel.Info:
                    outer.messages.append(text)

            def log_progress(self, *args):
                pass

        self.appender = Capture()

    def __enter__(self):
        self.mi.logger().add_appender(self.appender)
        return self

    def __exit__(self, *exc):
        self.mi.logger().remove_appender(self.appender)


def test_mitsuba_loads_and_evaluates_the_rgb_file(ggx_file, tmp_path):
    mi = _mitsuba("scalar_rgb")
    fr, data = ggx_file
    path = tmp_path / "ggx_rgb.bsdf"
    path.write_bytes(data)
    with _Log(mi) as log:
        bsdf = mi.load_dict({"type": "measured", "filename": str(path)})
    assert log.messages == []
    # Mitsuba's evaluation of the file is brdfz's reader's (f_r cos theta_o)
    w = RglBsdf.from_bytes(data)
    rng = np.random.default_rng(3)
    wi, wo = cosine_dirs(rng, 40), cosine_dirs(rng, 40)
    ctx = mi.BSDFContext()
    got = []
    for a, b in zip(wi, wo):
        si = mi.SurfaceInteraction3f()
        si.wi = mi.Vector3f(*a)
        v = bsdf.eval(ctx, si, mi.Vector3f(*b))
        got.append([v[0], v[1], v[2]])
    want = w.eval_cos(wi, wo)
    assert np.allclose(got, want, rtol=2e-3, atol=1e-5 * want.max())


def test_mitsuba_loads_the_spectral_file(tmp_path):
    mi = _mitsuba("scalar_spectral")
    fr, _ = ggx(0.3)
    f = rgl_fields(fr, "ggx spectral", Resolution(4, 64, 64, 16), spectral=True)
    assert "rgb" not in f and f["spectra"].shape == (1, 4, f["wavelengths"].size, 16, 16)
    assert f["wavelengths"][0] == 360 and f["wavelengths"][-1] == 830
    path = tmp_path / "ggx_spec.bsdf"
    path.write_bytes(tensor_file_bytes(f))
    with _Log(mi) as log:
        mi.load_dict({"type": "measured", "filename": str(path)})
    assert log.messages == []
    # the spectra are Mitsuba's own RGB-to-spectrum model (Jakob & Hanika 2019) of the RGB values
    rgb = rgl_fields(fr, "", Resolution(4, 64, 64, 16))["rgb"][0, 1, :, 5, 7].astype(float)
    coeff = mi.srgb_model_fetch(mi.Color3f(*rgb))
    lam = f["wavelengths"][::10].astype(float)
    want = [mi.srgb_model_eval(coeff, mi.Spectrum(float(x)))[0] for x in lam]
    assert np.allclose(f["spectra"][0, 1, ::10, 5, 7], want, rtol=1e-4, atol=1e-6)


def test_mitsuba_refuses_a_variant_mismatch(ggx_file, tmp_path):
    """An _rgb file needs an RGB variant (Mitsuba says so); the point of --spectral."""
    mi = _mitsuba("scalar_spectral")
    path = tmp_path / "ggx_rgb.bsdf"
    path.write_bytes(ggx_file[1])
    with pytest.raises(Exception, match="RGB variant"):
        mi.load_dict({"type": "measured", "filename": str(path)})


@pytest.mark.slow
def test_cli_spectral_latent_entry(tmp_path):
    """A latent entry of the shipped model through the CLI, spectral (decodes its table: slow)."""
    _mitsuba("scalar_spectral")
    import brdfz
    from brdfz.archive import LatentEntry
    from brdfz.runtime.model import shipped_models

    sha = bytes.fromhex(shipped_models()["npbrdf"])
    path = tmp_path / "lat.brdfz"
    brdfz.Archive([LatentEntry("paint", np.full(7, 0.1, np.float32), sha, "npbrdf", {"source_format": "merl"},
                               dtype="float16")]).save(path)
    r = _run("decode", path, "--format", "bsdf", "--spectral")
    assert r.exit_code == 0, r.output
    f = parse_tensor_file((tmp_path / "lat_spec.bsdf").read_bytes())
    assert "spectra" in f and "rgb" not in f and np.all(np.isfinite(f["spectra"]))


@pytest.mark.slow
@pytest.mark.parametrize("theta", [0.3, 1.2])
def test_chi2_of_a_sharp_written_file(tmp_path, theta):
    """Mitsuba's chi-square test of ``measured``'s sample() against its pdf() on the file of a sharp
    GGX material (alpha 0.05): the warps written are ones Mitsuba samples consistently."""
    import math

    mi = _mitsuba("llvm_ad_rgb")
    from brdfz.mitsuba.chi2 import measured_adapter, run_chi2

    fr, _ = ggx(0.05)
    path = tmp_path / "sharp_rgb.bsdf"
    path.write_bytes(rgl_bytes(fr, "sharp"))
    sample, pdf = measured_adapter({"type": "measured", "filename": str(path)}, [math.sin(theta), 0, math.cos(theta)])
    test = run_chi2(sample, pdf, ires=16, ires_fine=128)
    assert test.passed, test.messages
    assert mi.variant() == "llvm_ad_rgb"
