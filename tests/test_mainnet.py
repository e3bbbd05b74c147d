"""mainNets without torch: numpy backprop, fine-tuning, quantization, ONNX Runtime decode."""

import os

import numpy as np
import pytest

from brdfz.archive import MainnetEntry, entry_size
from brdfz.archive.weights import encode_weights
from brdfz.corpus.analytic import ANALYTIC_MATERIALS
from brdfz.geometry import cos_terms
from brdfz.mainnet import (
    DEFAULT_WIDTHS, flatten_layers, init_layers, mainnet_eval, mainnet_features as angle_features, map_values,
    param_count, unflatten_params,
)
from brdfz.runtime import mainnet as M
from brdfz.runtime.mainnet import decode as MD, encode as ME
from brdfz.brdf import merl_geometric_mask
from brdfz.runtime.grid import merl_grid_features
from brdfz.runtime.table import table_from_mapped


def analytic_points(name: str, n: int, seed: int = 0):
    """(x, y) of an analytic material at n random MERL bin centres above the horizon."""
    x = merl_grid_features()
    idx = np.random.default_rng(seed).choice(x.shape[0], n, replace=False)
    xs = x[idx]
    th, td = xs[:, 0].astype(np.float64) ** 2 * (np.pi / 2), xs[:, 1].astype(np.float64) * (np.pi / 2)
    pd = np.mod(np.arctan2(xs[:, 2], xs[:, 3]) / 2, np.pi)
    return xs, map_values(ANALYTIC_MATERIALS[name](th, td, pd))


def random_layers(widths, seed, dtype=np.float32):
    rng = np.random.default_rng(seed)
    return [(rng.normal(0, np.sqrt(2 / a), (a, b)).astype(dtype), rng.normal(0.1, 0.1, b).astype(dtype))
            for a, b in zip(widths[:-1], widths[1:])]


def test_default_widths_are_the_papers():
    assert DEFAULT_WIDTHS == (4, 16, 32, 32, 16, 3)
    assert param_count(DEFAULT_WIDTHS) == 2259


def test_flat_order_is_the_storage_order():
    layers = random_layers(DEFAULT_WIDTHS, 0)
    flat = flatten_layers(layers)
    assert np.array_equal(flat, np.frombuffer(encode_weights(layers, "float32"), "<f4"))
    back = unflatten_params(flat[None], DEFAULT_WIDTHS)
    assert all(np.array_equal(W, W2) and np.array_equal(b, b2) for (W, b), (W2, b2) in zip(layers, back))
    with pytest.raises(Exception, match="parameters"):
        unflatten_params(flat[:-1], DEFAULT_WIDTHS)


def test_gradient_matches_finite_differences(rng):
    widths = (4, 5, 6, 3)
    layers = random_layers(widths, 1, np.float64)
    x = rng.random((40, 4))
    y = rng.random((40, 3))
    w = rng.random(40) + 0.1
    loss, grads = M.loss_and_grads(layers, x, y, w)
    eps = 1e-6
    for li, (W, b) in enumerate(layers):
        for t, g in ((W, grads[li][0]), (b, grads[li][1])):
            num = np.zeros_like(t)
            for i in np.ndindex(t.shape):
                old = t[i]
                t[i] = old + eps
                lp = M.loss_and_grads(layers, x, y, w)[0]
                t[i] = old - eps
                lm = M.loss_and_grads(layers, x, y, w)[0]
                t[i] = old
                num[i] = (lp - lm) / (2 * eps)
            np.testing.assert_allclose(g, num, rtol=1e-5, atol=1e-9)
    pred = mainnet_eval(layers, x)
    assert loss == pytest.approx(np.sum(w[:, None] * (pred - y) ** 2) / (3 * w.sum()))


def test_gradient_matches_torch(rng):
    torch = pytest.importorskip("torch")
    layers = random_layers(DEFAULT_WIDTHS, 2)
    x = rng.random((500, 4)).astype(np.float32)
    y = rng.random((500, 3)).astype(np.float32) * 3
    w = (rng.random(500) + 0.5).astype(np.float32)
    loss, grads = M.loss_and_grads(layers, x, y, w)
    ts = [torch.tensor(t, requires_grad=True) for W, b in layers for t in (W, b)]
    h = torch.from_numpy(x)
    for i in range(len(layers)):
        h = torch.relu(h @ ts[2 * i] + ts[2 * i + 1])
    wt = torch.from_numpy(w)
    tl = (wt[:, None] * (h - torch.from_numpy(y)) ** 2).sum() / (3 * wt.sum())
    tl.backward()
    assert loss == pytest.approx(float(tl.detach()), rel=1e-5)
    for (gW, gb), tW, tb in zip(grads, ts[0::2], ts[1::2]):
        np.testing.assert_allclose(gW, tW.grad.numpy(), rtol=1e-4, atol=1e-6)
        np.testing.assert_allclose(gb, tb.grad.numpy(), rtol=1e-4, atol=1e-6)


def test_finetune_reduces_the_error_numpy():
    x, y = analytic_points("ggx-red-plastic", 6000)
    start = init_layers(seed=0, y_mean=y.mean(0))
    before = M.mapped_rmse(start, x, y)
    tuned, hist = M.finetune_layers(start, x, y, 80, batch=2048, backend="numpy")
    assert len(hist) == 80 and hist[-1] < 0.5 * hist[0]
    assert M.mapped_rmse(tuned, x, y) < 0.5 * before
    again, _ = M.finetune_layers(start, x, y, 80, batch=2048, backend="numpy")
    assert flatten_layers(again).tobytes() == flatten_layers(tuned).tobytes()  # deterministic


def test_backends_agree():
    pytest.importorskip("torch")
    x, y = analytic_points("beckmann-gray-rough", 3000, seed=1)
    start = init_layers(seed=3, y_mean=y.mean(0))
    a, ha = M.finetune_layers(start, x, y, 25, batch=1024, backend="numpy", qat_dtype="float16")
    b, hb = M.finetune_layers(start, x, y, 25, batch=1024, backend="torch", qat_dtype="float16")
    np.testing.assert_allclose(ha, hb, rtol=2e-3)
    np.testing.assert_allclose(flatten_layers(a), flatten_layers(b), atol=2e-3)


@pytest.mark.parametrize("dtype", ["float16", "int8"])
def test_quantization_is_what_the_archive_stores(dtype):
    layers = random_layers(DEFAULT_WIDTHS, 4)
    q = M.quantize_layers(layers, dtype)
    entry = MainnetEntry("q", q, dtype)
    for (W, b), (W2, b2) in zip(q, entry.stored_layers()):
        assert np.array_equal(W, W2) and np.array_equal(b, b2)
    assert entry_size(entry) <= {"float16": 4500, "int8": 2400}[dtype]


def test_onnx_equals_numpy():
    x = merl_grid_features()[::7]
    for widths in [(4, 3), (4, 16, 32, 32, 16, 3), (4,) + (8,) * 7 + (3,)]:
        layers = random_layers(widths, len(widths))
        a = M.mainnet_eval_onnx(layers, x)
        b = mainnet_eval(layers, x)
        np.testing.assert_allclose(a, b, rtol=1e-5, atol=1e-6 * float(np.abs(b).max()))


def test_decode_table_equals_numpy_evaluation():
    layers = random_layers(DEFAULT_WIDTHS, 5)
    table = M.decode_mainnet_table(layers, name="t")
    ref = table_from_mapped(mainnet_eval(layers, merl_grid_features()))
    assert table.name == "t"
    assert np.array_equal(table.valid, ref.valid)
    v = ref.valid
    np.testing.assert_allclose(table.stored[v], ref.stored[v], rtol=1e-5)
    one = M.decode_mainnet_table(layers, threads=1)  # the thread count does not change the result
    assert np.array_equal(one.stored, table.stored)


def test_decode_table_marks_float32_overflow_missing():
    """y grows with theta_d up to 12: f_r overflows float32 above y ~ 6.63 (spec section 10)."""
    layers = [(np.array([[0, 0, 0], [12, 12, 12], [0, 0, 0], [0, 0, 0]], np.float32), np.zeros(3, np.float32))]
    table = M.decode_mainnet_table(layers)
    y = mainnet_eval(layers, merl_grid_features())[:, 0]
    stored = table.stored[merl_geometric_mask()]
    assert np.all(stored[y > 6.7] == -1.0) and np.count_nonzero(y > 6.7) > 1000
    ok = y < 5.5  # f_r up to 2.7e5 /sr: float32 mapping within 1.1e-5 relative of float64
    with np.errstate(over="ignore"):
        ref = table_from_mapped(mainnet_eval(layers, merl_grid_features())).stored[merl_geometric_mask()]
    assert np.all(stored[ok] > 0)
    np.testing.assert_allclose(stored[ok], ref[ok], rtol=2e-5)


def test_float32_mapping_matches_table_from_mapped(rng):
    y = (rng.random((merl_grid_features().shape[0], 3)) * 5.5).astype(np.float32)
    y[:10] = -1.0
    y[10] = 40.0  # overflows to inf: the entry becomes missing, as in table_from_mapped
    a = MD._stored_from_mapped32(y.copy())
    with np.errstate(over="ignore"):
        b = table_from_mapped(y).stored[merl_geometric_mask()]
    assert np.array_equal(a[:11], b[:11])  # exact zeros, and the missing row
    np.testing.assert_allclose(a, b, rtol=2e-5)


def test_uniform_features_are_above_the_horizon(rng):
    x = M.uniform_features(rng, 1000)
    assert x.shape == (1000, 4)
    th, td = x[:, 0].astype(np.float64) ** 2 * np.pi / 2, x[:, 1].astype(np.float64) * np.pi / 2
    pd = np.arctan2(x[:, 2], x[:, 3]) / 2
    ci, co = cos_terms(th, td, pd)
    assert np.all(ci > -1e-6) and np.all(co > -1e-6)


def test_shipped_graphs_are_generated(tmp_path):
    pytest.importorskip("onnx")
    from brdfz.models.mainnet_graphs import MAX_SHIPPED_LAYERS, generate, graph_path

    for p in generate(str(tmp_path)):
        n = int(os.path.basename(p)[len("mainnet_"):-len(".onnx")])
        with open(p, "rb") as f, open(graph_path(n), "rb") as g:
            assert f.read() == g.read(), f"regenerate brdfz/models/mainnet_graphs ({p})"
    assert os.path.isfile(graph_path(MAX_SHIPPED_LAYERS))


class _Settings:
    finetune_steps, mainnet_dtype, seed = 40, "float16", 0


def test_quantized_continuation_keeps_the_best_rendering_checkpoint(monkeypatch):
    """The continuation offers the plain rounding of the float16 fit and every checkpoint, each
    exactly as the archive stores it, and keeps the best rank sum of score and error (deterministically)."""
    from brdfz.runtime.mainnet import quantized as Q

    monkeypatch.setattr(Q, "QAT_STEPS", 40)
    monkeypatch.setattr(Q, "CHECKPOINT_EVERY", 10)
    x, y = analytic_points("ggx-gold", 6000, seed=4)
    start, _ = M.finetune_layers(init_layers(seed=1, y_mean=y.mean(0)), x, y, 150, batch=2048, qat_dtype="float16")
    w = np.ones(x.shape[0], np.float32)
    seen = []
    xe, ye = analytic_points("ggx-gold", 3000, seed=5)  # held out

    def score(layers):  # stands in for the renders: the error on the red channel only
        seen.append(layers)
        return -float(np.sqrt(np.mean((mainnet_eval(layers, xe)[:, 0] - ye[:, 0]) ** 2)))

    error = Q.mapped_error(xe, ye)
    best, index = Q.quantized_continuation(start, x, y, w, "mixed8", 0, score, error)
    assert len(seen) == 1 + 2 * 4  # plain rounding + 4 checkpoints of each of the 2 runs
    for c in seen:
        for (W, b), (W2, b2) in zip(c, M.quantize_layers(c, "mixed8")):
            assert np.array_equal(W, W2) and np.array_equal(b, b2)
    scores, errors = [score(c) for c in seen[:9]], [error(c) for c in seen[:9]]
    assert index == Q.choose(scores, errors) and best is seen[index]
    # training through the rounding beats rounding the float16 fit after the fact
    assert index > 0 and error(best) < 0.9 * error(seen[0])
    again, index2 = Q.quantized_continuation(start, x, y, w, "mixed8", 0, None, error)
    assert index2 == int(np.argmin(errors)) and flatten_layers(again).tobytes() == flatten_layers(seen[index2]).tobytes()


def test_choose_takes_the_best_rank_sum():
    from brdfz.runtime.mainnet.quantized import choose

    # render scores (higher better) and errors (lower better): 2 is best by score but worst by
    # error, 3 best by error and worst by score; 1 is second on both
    assert choose([10.0, 11.0, 12.0, 5.0], [0.22, 0.21, 0.40, 0.20]) == 1
    assert choose([1.0, 1.0], [0.3, 0.3]) == 0  # ties: the earliest
    assert choose(None, [0.3, 0.1, 0.2]) == 1
    assert choose([float("-inf"), 2.0], [float("inf"), 0.5]) == 1


def test_unusable_hypernet_output_falls_back_to_a_generic_start(monkeypatch):
    x, y = analytic_points("ggx-gold", 4000, seed=2)
    wild = [(W * 1e6, b * 1e6) for W, b in random_layers(DEFAULT_WIDTHS, 6)]  # float16 overflows
    monkeypatch.setattr(ME, "hypernet_layers", lambda runtime, z: wild)
    layers, info = M.mainnet_from_latent(None, np.zeros(7, np.float32), x, y, _Settings())
    assert info["finetune_from_hypernet"] == 0 and "hypernet_mapped_rmse" not in info
    assert np.all(np.isfinite(flatten_layers(layers))) and info["mainnet_mapped_rmse"] < 1.0


def test_decode_pipeline_failure_is_raised_not_swallowed(monkeypatch):
    """An error in the mapping thread of the 2-thread decode reaches the caller (no hang, no table)."""
    calls = []

    def broken(y):
        calls.append(1)
        raise MemoryError("simulated")

    monkeypatch.setattr(MD, "_stored_from_mapped32", broken)
    with pytest.raises(MemoryError, match="simulated"):
        M.decode_mainnet_table(random_layers(DEFAULT_WIDTHS, 5), threads=2)
    assert len(calls) == 1  # the first failure stops the mapping work
