"""Latent entries with a residual network (correction kinds 4-7, spec/FORMAT.md section 7.1): the
archive round trip, and every decoding path (``brdfz decode``, the edit space, the render cache)
adding the network's output to the decoder's, with the shipped model and ONNX Runtime."""

import numpy as np
import pytest

from brdfz.archive import Archive, InvalidEntryError, LatentEntry, MainnetEntry
from brdfz.archive.v1 import encode_archive_v1
from brdfz.archive.entries import CORRECTION_RESIDUAL
from brdfz.archive.storage import stored_form
from brdfz.brdf import MERL_SCALE, merl_geometric_mask
from brdfz.mainnet import map_values

Z = np.array([0.3, -0.2, 0.1, 0.05, -0.4, 0.2, 0.0], np.float32)
GAIN_OFFSET = np.array([0.05, -0.1, 0.02, 0.1, -0.2, 0.05], np.float32)


def net(widths=(4, 8, 8, 3), seed=0, dtype="float16"):
    rng = np.random.default_rng(seed)
    layers = [(rng.normal(0, 0.5, (a, b)).astype(np.float32), rng.normal(0, 0.1, b).astype(np.float32))
              for a, b in zip(widths[:-1], widths[1:])]
    return MainnetEntry("r", layers, dtype)


def constant(values):
    """A residual whose output is ``values`` everywhere (zero weights, the last bias)."""
    return MainnetEntry("r", [(np.zeros((4, 2), np.float32), np.zeros(2, np.float32)),
                              (np.zeros((2, 3), np.float32), np.asarray(values, np.float32))], "float32")


def latent(residual=None, correction=None, model_hash=bytes(16), name="m"):
    return LatentEntry(name, Z, model_hash, "", {"errors": {"check_psnr": 44.5}}, dtype="float16",
                       correction=correction, residual=residual)


@pytest.mark.parametrize("dtype", ["float32", "float16", "int8", "mixed", "mixed8"])
@pytest.mark.parametrize("correction", [None, (1, GAIN_OFFSET), (2, np.zeros(0)), (3, GAIN_OFFSET)])
def test_round_trip_is_exact_for_every_kind_and_dtype(dtype, correction):
    e = latent(net(dtype=dtype), correction)
    kind = (0 if correction is None else correction[0]) | CORRECTION_RESIDUAL
    assert e.stored_correction_kind == kind
    data = Archive([e]).to_bytes()
    back = Archive.from_bytes(data).entries[0]
    assert back == e and back.residual.dtype == dtype and back.residual.widths == (4, 8, 8, 3)
    assert Archive([back]).to_bytes() == data  # canonical: read then write gives the same bytes
    for (W, b), (W2, b2) in zip(back.residual.layers, e.residual.stored_layers()):
        assert np.array_equal(W, W2) and np.array_equal(b, b2)


def test_the_residual_is_stored_after_the_correction_values():
    e = latent(net(), (1, GAIN_OFFSET))
    plain = latent(None, (1, GAIN_OFFSET))
    with_res, without = Archive([e]).to_bytes(), Archive([plain]).to_bytes()
    values = np.asarray(GAIN_OFFSET, "<f2").tobytes()
    i, j = with_res.index(values), without.index(values)
    assert with_res[i - 2:i] == bytes([5, 6]) and without[j - 2:j] == bytes([1, 6])  # kind (bit 2), count
    assert with_res[i + 12:i + 15] == bytes([1, 2, 3])  # then the network: Arch 1, Dtype float16, 3 layers
    assert len(with_res) > len(without) + 2 * e.residual.n_params


def test_residuals_are_validated_and_not_in_format_1():
    with pytest.raises(InvalidEntryError, match="residual must be None or a MainnetEntry"):
        latent(residual=[(np.zeros((4, 3)), np.zeros(3))])
    with pytest.raises(InvalidEntryError, match="no correction block or residual network"):
        encode_archive_v1([LatentEntry("m", Z, bytes(32), "np", None, residual=net())])
    # the entry keeps the stored (rounded) weights, under its own name and without metadata
    e = latent(MainnetEntry("other", net().layers, "float16", {"source_format": "x"}))
    assert e.residual.name == "m" and e.residual.metadata == {}


def test_stored_form_keeps_the_residual():
    e = latent(net(), (1, GAIN_OFFSET))
    for mode in ("compact", "full"):
        s = stored_form(e, mode)
        assert s.residual == e.residual and s.correction[0] == 1


@pytest.fixture(scope="module")
def runtime():
    from brdfz.runtime.model import NPRuntime

    return NPRuntime()


@pytest.mark.slow  # two table decodes
def test_decode_adds_the_residual_to_the_decoders_mapped_output(runtime):
    from brdfz.runtime.entry_table import decode_entry

    r = np.array([0.25, -0.5, 0.125], np.float32)
    plain = latent(model_hash=runtime.sha256[:16])
    with_res = latent(constant(r), model_hash=runtime.sha256[:16])
    mask = merl_geometric_mask()
    a = decode_entry(plain, runtime=runtime).stored[mask] * MERL_SCALE
    b = decode_entry(with_res, runtime=runtime).stored[mask] * MERL_SCALE
    ya, yb = map_values(a), map_values(b)
    inside = np.all(ya + r > 0.01, axis=1) & np.all(ya > 0.01, axis=1)
    assert inside.mean() > 0.5
    np.testing.assert_allclose(yb[inside] - ya[inside], np.broadcast_to(r, yb[inside].shape), atol=2e-4)
    # where y + r < 0 the value is 0, not a negative f_r
    assert np.all(b >= 0)


def test_edit_space_and_render_cache_see_the_residual(runtime):
    from brdfz.edit.mix import edit_entry
    from brdfz.edit.space import space_of_runtime
    from brdfz.render.cache import entry_key

    space = space_of_runtime(runtime)
    r = np.array([0.25, 0.0, -0.125], np.float32)
    plain = latent(model_hash=runtime.sha256[:16])
    with_res = latent(constant(r), model_hash=runtime.sha256[:16])
    th, td, pd = np.array([0.1, 0.5, 0.9]), np.array([0.2, 0.4, 0.3]), np.array([0.0, 1.0, 2.0])
    fa, fb = space.entry_brdf(plain)(th, td, pd), space.entry_brdf(with_res)(th, td, pd)
    np.testing.assert_allclose(map_values(fb) - map_values(fa), np.broadcast_to(r, fa.shape), atol=2e-4)
    assert entry_key(plain) != entry_key(with_res) != entry_key(latent(constant(-r), model_hash=runtime.sha256[:16]))
    if space.traits:  # a trait edit moves the latent; the residual corrects the decoder's output as before
        moved = edit_entry(with_res, space, [(sorted(space.traits)[0], 0.25)])
        assert moved.residual == with_res.residual and not np.array_equal(moved.z, with_res.z)


def test_an_rgl_files_samples_fit_targets_its_measured_values(runtime):
    import os

    import brdfz
    from brdfz.mainnet import mainnet_features as angle_features
    from brdfz.formats import load_observations
    from brdfz.runtime.mainnet.residual_fit import sample_targets
    from brdfz.geometry import mean_cos

    obs = load_observations(os.path.join(os.path.dirname(brdfz.__file__), "demo", "aurora_white_rgb.bsdf"))
    ok = np.all(np.isfinite(obs.rgb), axis=1)
    th, td, pd, f = obs.theta_h[ok], obs.theta_d[ok], obs.phi_d[ok], obs.rgb[ok]
    n = int(ok.sum())
    z = np.zeros(runtime.latent_dim, np.float32)
    corr = np.array([0.1, 0.0, -0.1, 0.05, 0.0, 0.0], np.float32)
    x, base, y = sample_targets(obs, runtime, z, corr, True, points=256)
    assert x.shape == (n + 256, 4) and base.shape == y.shape == (n + 256, 3)
    np.testing.assert_allclose(x[:n], angle_features(th, td, pd), atol=1e-7)
    # the target is the sample with the entry's gain divided out and the mean cosine multiplied in,
    # in the decoder's mapping; the base is the decoder's output plus the offset
    want = f * np.exp(-corr[:3].astype(np.float64)) * mean_cos(th, td, pd)[:, None]
    np.testing.assert_allclose(y[:n], runtime.conventions.map_values(want), rtol=1e-5, atol=1e-6)
    dec = runtime.decode_mapped(runtime.features(th, td, pd), z)
    np.testing.assert_allclose(base[:n], dec + corr[3:], rtol=1e-6, atol=1e-6)
    # the interpolation's points are clipped at the largest measured value
    top = runtime.conventions.map_values(np.max(f, axis=0) * np.exp(-corr[:3].astype(np.float64)))
    assert np.all(y[n:] <= top[None] + 1e-5)


@pytest.mark.slow
def test_the_renderers_evaluation_sees_the_residual(runtime, monkeypatch):
    from brdfz.render.material import brdf_from_entry

    monkeypatch.setenv("BRDFZ_RENDER_CACHE", "0")
    r = np.array([0.25, 0.0, -0.125], np.float32)
    plain = latent(model_hash=runtime.sha256[:16])
    with_res = latent(constant(r), model_hash=runtime.sha256[:16])
    rng = np.random.default_rng(1)
    wi, wo = rng.normal(size=(64, 3)), rng.normal(size=(64, 3))
    wi[:, 2], wo[:, 2] = np.abs(wi[:, 2]) + 0.3, np.abs(wo[:, 2]) + 0.3
    wi /= np.linalg.norm(wi, axis=1, keepdims=True)
    wo /= np.linalg.norm(wo, axis=1, keepdims=True)
    for mode, tol in (("direct", 2e-4), ("table", 0.03)):  # the table: trilinear between bin centres
        a = brdf_from_entry(plain, latent=mode, runtime=runtime).eval(wi, wo)
        b = brdf_from_entry(with_res, latent=mode, runtime=runtime).eval(wi, wo)
        shift = map_values(b) - map_values(a)
        ok = np.all(map_values(a) > 0.05, axis=1)
        assert ok.mean() > 0.5
        np.testing.assert_allclose(np.median(shift[ok], axis=0), r, atol=tol)
        if mode == "direct":
            np.testing.assert_allclose(shift[ok], np.broadcast_to(r, shift[ok].shape), atol=tol)
