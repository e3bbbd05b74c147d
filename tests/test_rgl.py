"""RGL ``.bsdf`` reader: container robustness, evaluation semantics, real-data cross-checks.

The real files (19 isotropic RGB materials of the RGL database) are read from
``$BRDFZ_SHARED/data/rgl`` or ``<repo>/../shared/data/rgl``; tests that need them skip when absent.
Synthetic files are generated in the tests (nothing is committed).
"""

from __future__ import annotations

import glob
import os
import struct
import time
import tracemalloc

import numpy as np
import pytest

from brdfz.brdf import MERL_SHAPE, merl_geometric_mask, merl_grid_angles
from brdfz.errors import BrdfzError, FormatError, UnsupportedError
from brdfz.formats import load_observations
from brdfz.formats.rgl import RglBsdf, parse_tensor_file, read_rgl
from brdfz.geometry import cos_terms, dirs_to_rusinkiewicz, rusinkiewicz_to_dirs
from helpers import SHARED

RGL_DIR = os.path.join(SHARED, "data", "rgl")
RGL_FILES = sorted(glob.glob(os.path.join(RGL_DIR, "*.bsdf")))
REFERENCE_NPZ = os.path.join(SHARED, "data", "npbrdf", "npbrdf_reference.npz")

needs_rgl = pytest.mark.skipif(
    not RGL_FILES, reason=f"RGL database files not found in {RGL_DIR} (set $BRDFZ_SHARED)"
)

CODES = {np.dtype("u1"): 1, np.dtype("i1"): 2, np.dtype("<u2"): 3, np.dtype("<i2"): 4,
         np.dtype("<u4"): 5, np.dtype("<i4"): 6, np.dtype("<u8"): 7, np.dtype("<i8"): 8,
         np.dtype("<f2"): 9, np.dtype("<f4"): 10, np.dtype("<f8"): 11}


# ---------------------------------------------------------------------------------------------
# Synthetic files
# ---------------------------------------------------------------------------------------------

def tensor_bytes(fields: dict, version=(1, 0), magic=b"tensor_file\0") -> bytes:
    """Write a tensor file; each value is an array (stored after the header, 8-byte aligned)."""
    header = bytearray(magic + struct.pack("<BBI", *version, len(fields)))
    entries = []
    for name, arr in fields.items():
        arr = np.ascontiguousarray(arr)
        arr = arr.astype(arr.dtype.newbyteorder("<"))
        entries.append((name.encode(), arr))
    header_len = len(header) + sum(2 + len(n) + 2 + 1 + 8 + 8 * a.ndim for n, a in entries)
    offset = (header_len + 7) // 8 * 8
    body = bytearray()
    for n, a in entries:
        body += b"\0" * (-len(body) % 8)  # align each field; no padding after the last one
        header += struct.pack("<H", len(n)) + n + struct.pack("<HBQ", a.ndim, CODES[a.dtype], offset + len(body))
        header += struct.pack(f"<{a.ndim}Q", *a.shape)
        body += a.tobytes()
    return bytes(header) + b"\0" * (offset - len(header)) + bytes(body)


def synthetic_fields(n_phi=1, res=8, vres=16, n_theta=4, rgb=(0.2, 0.4, 0.6), ndf=1.0, sigma=0.5,
                     spectral=False):
    """An isotropic RGB file with a uniform VNDF (identity warp) and constant rgb/ndf/sigma."""
    f32 = np.float32
    theta = np.linspace(0, np.pi / 2, n_theta).astype(f32)
    phi = np.linspace(0, np.pi, n_phi).astype(f32) if n_phi > 1 else np.zeros(1, f32)
    lum = np.ones((n_phi, n_theta, res, res), f32)
    fields = {
        "version": np.array([1, 0], "<u4"),
        "description": np.frombuffer(b"synthetic test material", np.uint8),
        "phi_i": phi, "theta_i": theta,
        "sigma": np.full((2, 16), sigma, f32), "ndf": np.full((2, 16), ndf, f32),
        "vndf": np.ones((n_phi, n_theta, vres, vres), f32),
        "luminance": lum,
    }
    if spectral:
        fields["wavelengths"] = np.linspace(400, 700, 5).astype(f32)
        fields["spectra"] = np.ones((n_phi, n_theta, 5, res, res), f32)
    else:
        fields["rgb"] = np.broadcast_to(np.asarray(rgb, f32)[None, None, :, None, None],
                                        (n_phi, n_theta, 3, res, res)).copy()
    fields["jacobian"] = np.ones(1, np.uint8)
    fields["valid"] = np.packbits(np.ones(lum.size, bool))
    return fields


def random_pairs(n, max_deg=70.0, seed=0):
    """Direction pairs uniform in solid angle on the cap theta < max_deg, random azimuths."""
    rng = np.random.default_rng(seed)

    def cap(m):
        z = rng.uniform(np.cos(np.radians(max_deg)), 1.0, m)
        ph = rng.uniform(-np.pi, np.pi, m)
        s = np.sqrt(1 - z * z)
        return np.stack([s * np.cos(ph), s * np.sin(ph), z], axis=1)

    return cap(n), cap(n)


# ---------------------------------------------------------------------------------------------
# Container: well-formed and hostile
# ---------------------------------------------------------------------------------------------

def test_roundtrip_synthetic_container():
    fields = synthetic_fields()
    parsed = parse_tensor_file(tensor_bytes(fields))
    assert list(parsed) == list(fields)
    for k, v in fields.items():
        assert parsed[k].shape == v.shape
        np.testing.assert_array_equal(parsed[k], v)
        assert not parsed[k].flags.writeable


def _raw(n_fields=1, version=(1, 0), magic=b"tensor_file\0"):
    return bytearray(magic + struct.pack("<BBI", *version, n_fields))


def _field_header(name=b"x", ndim=1, code=10, offset=0, shape=(1,)):
    return struct.pack("<H", len(name)) + name + struct.pack("<HBQ", ndim, code, offset) + \
        struct.pack(f"<{len(shape)}Q", *shape)


def _one_field(ndim=1, code=10, offset=None, shape=(4,), pad=64, name=b"x"):
    head = _raw(1)
    fh = _field_header(name, ndim, code, 0, shape)
    off = len(head) + len(fh) if offset is None else offset
    return bytes(head + _field_header(name, ndim, code, off, shape)) + b"\0" * pad


HOSTILE = {
    "empty": b"",
    "truncated magic": b"tensor_fi",
    "bad magic": b"tensor_fail\0" + bytes(6),
    "bad magic long": b"NOT A TENSOR FILE AT ALL" * 4,
    "unknown version": bytes(_raw(0, version=(2, 0))),
    "unknown minor": bytes(_raw(0, version=(1, 7))),
    "field count 2**32-1": bytes(_raw(0xFFFFFFFF)) + bytes(100),
    "field count beyond file": bytes(_raw(1000)) + bytes(100),
    "truncated name length": bytes(_raw(1)) + b"\x05",
    "name length 65535": bytes(_raw(1)) + struct.pack("<H", 0xFFFF) + b"abc" + bytes(20),
    "truncated field header": bytes(_raw(1)) + struct.pack("<H", 1) + b"x" + b"\x01\x00\x0a",
    "ndim 200": bytes(_raw(1)) + _field_header(b"x", 200, 10, 0, ()) + bytes(64),
    "ndim 65535": bytes(_raw(1)) + _field_header(b"x", 0xFFFF, 10, 0, ()) + bytes(64),
    "truncated shape": bytes(_raw(1)) + _field_header(b"x", 3, 10, 0, (2,)),
    "unknown dtype 0": _one_field(code=0),
    "unknown dtype 12": _one_field(code=12),
    "unknown dtype 255": _one_field(code=255),
    "offset past end": _one_field(offset=10_000),
    "offset 2**64-1": _one_field(offset=2 ** 64 - 1),
    "huge shape 2**60": _one_field(shape=(2 ** 60,)),
    "shape 2**64-1": _one_field(shape=(2 ** 64 - 1,)),
    "shape product overflow": _one_field(ndim=4, shape=(2 ** 20, 2 ** 20, 2 ** 20, 2 ** 20)),
    "zero-size with huge dim": _one_field(ndim=2, shape=(0, 2 ** 63)),
    "data past end": _one_field(shape=(17,), pad=64),
    "data overlapping header": _one_field(offset=0, shape=(4,)),
    "bad utf-8 name": _one_field(name=b"\xff\xfe"),
    "empty name": _one_field(name=b""),
    "duplicate field": bytes(_raw(2)) + _field_header(b"a", 1, 1, 60, (1,)) + _field_header(b"a", 1, 1, 61, (1,))
    + bytes(8),
}


@pytest.mark.parametrize("case", sorted(HOSTILE))
def test_hostile_headers_fail_cleanly(case):
    data = HOSTILE[case]
    tracemalloc.start()
    try:
        with pytest.raises(FormatError) as info:
            parse_tensor_file(data, path="evil.bsdf")
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    msg = str(info.value)
    assert msg.startswith("evil.bsdf: ") and len(msg) > len("evil.bsdf: ") + 5
    assert "\n" not in msg
    assert info.value.path == "evil.bsdf"
    assert peak < 2 * 1024 * 1024, f"{case}: parsing peaked at {peak} bytes"
    # the same through the BSDF constructor
    with pytest.raises(FormatError):
        RglBsdf.from_bytes(data, path="evil.bsdf")


def test_specific_messages():
    def msg(case):
        with pytest.raises(FormatError) as info:
            parse_tensor_file(HOSTILE[case], path="f")
        return str(info.value)

    assert "magic" in msg("bad magic")
    assert "version 2.0" in msg("unknown version")
    assert "field count" in msg("field count 2**32-1")
    assert "ndim 200" in msg("ndim 200")
    assert "dtype code 12" in msg("unknown dtype 12")
    assert "past the end" in msg("offset past end")
    assert "larger than the file" in msg("huge shape 2**60")
    assert "past the end" in msg("data past end")
    assert "duplicate field 'a'" in msg("duplicate field")
    assert "truncated" in msg("truncated shape")


def test_every_truncation_of_a_valid_file_fails_cleanly():
    data = tensor_bytes(synthetic_fields(res=4, vres=4, n_theta=2))
    RglBsdf.from_bytes(data)  # the full file is fine
    for n in range(len(data)):
        with pytest.raises(FormatError):
            RglBsdf.from_bytes(data[:n], path="cut.bsdf")


def test_random_header_corruption_never_escapes():
    """Corrupt header bytes at random: only brdfz errors (or a successful parse), nothing else."""
    fields = synthetic_fields(res=4, vres=4, n_theta=2)
    data = tensor_bytes(fields)
    header_len = 18 + sum(2 + len(k) + 11 + 8 * v.ndim for k, v in fields.items())
    rng = np.random.default_rng(1)
    for _ in range(400):
        buf = bytearray(data)
        for pos in rng.integers(12, header_len, size=rng.integers(1, 4)):
            buf[pos] = int(rng.integers(0, 256))
        try:
            RglBsdf.from_bytes(bytes(buf), path="fuzz")
        except BrdfzError as e:
            assert "\n" not in str(e)


def test_non_finite_values_rejected():
    f = synthetic_fields()
    f["rgb"] = f["rgb"].copy()
    f["rgb"][0, 1, 2, 3, 3] = np.nan
    with pytest.raises(FormatError, match="NaN"):
        RglBsdf.from_bytes(tensor_bytes(f), path="nan.bsdf")


@pytest.mark.parametrize("change", ["rgb shape", "vndf shape", "ndf 1-D", "missing vndf", "valid size",
                                    "theta_i decreasing", "int sigma"])
def test_inconsistent_fields_rejected(change):
    f = synthetic_fields()
    if change == "rgb shape":
        f["rgb"] = f["rgb"][:, :, :2]
    elif change == "vndf shape":
        f["vndf"] = f["vndf"][:, :3]
    elif change == "ndf 1-D":
        f["ndf"] = f["ndf"][0]
    elif change == "missing vndf":
        del f["vndf"]
    elif change == "valid size":
        f["valid"] = f["valid"][:-1]
    elif change == "theta_i decreasing":
        f["theta_i"] = f["theta_i"][::-1].copy()
    elif change == "int sigma":
        f["sigma"] = np.ones((2, 16), np.int32)
    with pytest.raises(FormatError):
        RglBsdf.from_bytes(tensor_bytes(f), path="bad.bsdf")


def test_anisotropic_unsupported():
    data = tensor_bytes(synthetic_fields(n_phi=3))
    with pytest.raises(UnsupportedError, match="anisotropic") as info:
        RglBsdf.from_bytes(data, path="aniso.bsdf")
    assert info.value.path == "aniso.bsdf"


def test_spectral_unsupported(tmp_path):
    p = tmp_path / "mat_spec.bsdf"
    p.write_bytes(tensor_bytes(synthetic_fields(spectral=True)))
    with pytest.raises(UnsupportedError, match="spectral") as info:
        read_rgl(str(p))
    assert info.value.path == str(p)


def test_two_phi_entries_is_isotropic():
    b = RglBsdf.from_bytes(tensor_bytes(synthetic_fields(n_phi=2)))
    assert b.isotropic and len(b.observations()) > 0


def test_missing_file_is_format_error(tmp_path):
    with pytest.raises(FormatError, match="cannot read"):
        read_rgl(str(tmp_path / "nope.bsdf"))


# ---------------------------------------------------------------------------------------------
# Evaluation semantics on a synthetic material (identity warp)
# ---------------------------------------------------------------------------------------------

def test_synthetic_eval_formula():
    """Uniform VNDF => the warp is the identity (sample = u_wm), so with rgb and ndf linear in the
    unit-square coordinates, f_r cos(theta_o) = rgb(u_m, v_m) * ndf(u_m) / (4 sigma) exactly:
    checks x = theta (last axis), y = phi relative to phi_i, and the ndf / sigma factor."""
    f = synthetic_fields(sigma=0.5)
    res = f["rgb"].shape[-1]
    x = np.linspace(0, 1, res)[None, :]
    y = np.linspace(0, 1, res)[:, None]
    grid = np.stack([0.1 + 0.5 * x + 0 * y, 0.1 + 0.5 * y + 0 * x, 0.3 + 0 * x * y])
    f["rgb"] = np.broadcast_to(grid, f["rgb"].shape).astype(np.float32)
    f["ndf"] = np.broadcast_to(0.5 + np.linspace(0, 1, 16), (2, 16)).astype(np.float32)
    b = RglBsdf.from_bytes(tensor_bytes(f))
    wi, wo = random_pairs(500, max_deg=85, seed=3)
    wm = (wi + wo) / np.linalg.norm(wi + wo, axis=1, keepdims=True)
    u = np.sqrt(np.arccos(wm[:, 2]) / (np.pi / 2))
    v = np.mod((np.arctan2(wm[:, 1], wm[:, 0]) - np.arctan2(wi[:, 1], wi[:, 0]) + np.pi) / (2 * np.pi), 1.0)
    expect = np.stack([0.1 + 0.5 * u, 0.1 + 0.5 * v, np.full_like(u, 0.3)], 1) * ((0.5 + u) / 2.0)[:, None]
    fc = b.eval_cos(wi, wo)
    np.testing.assert_allclose(fc, expect, rtol=1e-6)
    np.testing.assert_allclose(b.eval_fr(wi, wo), fc / wo[:, 2:3], rtol=1e-12)
    # below the horizon -> 0; shapes are preserved
    down = wo * np.array([1, 1, -1])
    assert np.all(b.eval_fr(wi, down) == 0) and np.all(b.eval_fr(down, wo) == 0)
    assert b.eval_fr(wi[:6].reshape(2, 3, 3), wo[:6].reshape(2, 3, 3)).shape == (2, 3, 3)


def test_warp_invert_is_inverse_of_sample():
    from brdfz.formats.rgl import Marginal2D

    rng = np.random.default_rng(0)
    data = rng.uniform(0.05, 3.0, size=(1, 3, 9, 7))
    theta = np.array([0.0, 0.7, 1.4])
    warp = Marginal2D(data, [np.zeros(1), theta])
    ux, uy = rng.uniform(0.01, 0.99, (2, 2000))
    params = [np.zeros(2000), rng.uniform(0, 1.4, 2000)]
    px, py, pdf = warp.sample(ux, uy, params)
    bx, by, pdf2 = warp.invert(px, py, params)
    np.testing.assert_allclose(bx, ux, atol=1e-9)
    np.testing.assert_allclose(by, uy, atol=1e-9)
    np.testing.assert_allclose(pdf, pdf2, rtol=1e-9)
    # the density integrates to one (midpoint rule on a fine grid, one parameter value)
    gx, gy = np.meshgrid(np.linspace(0, 1, 401)[:-1] + 1 / 800, np.linspace(0, 1, 401)[:-1] + 1 / 800)
    _, _, dens = warp.invert(gx.ravel(), gy.ravel(), [np.zeros(gx.size), np.full(gx.size, 0.7)])
    assert abs(dens.mean() - 1.0) < 1e-3


# ---------------------------------------------------------------------------------------------
# Real files
# ---------------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def materials():
    if not RGL_FILES:
        pytest.skip(f"RGL database files not found in {RGL_DIR} (set $BRDFZ_SHARED)")
    return {os.path.splitext(os.path.basename(p))[0]: read_rgl(p) for p in RGL_FILES}


@needs_rgl
def test_all_files_parse(materials):
    assert len(materials) == 19
    for name, b in materials.items():
        assert b.name == name and b.description
        n_p, n_t, h, w = b.native_shape
        assert n_p == 1 and n_t == b.theta_i.size and h == w and h in (32, 64)
        assert b.rgb.shape == (n_p, n_t, 3, h, w)


@needs_rgl
def test_observations_native_pattern(materials):
    for name, b in materials.items():
        obs = b.observations()
        wi, wo, _, fr, keep = b.native_samples()
        n_native = int(np.prod(b.native_shape))
        assert wi.shape == (n_native, 3)
        above = (wi[:, 2] > 0) & (wo[:, 2] > 0)
        dropped = int(np.count_nonzero(~(above & b.valid_mask.ravel())))
        assert len(obs) == n_native - dropped == np.count_nonzero(keep)
        assert obs.source_format == "rgl" and obs.name == name
        assert np.all(np.isfinite(obs.rgb)) and np.all(obs.rgb >= 0)
        assert np.all(np.isfinite(obs.theta_h)) and np.all(np.isfinite(obs.theta_d))
        ci, co = cos_terms(obs.theta_h, obs.theta_d, obs.phi_d)
        assert np.all(ci > -1e-9) and np.all(co > -1e-9)
        # The (polarity-corrected) mask is the producer's "outgoing direction above the horizon":
        # it agrees with our forward warp almost everywhere (a strong check of the warp itself).
        live = b.theta_i < np.pi / 2 - 1e-3  # the theta_i = 90 deg slice has wi on the horizon
        sl = np.broadcast_to(live[None, :, None, None], b.native_shape).ravel()
        agree = np.mean((wo[sl, 2] > 0) == b.valid_mask.ravel()[sl])
        assert agree > 0.995, f"{name}: mask/horizon agreement {agree:.4f}"
        # the file's own interpolation comes along for fine-tuning; a subset (sparser data) drops it
        assert obs.interpolant is not None and obs.subset(np.arange(10)).interpolant is None
        # f_r at the native samples equals eval_fr there (eval inverts the warp back to the nodes)
        idx = np.flatnonzero(keep)[::7]
        fe = b.eval_fr(wi[idx], wo[idx])
        rel = np.abs(fe - fr[idx]).sum(1) / np.maximum(fr[idx].sum(1), 1e-9)
        assert np.median(rel) < 1e-6 and np.percentile(rel, 95) < 1e-3, name


@needs_rgl
def test_mask_polarity_detected(materials):
    """Six of the 19 files store the complement of the validity mask (bits set where luminance is 0)."""
    inverted = sorted(n for n, b in materials.items() if b.mask_inverted)
    print("inverted valid masks:", inverted)
    for b in materials.values():
        assert np.mean(b.valid_mask == (b.luminance > 0)) > 0.95
    assert 0 < len(inverted) < len(materials)


@needs_rgl
def test_load_observations_dispatch(materials):
    obs = load_observations(RGL_FILES[0])
    assert obs.source_format == "rgl" and len(obs) == len(materials[obs.name].observations())


@needs_rgl
def test_reciprocity(materials):
    """f_r(wi, wo) vs f_r(wo, wi). Not exact, and not expected to be: the data is a measurement
    conditioned on 8 theta_i slices (interpolated linearly in between, warp and values alike), and
    the gonioreflectometer's own data is only approximately reciprocal. Diffuse and glossy materials
    agree to a few percent; sharp specular ones (narrow lobes between sparse theta_i slices) to tens
    of percent."""
    wi, wo = random_pairs(2000, seed=5)
    rows = []
    for name, b in materials.items():
        a = b.eval_fr(wi, wo).sum(1)
        s = b.eval_fr(wo, wi).sum(1)
        d = 2 * np.abs(a - s) / np.maximum(a + s, 0.02)
        rows.append((name, float(np.median(d))))
    print("\nreciprocity: median 2|f(wi,wo) - f(wo,wi)| / (f + f')")
    for name, m in rows:
        print(f"  {name:26s} {m:.3f}")
    med = np.array([m for _, m in rows])
    assert np.all(med < 0.35)
    assert np.median(med) < 0.05


@pytest.mark.slow  # 19 materials through the reference model
@needs_rgl
@pytest.mark.skipif(not os.path.isfile(REFERENCE_NPZ), reason=f"reference model not found at {REFERENCE_NPZ}")
def test_cross_check_with_reference_model(materials):
    """Our f_r vs the released NP model's decoding of the same 19 materials (its EPFL cosine factor
    already undone by ReferenceModel.eval_fr). Relative difference of the RGB sum,
    |F - R| / max(R, 0.01 / sr): values darker than ~0.003 / sr per channel are compared in absolute
    terms, because the reference decoder collapses to exactly 0 there (ReLU output; happens on ~10% of
    the pairs for cc_ibiza_sunset, at theta_h > 45 deg). Near the highlights the two agree to < 1%."""
    from brdfz.corpus.reference import ReferenceModel

    ref = ReferenceModel(REFERENCE_NPZ)
    wi, wo = random_pairs(3000, max_deg=70.0, seed=0)
    th, td, pd = dirs_to_rusinkiewicz(wi, wo)
    rows = []
    for name, b in materials.items():
        f = b.eval_fr(wi, wo)
        r = ref.eval_fr(name, th, td, pd)
        F, R = f.sum(1), r.sum(1)
        rel = np.abs(F - R) / np.maximum(R, 0.01)
        raw = np.abs(F - R) / np.maximum(R, 1e-12)
        rows.append((name, float(np.median(rel)), float(np.median(raw)), float(np.percentile(rel, 90))))
    print("\ncross-check vs reference model (3000 pairs, theta_i, theta_o < 70 deg)")
    print(f"  {'material':26s} {'median':>7s} {'no floor':>9s} {'p90':>7s}")
    for name, m, raw, p90 in rows:
        print(f"  {name:26s} {m:7.3f} {raw:9.3f} {p90:7.3f}")
    bad = [(n, m) for n, m, _, _ in rows if not m < 0.15]
    assert not bad, f"median relative difference >= 15%: {bad}"


@needs_rgl
def test_to_merl_table(materials):
    b = materials["cardboard_rgb"] if "cardboard_rgb" in materials else next(iter(materials.values()))
    t0 = time.perf_counter()
    table = b.to_merl_table()
    dt = time.perf_counter() - t0
    print(f"\nto_merl_table: {dt:.2f} s")
    assert table.stored.shape == MERL_SHAPE + (3,)
    np.testing.assert_array_equal(table.valid, merl_geometric_mask())
    assert np.all(table.rgb[table.valid] >= 0) and np.all(np.isfinite(table.rgb[table.valid]))
    rng = np.random.default_rng(2)
    th, td, pd = merl_grid_angles()
    idx = tuple(rng.integers(0, n, 500) for n in MERL_SHAPE)
    keep = table.valid[idx]
    wi, wo = rusinkiewicz_to_dirs(th[idx][keep], td[idx][keep], pd[idx][keep])
    np.testing.assert_allclose(table.rgb[idx][keep], b.eval_fr(wi, wo), rtol=1e-12, atol=0)
    assert dt < 30
