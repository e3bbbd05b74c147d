"""The hyperNet (torch): distillation, ONNX export, mainnet encoding through it, the CLI.

What needs the tiny model trained here runs with --full; the fast tier checks the hyperNet's start,
the latent sampler and the interpolant's points."""

import json
import os
import shutil

import numpy as np
import pytest

torch = pytest.importorskip("torch", reason="hyperNet tests need the [train] extra (torch)")
pytest.importorskip("onnx")

from brdfz.brdf import Observations  # noqa: E402
from brdfz.corpus.analytic import ANALYTIC_MATERIALS  # noqa: E402
from brdfz.errors import BrdfzError, ModelError  # noqa: E402
from brdfz.mainnet import (  # noqa: E402
    DEFAULT_WIDTHS, flatten_layers, mainnet_eval, mainnet_features as angle_features, map_values, unflatten_params,
)
from brdfz.model.data import Material  # noqa: E402
from brdfz.model.np import NPConfig  # noqa: E402
from brdfz.runtime import mainnet as M  # noqa: E402
from brdfz.runtime.grid import merl_grid_features  # noqa: E402
from brdfz.runtime.model import NPRuntime  # noqa: E402

TINY = NPConfig(enc_widths=(32, 32, 16), agg_widths=(16,), dec_widths=(64, 64))
NAMES = ("ggx-red-plastic", "beckmann-gray-rough", "lambert-terracotta")


def observations(name: str, n: int, seed: int = 0) -> Observations:
    """n random MERL bin centres above the horizon of an analytic material (no full table)."""
    from brdfz.brdf import merl_geometric_mask, merl_grid_angles

    m = merl_geometric_mask()
    th, td, pd = (a[m] for a in merl_grid_angles())
    idx = np.sort(np.random.default_rng(seed).choice(th.size, n, replace=False))
    th, td, pd = th[idx], td[idx], pd[idx]
    return Observations(th, td, pd, ANALYTIC_MATERIALS[name](th, td, pd), name=name, source_format="merl")


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    """A tiny NP model trained briefly on 3 analytic materials, exported, with a distilled hyperNet."""
    from brdfz.model.export import export_model
    from brdfz.model.hypernet import distill, export_hypernet
    from brdfz.model.train import TrainConfig, train

    root = tmp_path_factory.mktemp("tiny")
    mats = []
    for k, n in enumerate(NAMES):
        o = observations(n, 20000, seed=k)
        mats.append(Material(n, angle_features(o.theta_h, o.theta_d, o.phi_d), map_values(o.rgb), "merl"))
    cfg = TrainConfig(steps=30, batch_materials=3, n_targets=256, lr=3e-3, warmup=5, log_every=10, val_every=1000,
                      ckpt_every=30, precision="fp32", model=TINY)
    model = train(cfg, None, str(root / "run"), materials=mats, log=lambda s: None)
    bare = str(root / "bare")
    export_model(model, bare, "tiny-test")
    folder = str(root / "model")
    shutil.copytree(bare, folder)
    with torch.no_grad():
        lat = np.stack([model.encode(torch.from_numpy(m.x[:4096])[None], torch.from_numpy(m.y[:4096])[None])[0][0]
                        .numpy() for m in mats])
    hyper, hist = distill(model, lat, steps=40, batch_latents=4, n_points=128, lr=3e-3, warmup=5, log_every=10,
                          precision="fp32", checkpoint=str(root / "hypernet.pt"), log=lambda s: None)
    export_hypernet(hyper, folder, extra={"note": "test"})
    return {"model": model, "hyper": hyper, "history": hist, "latents": lat, "folder": folder, "bare": bare,
            "root": root}


class Settings:
    def __init__(self, steps=30, dtype="float16", seed=0):
        self.finetune_steps, self.mainnet_dtype, self.seed = steps, dtype, seed


def test_initial_hypernet_output_is_a_live_mainnet():
    from brdfz.model.hypernet import HyperNet, mainnet_forward

    h = HyperNet(7)
    p = h(torch.randn(3, 7))
    assert p.shape == (3, 2259)
    y = mainnet_forward(p, torch.rand(3, 100, 4))
    assert y.shape == (3, 100, 3) and float((y > 0).float().mean()) > 0.5
    # batched torch forward == numpy evaluation of the unflattened parameters
    x = torch.rand(1, 50, 4)
    ref = mainnet_eval(unflatten_params(p[:1].detach().numpy()), x[0].numpy())
    np.testing.assert_allclose(mainnet_forward(p[:1], x)[0].detach().numpy(), ref, rtol=1e-5, atol=1e-6)


@pytest.mark.slow  # the tiny model's training
def test_distillation_reduces_the_loss(tiny):
    hist = tiny["history"]
    assert hist[0]["step"] == 0 and hist[-1]["step"] == 40
    assert hist[-1]["val_mse"] < 0.5 * hist[0]["val_mse"]
    ck = torch.load(str(tiny["root"] / "hypernet.pt"), weights_only=False)
    assert ck["step"] == 40 and ck["latents"].shape == (3, 7)


def test_latent_sampler_covers_the_training_distribution():
    from brdfz.model.hypernet import LatentSampler

    lat = np.random.default_rng(0).normal(size=(20, 7)) * [1, 2, 3, 1, 1, 1, 0.1]
    z = LatentSampler(lat).sample(np.random.default_rng(1), 3000)
    assert z.shape == (3000, 7) and z.dtype == np.float32
    np.testing.assert_allclose(z.std(0) / lat.std(0), 1, atol=0.35)


@pytest.mark.slow  # the tiny model's training
def test_export_writes_an_onnx_hypernet_matching_torch(tiny):
    from brdfz.runtime.session import make_session

    folder = tiny["folder"]
    with open(os.path.join(folder, "model.json")) as f:
        man = json.load(f)
    assert man["files"]["hypernet"] == "hypernet.onnx" and man["files"]["decoder"] == "decoder.onnx"
    assert man["mainnet"]["widths"] == [4, 16, 32, 32, 16, 3] and man["mainnet"]["params"] == 2259
    assert man["mainnet"]["note"] == "test" and man["name"] == "tiny-test"
    assert man["mainnet"]["decoder_sha256"] == man["decoder_sha256"]
    sess = make_session(os.path.join(folder, "hypernet.onnx"))
    z = (tiny["latents"] + np.random.default_rng(0).normal(0, 0.3, tiny["latents"].shape)).astype(np.float32)
    for zi in z:
        got = sess.run(["params"], {"z": zi[None]})[0]
        with torch.no_grad():
            want = tiny["hyper"](torch.from_numpy(zi[None])).numpy()
        np.testing.assert_allclose(got, want, rtol=1e-4, atol=1e-4 * float(np.abs(want).max()))


@pytest.mark.slow  # the tiny model's training
def test_mainnet_from_latent_is_deterministic_and_improves(tiny):
    rt = NPRuntime(tiny["folder"])
    o = observations("ggx-red-plastic", 8000, seed=5)
    x, y = angle_features(o.theta_h, o.theta_d, o.phi_d), map_values(o.rgb)
    z, _ = rt.encode_points(x, y)
    a, info = M.mainnet_from_latent(rt, z, x, y, Settings())
    b, _ = M.mainnet_from_latent(rt, z, x, y, Settings())
    c, _ = M.mainnet_from_latent(rt, z, x, y, Settings(seed=1))
    assert flatten_layers(a).tobytes() == flatten_layers(b).tobytes()
    assert flatten_layers(a).tobytes() != flatten_layers(c).tobytes()
    assert info["mainnet_mapped_rmse"] < info["hypernet_mapped_rmse"]
    assert all(isinstance(v, float) and np.isfinite(v) for v in info.values())
    # what is returned is already what the archive stores in that dtype
    assert np.array_equal(flatten_layers(M.quantize_layers(a, "float16")), flatten_layers(a))
    # no fine-tuning: the hyperNet output itself, rounded
    h, info0 = M.mainnet_from_latent(rt, z, x, y, Settings(steps=0))
    assert np.array_equal(flatten_layers(h), flatten_layers(M.quantize_layers(M.hypernet_layers(rt, z), "float16")))
    assert info0["mainnet_mapped_rmse"] == info0["hypernet_mapped_rmse"]


@pytest.mark.slow  # the tiny model's training
def test_model_without_hypernet_is_a_model_error(tiny):
    rt = NPRuntime(tiny["bare"])
    x = merl_grid_features()[:100]
    with pytest.raises(ModelError, match="hyperNet"):
        M.mainnet_from_latent(rt, np.zeros(7, np.float32), x, np.ones((100, 3), np.float32), Settings())


@pytest.mark.slow  # the tiny model's training
def test_hypernet_of_another_decoder_is_refused(tiny, tmp_path):
    folder = str(tmp_path / "m")
    shutil.copytree(tiny["folder"], folder)
    with open(os.path.join(folder, "model.json")) as f:
        man = json.load(f)
    man["mainnet"]["decoder_sha256"] = "0" * 64
    with open(os.path.join(folder, "model.json"), "w") as f:
        json.dump(man, f)
    with pytest.raises(ModelError, match="another decoder"):
        M.hypernet_layers(NPRuntime(folder), np.zeros(7, np.float32))


@pytest.mark.slow  # three fits
def test_encode_and_decode_a_mainnet_entry(tiny):
    from brdfz.archive import MainnetEntry, entry_size
    from brdfz.codec import EncodeSettings, encode_observations
    from brdfz.runtime.entry_table import decode_entry

    rt = NPRuntime(tiny["folder"])
    o = observations("beckmann-gray-rough", 6000, seed=7)
    for dtype, limit in (("float16", 4608), ("int8", 2700), ("mixed8", 2600)):
        res = encode_observations(o, rt, EncodeSettings(mode="mainnet", refine=False, finetune_steps=20,
                                                        mainnet_dtype=dtype))
        e = res.entry
        assert isinstance(e, MainnetEntry) and e.widths == DEFAULT_WIDTHS and e.dtype == dtype
        assert e.metadata["errors"]["mainnet_mapped_rmse"] <= e.metadata["errors"]["hypernet_mapped_rmse"]
        assert entry_size(e) <= limit
    table = decode_entry(e)
    ref = M.decode_mainnet_table(e.stored_layers())
    assert np.array_equal(table.stored, ref.stored)


@pytest.mark.slow  # the tiny model's training
def test_cli_train_hypernet(tiny, tmp_path, monkeypatch):
    import click.testing

    from brdfz.cli.main import cli
    from brdfz.model import hypernet as H

    folder = str(tmp_path / "model")
    shutil.copytree(tiny["bare"], folder)
    inputs = tmp_path / "inputs"
    inputs.mkdir()
    for n in NAMES:  # list_inputs only looks at the names; the latents come from the patch below
        (inputs / f"{n}.binary").write_bytes(b"")
    seen = {}

    def fake_latents(model, files, n_points, seed, log):
        seen["files"] = sorted(os.path.basename(f) for f in files)
        return tiny["latents"], list(NAMES)

    monkeypatch.setattr(H, "training_latents", fake_latents)
    ckpt = str(tiny["root"] / "run" / "checkpoint.pt")
    out = str(tmp_path / "h.pt")
    args = ["train-hypernet", ckpt, str(inputs), "--model-dir", folder, "--steps", "3", "--batch-latents", "2",
            "--points", "32", "--precision", "fp32", "--out", out, "--exclude", "lambert-terracotta"]
    r = click.testing.CliRunner().invoke(cli, args, catch_exceptions=False)
    assert r.exit_code == 0, r.output
    assert seen["files"] == ["beckmann-gray-rough.binary", "ggx-red-plastic.binary"]
    assert NPRuntime(folder).has("hypernet") and os.path.exists(out)
    with pytest.raises(BrdfzError, match="--resume"):  # an existing hyperNet checkpoint is kept
        click.testing.CliRunner().invoke(cli, args, catch_exceptions=False)
    other = ["train-hypernet", ckpt, str(inputs), "--model-dir", _other_model(tmp_path), "--out",
             str(tmp_path / "o.pt")]
    with pytest.raises(BrdfzError, match="not exported from"):  # model folder of another checkpoint
        click.testing.CliRunner().invoke(cli, other, catch_exceptions=False)


def _other_model(tmp_path) -> str:
    from brdfz.model.export import export_model
    from brdfz.model.np import NeuralProcess

    torch.manual_seed(123)
    folder = str(tmp_path / "other")
    export_model(NeuralProcess(TINY), folder, "other")
    return folder


@pytest.mark.slow  # two fits of 300 steps
def test_dense_interpolant_points_cover_what_the_observations_leave_out(tiny):
    """Observations with nothing beyond theta_d = 50 deg (as an RGL pattern is sparse near grazing):
    the source's own continuous BRDF, added as fine-tuning points, fixes the fit there."""
    from brdfz.codec import EncodeSettings, encode_observations

    name = "ggx-red-plastic"
    fn = ANALYTIC_MATERIALS[name]
    o = observations(name, 20000, seed=3)
    o = o.subset(o.theta_d < np.radians(50))
    rt = NPRuntime(tiny["folder"])
    grid = merl_grid_features()
    far = grid[:, 1] > 70 / 90  # theta_d above 70 deg
    th, td = grid[far, 0] ** 2 * np.pi / 2, grid[far, 1] * np.pi / 2
    pd = np.arctan2(grid[far, 2], grid[far, 3]) / 2 % np.pi
    truth = map_values(fn(th, td, pd))
    errs = {}
    for dense in (False, True):
        o.interpolant = fn if dense else None
        e = encode_observations(o, rt, EncodeSettings(mode="mainnet", refine=False, finetune_steps=300)).entry
        errs[dense] = float(np.sqrt(np.mean((mainnet_eval(e.stored_layers(), grid[far]) - truth) ** 2)))
    assert errs[True] < 0.5 * errs[False], errs


def test_interpolant_points_sample_the_function_above_the_horizon():
    from brdfz.geometry import cos_terms

    fn = ANALYTIC_MATERIALS["ggx-red-plastic"]
    x, y = M.interpolant_points(fn, 5000, seed=2)
    assert x.shape == (5000, 4) and y.shape == (5000, 3)
    th, td = x[:, 0].astype(np.float64) ** 2 * np.pi / 2, x[:, 1].astype(np.float64) * np.pi / 2
    pd = np.arctan2(x[:, 2], x[:, 3]).astype(np.float64) / 2 % np.pi
    ci, co = cos_terms(th, td, pd)
    assert np.all(ci > -1e-6) and np.all(co > -1e-6)
    np.testing.assert_allclose(y, map_values(fn(th, td, pd)), rtol=1e-3, atol=1e-3)
    x2, _ = M.interpolant_points(fn, 5000, seed=2)
    assert np.array_equal(x, x2)  # seeded
