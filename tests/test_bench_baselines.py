"""Baselines of ``brdfz bench``: NPF (Bagher-style), PCA (Nielsen-style), the paper's model, the registry."""

import numpy as np
import pytest

from brdfz.bench import npf, pca
from brdfz.bench.envmap import default_envmap
from brdfz.bench.methods import (METHODS, BenchContext, Encoded, Method, MethodUnavailable, build_method,
                                 expand_method_names, register_method)
from brdfz.bench.render import LitSphere, psnr, table_rmse
from brdfz.errors import BrdfzError


from helpers import cached_analytic_table as _table  # noqa: E402

pytestmark = pytest.mark.usefixtures("memoized_analytic_tables")


@pytest.fixture(scope="module")
def scene():
    return LitSphere(default_envmap(), 64, 128)


@pytest.fixture(scope="module")
def red_plastic():
    return _table("ggx-red-plastic")


def _psnr(scene, ref, rec):
    return psnr(scene.render(ref), scene.render(rec, ref.valid), scene.sphere.mask)


def test_npf_fits_a_ggx_material_in_3264_bytes(scene, red_plastic):
    m = build_method("npf", BenchContext())
    m.prepare(red_plastic)
    enc = m.encode(red_plastic)
    assert enc.nbytes == 3264 == npf.NBYTES and m.shared_bytes == 0
    assert enc.payload.dtype == np.float32 and enc.payload.shape == (3, 272)
    rec = m.decode(enc)
    value = _psnr(scene, red_plastic, rec)
    assert value > 50.0, value  # measured 62.3 dB (64x64, 128 lights, default envmap)
    assert table_rmse(red_plastic, rec) < 0.02  # measured 0.0093
    rho_d, rho_s, d, f, g = npf.unpack(enc.payload)
    assert np.allclose(rho_d, [0.50, 0.06, 0.05], atol=0.01)  # recovers the Lambert albedo
    assert np.all(d >= 0) and np.all(f >= 0) and np.all(g >= 0) and np.all(g <= 1 + 1e-6)


def test_npf_fit_is_deterministic(red_plastic):
    a = npf.fit_npf(red_plastic, rounds=1, sweeps=2)
    b = npf.fit_npf(red_plastic, rounds=1, sweeps=2)
    assert np.array_equal(a, b)


@pytest.mark.slow
def test_pca_improves_with_k_on_a_held_out_material(scene, red_plastic):
    train = ["lambert-terracotta", "ggx-blue-gloss", "ggx-gold", "beckmann-gray-rough", "ggx-aluminium-brushed"]
    basis = pca.fit_basis([_table(n) for n in train])
    assert basis.training == train and basis.kmax == 10
    comps = basis.components.astype(np.float64)
    assert np.allclose(comps @ comps.T, np.eye(basis.kmax), atol=1e-4)  # orthonormal
    values, errors = [], []
    for k in range(1, 6):
        coeffs = basis.project(red_plastic, k).astype(np.float32)
        assert coeffs.shape == (3, k) and coeffs.nbytes == 12 * k
        rec = basis.reconstruct(coeffs)
        values.append(_psnr(scene, red_plastic, rec))
        errors.append(table_rmse(red_plastic, rec))
    # measured: PSNR 15.1 18.3 30.8 36.1 35.6 dB, RMSE 0.338 0.213 0.154 0.062 0.060
    assert all(b <= a * 1.02 for a, b in zip(errors, errors[1:])), errors
    assert values[-1] > values[0] + 15
    assert sum(b < a - 1.0 for a, b in zip(values, values[1:])) == 0, values


@pytest.mark.slow
def test_pca_method_storage_and_leave_one_out(monkeypatch, tmp_path):
    monkeypatch.setenv("BRDFZ_CACHE", str(tmp_path))
    ctx = BenchContext(pca_k=(1, 3), options={"pca_train": "analytic"})
    assert expand_method_names(["pca"], ctx) == ["pca-k1", "pca-k3"]
    m = build_method("pca-k3", ctx)
    n_entries = pca._geometry()["flat"].size
    assert m.shared_bytes == (3 + 2) * n_entries * 4
    assert "leaving out" in m.notes()[0]
    # the leave-one-out training set never contains the material itself
    key, basis = m.trainer.basis_for("ggx-gold")
    assert "ggx-gold" not in basis.training and len(basis.training) == 7
    assert m.trainer.basis_for("ggx-gold")[1] is basis  # fitted once per run
    path = tmp_path / "basis.npz"
    basis.save(str(path))  # the cache format (used for the reference-split basis)
    again = pca.PcaBasis.load(str(path))
    assert np.array_equal(again.components, basis.components) and again.training == basis.training


def test_registry_expands_skips_and_registers():
    ctx = BenchContext(pca_k=(2,))
    names = expand_method_names(["all"], ctx)
    assert names[:2] == ["npf", "pca-k2"] and "paper-np" not in names and "brdfz-latent" in names
    assert expand_method_names(["npf,pca-k4", "npf"], ctx) == ["npf", "pca-k4"]
    with pytest.raises(BrdfzError):
        expand_method_names(["nope"], ctx)

    def unavailable(ctx):
        raise MethodUnavailable("no weights here")

    register_method("unavailable-test", unavailable, default=False)
    try:
        with pytest.raises(MethodUnavailable):
            build_method("unavailable-test", ctx)
    finally:
        METHODS.pop("unavailable-test")

    class Identity(Method):
        name = "identity-test"

        def encode(self, table):
            return Encoded(table, table.stored.size * 4)

        def decode(self, enc):
            return enc.payload

    register_method("identity-test", Identity, default=False)
    try:
        m = build_method("identity-test", ctx)
        assert isinstance(m, Identity) and "identity-test" not in expand_method_names(["all"], ctx)
    finally:
        METHODS.pop("identity-test")


def test_paper_np_decodes_like_the_released_weights():
    """paper-np runs the shipped conversion; its f_r equals a numpy evaluation of the npz."""
    from brdfz.corpus.reference import ReferenceModel, find_reference

    if find_reference() is None:
        pytest.skip("released NP model not found ($BRDFZ_REFERENCE or ../shared/data/npbrdf)")
    m = build_method("paper-np", BenchContext())
    assert 3.0e6 < m.shared_bytes < 3.4e6  # the decoder, ~3.1 MB
    model = ReferenceModel()
    rng = np.random.default_rng(1)
    th, td, pd = rng.uniform(0, 1.4, 500), rng.uniform(0, 1.4, 500), rng.uniform(0, np.pi, 500)
    for name in ("alum-bronze", "paper_white_rgb"):
        z = model.latent(name)
        got = m.runtime.decode_fr(z, th, td, pd, mean_cos_input=name.endswith("_rgb"))
        want = model.eval_fr(name, th, td, pd)
        assert np.allclose(got, want, rtol=1e-5, atol=1e-7)


def test_paper_np_needs_no_shared_data_and_is_not_in_all():
    ctx = BenchContext(reference_path="/nonexistent.npz")
    assert build_method("paper-np", ctx).runtime.name == "npbrdf-zheng2021"
    assert "paper-np" not in expand_method_names(["all"], ctx)
