"""The released NP model converted into a brdfz model folder (brdfz.model.import_npbrdf, `brdfz import-model`).

The ONNX graphs are checked against a plain numpy evaluation of the npz; the shipped folder must be
exactly what the converter writes.
"""

import hashlib
import json
import os

import numpy as np
import pytest

pytest.importorskip("onnx")

from brdfz.model.import_npbrdf import convert  # noqa: E402
from brdfz.runtime.model import PACKAGE_MODELS, NPRuntime  # noqa: E402
from brdfz.runtime.session import make_session  # noqa: E402

SHIPPED = os.path.join(PACKAGE_MODELS, "npbrdf")


def _dense(h, arrays, prefix, n, relu_last=True):
    for i in range(n):
        h = h @ arrays[f"{prefix}.{i}.w"].astype(np.float64) + arrays[f"{prefix}.{i}.b"]
        if i < n - 1 or relu_last:
            h = np.maximum(h, 0)
    return h


@pytest.fixture(scope="module")
def released(reference_npz):
    with np.load(reference_npz) as z:
        return {k: z[k] for k in z.files}


@pytest.fixture(scope="module")
def converted(reference_npz, tmp_path_factory):
    out = str(tmp_path_factory.mktemp("npbrdf"))
    convert(reference_npz, out, force=True)
    return out


def _session(folder, key):
    with open(os.path.join(folder, f"{key}.onnx"), "rb") as f:
        return make_session(f.read(), 1)


@pytest.mark.slow  # the conversion (the fixture)
def test_decoder_graph_matches_numpy_evaluation(released, converted, rng):
    x = rng.random((3000, 4)).astype(np.float32)
    for k in (0, 57, 140):
        z = released["latents"][k, 0].astype(np.float32)
        want = _dense(np.concatenate([x, np.broadcast_to(z, (x.shape[0], 7))], axis=1), released, "dec", 7)
        got = _session(converted, "decoder").run(["y"], {"x": x, "z": z[None]})[0]
        np.testing.assert_allclose(got, want, rtol=1e-5, atol=1e-5 * np.abs(want).max())


@pytest.mark.slow
def test_encoder_and_aggregator_match_numpy_evaluation(released, converted, rng):
    obs = np.concatenate([rng.random((2000, 4)), rng.random((2000, 3)) * 3], axis=1).astype(np.float32)
    h = _dense(obs.astype(np.float64), released, "enc", 3)
    rsum = _session(converted, "encoder").run(["rsum"], {"obs": obs})[0]
    np.testing.assert_allclose(rsum[0], h.sum(0), rtol=1e-5, atol=1e-5 * np.abs(h.sum(0)).max())
    r = (h.mean(0, keepdims=True)).astype(np.float32)
    s = _dense(r.astype(np.float64), released, "agg", 3)
    mu_want = s @ released["agg.mu.w"] + released["agg.mu.b"]
    lv_want = s @ released["agg.logvar.w"] + released["agg.logvar.b"]
    mu, lv = _session(converted, "aggregator").run(["mu", "logvar"], {"r": r})
    np.testing.assert_allclose(mu, mu_want, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(lv, lv_want, rtol=1e-5, atol=1e-5)


@pytest.mark.slow
def test_shipped_folder_is_the_converters_output(converted):
    for key in ("decoder", "encoder", "aggregator"):
        with open(os.path.join(converted, f"{key}.onnx"), "rb") as a, open(os.path.join(SHIPPED, f"{key}.onnx"), "rb") as b:
            assert a.read() == b.read(), key
    # The ONNX bytes are exact: the graphs hold copies of the released float32 weights and
    # constants made by IEEE basic arithmetic, the same on every CPU.
    mine = json.load(open(os.path.join(converted, "model.json")))
    shipped = json.load(open(os.path.join(SHIPPED, "model.json")))
    for k in ("conventions", "config", "decoder_sha256", "traits", "source"):
        assert mine[k] == shipped[k], k
    # Sums and means over thousands of float64 values (numpy's and BLAS's SIMD paths differ between
    # CPUs in the last bits): the same numbers to 1e-12, counts exact.
    for k in ("full_grid", "latent_stats"):
        assert _close_tree(mine[k], shipped[k]), k


def _close_tree(a, b) -> bool:
    if isinstance(a, dict):
        return isinstance(b, dict) and a.keys() == b.keys() and all(_close_tree(a[k], b[k]) for k in a)
    if isinstance(a, list):
        return isinstance(b, list) and len(a) == len(b) and all(_close_tree(x, y) for x, y in zip(a, b))
    if isinstance(a, float) and isinstance(b, float):
        return abs(a - b) <= 1e-12 * max(abs(a), abs(b), 1.0)
    return a == b
    assert os.path.isfile(os.path.join(converted, "LICENSE-NPs-BRDF.txt"))


def test_manifest_declares_the_released_conventions_and_traits(released):
    rt = NPRuntime(SHIPPED)
    c = rt.conventions
    assert c.encoder_input == "full-grid" and c.rgl_input == "mean-cos"
    assert (c.log1p_times, c.y_scale) == (4, 0.15)
    th, td, pd = np.array([0.3]), np.array([0.7]), np.array([1.1])
    want = [0.5 * np.cos(2 * 1.1) + 0.5, 0.5 * np.sin(2 * 1.1) + 0.5, 0.3 / (np.pi / 2), 0.7 / (np.pi / 2)]
    np.testing.assert_allclose(rt.features(th, td, pd)[0], want, rtol=1e-6)
    assert list(rt.traits) == [str(n) for n in released["trait_names"]]
    np.testing.assert_allclose(rt.traits["glossy"], released["traits"][list(released["trait_names"]).index("glossy")])
    assert rt.sha256 == hashlib.sha256(open(os.path.join(SHIPPED, "decoder.onnx"), "rb").read()).digest()


def test_shipped_folder_needs_no_shared_data():
    with open(os.path.join(SHIPPED, "model.json")) as f:
        manifest = json.load(f)
    assert "../shared" not in json.dumps(manifest)
    for name in manifest["files"].values():
        assert os.path.isfile(os.path.join(SHIPPED, name))
    assert os.path.isfile(os.path.join(SHIPPED, "LICENSE-NPs-BRDF.txt"))
    assert os.path.isfile(os.path.join(SHIPPED, "MODEL_CARD.md"))


@pytest.mark.slow
def test_full_grid_encoding_matches_the_numpy_reference(reference_npz, monkeypatch):
    """With every valid entry fed, the estimate of the full-grid mean is the released encoder's exact input."""
    import brdfz.runtime.model as M
    from brdfz.brdf import MerlTable
    from brdfz.corpus.reference import ReferenceModel

    ref = ReferenceModel(reference_npz)
    table = MerlTable.from_function(lambda a, b, c: 0.05 + 2.0 * np.exp(-(a / 0.1) ** 2)[:, None] * [1, 0.8, 0.6])
    want = ref.encode_full_table(table)
    monkeypatch.setattr(M, "FULL_GRID_ENCODER_POINTS", 1 << 21)
    mu, _ = NPRuntime(SHIPPED).encode(table.to_observations())
    np.testing.assert_allclose(mu, want, atol=2e-4)


def test_converter_rejects_bad_inputs_and_keeps_folders(tmp_path, reference_npz):
    from brdfz.errors import BrdfzError

    bad = tmp_path / "bad.npz"
    np.savez(bad, foo=np.zeros(3))
    with pytest.raises(BrdfzError, match="missing arrays"):
        convert(str(bad), str(tmp_path / "out"))
    nan = tmp_path / "nan.npz"
    with np.load(reference_npz) as z:
        arrays = {k: z[k] for k in z.files}
    arrays["dec.3.w"] = arrays["dec.3.w"].copy()
    arrays["dec.3.w"][0, 0] = np.nan
    np.savez(nan, **arrays)
    with pytest.raises(BrdfzError, match="NaN"):
        convert(str(nan), str(tmp_path / "out"))
    (tmp_path / "exists").mkdir()
    (tmp_path / "exists" / "model.json").write_text("{}")
    with pytest.raises(BrdfzError, match="-f"):
        convert(reference_npz, str(tmp_path / "exists"))
    assert (tmp_path / "exists" / "model.json").read_text() == "{}"


@pytest.mark.slow  # three processes, one conversion
def test_import_model_cli(tmp_path, reference_npz):
    import subprocess
    import sys

    out = tmp_path / "m"
    r = subprocess.run([sys.executable, "-m", "brdfz.cli.main", "import-model", reference_npz, "-o", str(out)],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "21 traits" in r.stderr and (out / "decoder.onnx").is_file()
    r = subprocess.run([sys.executable, "-m", "brdfz.cli.main", "import-model", reference_npz, "-o", str(out)],
                       capture_output=True, text=True)
    assert r.returncode == 1 and r.stderr.count("\n") == 1 and "use -f" in r.stderr
    r = subprocess.run([sys.executable, "-m", "brdfz.cli.main", "import-model", str(tmp_path / "nope.npz"), "-o",
                        str(tmp_path / "x")], capture_output=True, text=True)
    assert r.returncode == 1 and "nope.npz" in r.stderr and "Traceback" not in r.stderr
