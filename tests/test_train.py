"""Training: loss goes down, resume is exact, torchrun/DDP matches a single process, ONNX export.

The fast tier trains for a few steps (resume, export); --full adds the longer runs, bf16, the CLI
and torchrun."""

import os
import socket
import subprocess
import sys

import numpy as np
import pytest

torch = pytest.importorskip("torch", reason="training tests need the [train] extra (torch)")

from brdfz.model.data import list_inputs, load_material  # noqa: E402
from brdfz.model.np import NeuralProcess, NPConfig  # noqa: E402
from brdfz.model.train import TrainConfig, load_checkpoint, model_from_checkpoint, train  # noqa: E402
from helpers import analytic_files  # noqa: E402

TINY = NPConfig(enc_widths=(32, 32, 16), agg_widths=(16,), dec_widths=(48, 48))


@pytest.fixture(scope="module")
def corpus_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("corpus")
    analytic_files(d, ["lambert-terracotta", "ggx-red-plastic", "ggx-gold", "beckmann-copper"])
    (d / "notes.txt").write_text("stray files in data folders are ignored")
    return d


@pytest.fixture(scope="module")
def materials(corpus_dir):
    return [load_material(f) for f in list_inputs([str(corpus_dir)])]


def cfg(**kw):
    base = dict(steps=40, batch_materials=4, n_targets=256, lr=3e-3, warmup=5, log_every=10, val_every=20,
                ckpt_every=10, precision="fp32", model=TINY)
    base.update(kw)
    return TrainConfig(**base)


def params(model):
    return torch.cat([p.detach().flatten() for p in model.parameters()])


def test_list_inputs_ignores_stray_files(corpus_dir):
    files = list_inputs([str(corpus_dir)])
    assert len(files) == 4 and all(f.endswith(".binary") for f in files)


@pytest.mark.slow
def test_training_reduces_the_error(materials, tmp_path):
    train(cfg(steps=80), None, str(tmp_path), materials=materials, log=lambda s: None)
    hist = load_checkpoint(str(tmp_path / "checkpoint.pt"))["history"]
    assert hist[-1]["mse"] < 0.7 * hist[0]["mse"]
    assert all(h["points_per_s"] > 0 for h in hist)


@pytest.mark.slow
def test_bf16_autocast_step_runs(materials, tmp_path):
    train(cfg(steps=10, precision="bf16"), None, str(tmp_path), materials=materials, log=lambda s: None)
    assert np.isfinite(load_checkpoint(str(tmp_path / "checkpoint.pt"))["history"][-1]["loss"])


def test_resume_is_exact(materials, tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    train(cfg(steps=20), None, str(a), materials=materials, log=lambda s: None)
    train(cfg(steps=20), None, str(b), materials=materials, log=lambda s: None, stop_at=13)
    assert load_checkpoint(str(b / "checkpoint.pt"))["step"] == 13
    train(cfg(steps=20), None, str(b), materials=materials, resume=True, log=lambda s: None)
    pa = params(model_from_checkpoint(load_checkpoint(str(a / "checkpoint.pt"))))
    pb = params(model_from_checkpoint(load_checkpoint(str(b / "checkpoint.pt"))))
    assert torch.equal(pa, pb)


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.slow
def test_torchrun_two_gloo_processes_match_single_process(corpus_dir, tmp_path):
    args = ["train", str(corpus_dir), "--steps", "12", "--batch", "4", "--targets", "256", "--lr", "3e-3",
            "--precision", "fp32", "--dec-width", "48", "--dec-depth", "2", "--log-every", "4",
            "--ckpt-every", "12", "--seed", "3"]
    env = dict(os.environ, BRDFZ_BACKEND="gloo", OMP_NUM_THREADS="1")
    single = subprocess.run([sys.executable, "-m", "brdfz.cli.main", *args, "-o", str(tmp_path / "one")],
                            env=env, capture_output=True, text=True, timeout=600)
    assert single.returncode == 0, single.stderr
    dist = subprocess.run(
        [sys.executable, "-m", "torch.distributed.run", "--nproc_per_node=2", "--nnodes=1",
         f"--master_port={_free_port()}", "-m", "brdfz.cli.main", *args, "-o", str(tmp_path / "two")],
        env=env, capture_output=True, text=True, timeout=600)
    assert dist.returncode == 0, dist.stderr[-3000:]
    p1 = params(model_from_checkpoint(load_checkpoint(str(tmp_path / "one" / "checkpoint.pt"))))
    p2 = params(model_from_checkpoint(load_checkpoint(str(tmp_path / "two" / "checkpoint.pt"))))
    assert not torch.equal(p1, params(NeuralProcess(NPConfig(dec_widths=(48, 48)))))
    assert torch.allclose(p1, p2, rtol=1e-3, atol=1e-5), float((p1 - p2).abs().max())


def test_onnx_export_matches_torch(materials, tmp_path):
    pytest.importorskip("onnx", reason="export needs the onnx package ([train] extra)")
    from brdfz.model.export import export_model
    from brdfz.runtime.model import NPRuntime

    train(cfg(steps=20), None, str(tmp_path / "run"), materials=materials, log=lambda s: None)
    model = model_from_checkpoint(load_checkpoint(str(tmp_path / "run" / "checkpoint.pt")))
    export_model(model, str(tmp_path / "m"), "tiny-test")
    rt = NPRuntime(str(tmp_path / "m"))
    m = materials[1]
    x, y = m.x[:5000], m.y[:5000]
    with torch.no_grad():
        mu_t, lv_t = model.encode(torch.from_numpy(x)[None], torch.from_numpy(y)[None])
        y_t = model.decode(torch.from_numpy(x)[None], mu_t)[0].numpy()
    mu, lv = rt.encode_points(x, y)
    assert np.allclose(mu, mu_t[0].numpy(), rtol=1e-4, atol=1e-5)
    assert np.allclose(lv, lv_t[0].numpy(), rtol=1e-4, atol=1e-5)
    y_o = rt.decode_mapped(x, mu_t[0].numpy())
    assert np.max(np.abs(y_o - y_t) / np.maximum(np.abs(y_t), 1e-3)) < 1e-4
    assert len(rt.sha256) == 32


def test_model_folder_round_trips_to_the_same_weights(materials, tmp_path):
    pytest.importorskip("onnx", reason="export needs the onnx package ([train] extra)")
    from brdfz.model.export import export_model, model_from_folder

    train(cfg(steps=10), None, str(tmp_path / "run"), materials=materials, log=lambda s: None)
    model = model_from_checkpoint(load_checkpoint(str(tmp_path / "run" / "checkpoint.pt")))
    first = export_model(model, str(tmp_path / "m"), "tiny-test")
    back = model_from_folder(str(tmp_path / "m"))
    assert back.cfg == model.cfg
    assert torch.equal(params(back), params(model))
    again = export_model(back, str(tmp_path / "m2"), "tiny-test")
    assert again["decoder_sha256"] == first["decoder_sha256"]  # same identity, byte for byte


@pytest.mark.slow
def test_cli_init_from_an_exported_model_starts_from_its_weights(corpus_dir, tmp_path):
    pytest.importorskip("onnx", reason="export needs the onnx package ([train] extra)")
    from click.testing import CliRunner

    from brdfz.cli.main import cli
    from brdfz.model.export import export_model, model_from_folder

    model = NeuralProcess(TINY)
    export_model(model, str(tmp_path / "m"), "tiny-init")
    r = CliRunner().invoke(cli, ["train", str(corpus_dir), "-o", str(tmp_path / "run"), "--steps", "1",
                                 "--batch", "4", "--targets", "64", "--lr", "1e-12", "--precision", "fp32",
                                 "--init-from", str(tmp_path / "m"), "--dec-width", "999"])
    assert r.exit_code == 0, r.output
    ck = load_checkpoint(str(tmp_path / "run" / "checkpoint.pt"))
    assert tuple(ck["config"]["model"]["dec_widths"]) == TINY.dec_widths  # the architecture is the init's
    after = model_from_checkpoint(ck)
    # one step at a negligible learning rate: the weights are the init's, not a fresh random draw
    assert torch.allclose(params(after), params(model_from_folder(str(tmp_path / "m"))), atol=1e-6)

    bad = tmp_path / "not-a-model"
    bad.mkdir()
    r = subprocess.run([sys.executable, "-m", "brdfz.cli.main", "train", str(corpus_dir), "-o",
                        str(tmp_path / "run2"), "--steps", "1", "--init-from", str(bad)],
                       capture_output=True, text=True)
    assert r.returncode == 1 and "not-a-model" in r.stderr and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


@pytest.mark.slow
def test_adapting_the_released_model_keeps_its_conventions(corpus_dir, tmp_path):
    """train --init-from the shipped released model, export: same conventions, a working full-grid encoder."""
    pytest.importorskip("onnx", reason="export needs the onnx package ([train] extra)")
    import json

    from click.testing import CliRunner

    from brdfz.cli.main import cli
    from brdfz.runtime.model import PACKAGE_MODELS, NPRuntime

    released = NPRuntime(os.path.join(PACKAGE_MODELS, "npbrdf"))
    one = str(corpus_dir / "ggx-red-plastic.binary")
    r = CliRunner().invoke(cli, ["train", one, "-o", str(tmp_path / "run"), "--steps", "2", "--batch", "1",
                                 "--targets", "256", "--lr", "1e-12", "--precision", "fp32", "--log-every", "1",
                                 "--init-from", released.folder])
    assert r.exit_code == 0, r.output
    ck = load_checkpoint(str(tmp_path / "run" / "checkpoint.pt"))
    assert ck["config"]["conventions"] == released.manifest["conventions"]
    r = CliRunner().invoke(cli, ["export-model", str(tmp_path / "run" / "checkpoint.pt"), "-o", str(tmp_path / "m"),
                                 "--name", "npbrdf-adapted"])
    assert r.exit_code == 0, r.output
    man = json.load(open(tmp_path / "m" / "model.json"))
    assert man["adapted_from"] == "npbrdf-zheng2021" and man["table_decode"] == released.manifest["table_decode"]
    adapted = NPRuntime(str(tmp_path / "m"))
    assert adapted.conventions == released.conventions
    # a negligible learning rate: the recomputed below-horizon sum is the released one
    np.testing.assert_allclose(man["full_grid"]["below_horizon_rsum"],
                               released.manifest["full_grid"]["below_horizon_rsum"], rtol=1e-4, atol=1e-2)
    x = released.grid_features[:2000]
    z = np.full(7, 0.1, np.float32)
    np.testing.assert_allclose(adapted.decode_mapped(x, z), released.decode_mapped(x, z), atol=1e-4)


def test_full_grid_materials_hold_every_grid_entry(corpus_dir):
    from brdfz.conventions import RELEASED_NPBRDF, Conventions

    conv = Conventions.from_manifest({"conventions": RELEASED_NPBRDF})
    m = load_material(str(corpus_dir / "ggx-red-plastic.binary"), conv)
    assert m.x.shape == (1458000, 4) and m.y.shape == (1458000, 3)
    from brdfz.brdf import merl_geometric_mask

    below = ~merl_geometric_mask().ravel()
    assert np.all(m.y[below] == 0) and np.all(m.y[~below].max(axis=1) > 0)
