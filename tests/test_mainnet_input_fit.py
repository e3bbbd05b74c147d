"""The mainNet fit of ``--mode mainnet`` and the mainNet levels (``runtime.mainnet.input_fit``):
its candidates and the choice among them by CHECK renders, on a real analytic table and a real
RGL file, with the shipped model's hyperNet and the numpy fine-tuning.

Few steps keep the tests short: what the candidates gain at full length is measured by the bench
(docs/size-knob.md)."""

import os
import subprocess
import sys

import numpy as np
import pytest

from brdfz.runtime.mainnet import input_fit
from brdfz.mainnet import DEFAULT_WIDTHS, widths_of

HERE = os.path.dirname(os.path.abspath(__file__))
DEMO_RGL = os.path.join(HERE, "..", "brdfz", "demo", "aurora_white_rgb.bsdf")
STEPS = 20


@pytest.fixture(scope="module")
def runtime():
    from brdfz.levels import _mainnet_runtime

    return _mainnet_runtime()


@pytest.fixture(scope="module")
def analytic_obs():
    from helpers import cached_analytic_table

    return cached_analytic_table("ggx-red-plastic").to_observations()


@pytest.fixture(scope="module")
def rgl_obs():
    from brdfz.formats import load_observations

    return load_observations(DEMO_RGL)


def scored(monkeypatch):
    """Record every score the candidates are compared by (score, network, the renders it was
    scored by: runtime.truth's path-traced view of the CHECK environments)."""
    from brdfz.runtime import truth

    seen, choice = [], []
    real = truth.TruthRenders.score_layers

    def spy(self, layers):
        v = real(self, layers)
        seen.append((v, layers, self))
        if self not in choice:
            choice.append(self)
        return v

    monkeypatch.setattr(truth.TruthRenders, "score_layers", spy)
    return seen, choice


def same(a, b):
    return all(np.array_equal(W1, W2) and np.array_equal(b1, b2) for (W1, b1), (W2, b2) in zip(a, b))


def compared(seen, choice):
    assert len(choice) == 1
    return [(v, L) for v, L, r in seen if r is choice[0]]


@pytest.mark.slow
def test_a_table_input_stores_the_best_rendering_candidate(monkeypatch, runtime, analytic_obs):
    # On one core every network scored is a candidate (on two the table's mapped fit is scored
    # beside the highlight fit and kept only when that renders worse than its start; the
    # side-by-side test below checks that both give the same entry).
    monkeypatch.setenv("BRDFZ_THREADS", "1")
    seen, choice = scored(monkeypatch)
    z, _ = runtime.encode(analytic_obs, seed=0)
    layers, info = input_fit.fit_input(analytic_obs, runtime, z, DEFAULT_WIDTHS, "mixed8", STEPS)
    assert info["objective"] in ("highlight", "mapped", "start")  # no samples fit without an interpolant
    cands = compared(seen, choice)
    best = max(v for v, _ in cands)
    assert any(same(layers, L) for v, L in cands if v == best)
    # the stored score is the shipped CHECK renders', not the path-traced comparison's
    monkeypatch.undo()
    assert info["check_psnr"] == pytest.approx(input_fit.check_psnr_of_layers(analytic_obs, layers), abs=0.01)


@pytest.mark.slow
def test_an_rgl_file_also_tries_the_fit_to_its_samples(monkeypatch, runtime, rgl_obs):
    calls = []
    real = input_fit._samples_fit

    def spy(*args, **kw):
        calls.append(1)
        return real(*args, **kw)

    monkeypatch.setattr(input_fit, "_samples_fit", spy)
    seen, choice = scored(monkeypatch)
    z, _ = runtime.encode(rgl_obs, seed=0)
    layers, info = input_fit.fit_input(rgl_obs, runtime, z, DEFAULT_WIDTHS, "mixed8", STEPS,
                                       mean_cos_input=runtime.uses_mean_cos(rgl_obs))
    assert calls == [1]
    cands = compared(seen, choice)
    assert len(cands) >= 3  # highlight fit, samples fit, the start
    best = max(v for v, _ in cands)
    assert any(same(layers, L) for v, L in cands if v == best)


@pytest.mark.slow
def test_other_topologies_start_from_the_resized_hypernet(runtime, analytic_obs):
    z, _ = runtime.encode(analytic_obs, seed=0)
    widths = (4, 32, 64, 64, 32, 3)
    layers, info = input_fit.fit_input(analytic_obs, runtime, z, widths, "float16", 0)
    assert widths_of(layers) == widths
    assert info["objective"] in ("highlight", "start")  # no steps: the start, however it is named
    # wider layers compute exactly the hyperNet's network: the same renders, up to float16
    small, _ = input_fit.fit_input(analytic_obs, runtime, z, DEFAULT_WIDTHS, "float16", 0)
    assert info["check_psnr"] == pytest.approx(
        input_fit.check_psnr_of_layers(analytic_obs, small), abs=0.05)


@pytest.mark.slow
def test_the_same_input_gives_the_same_network(runtime, analytic_obs):
    z, _ = runtime.encode(analytic_obs, seed=0)
    a, ia = input_fit.fit_input(analytic_obs, runtime, z, DEFAULT_WIDTHS, "mixed8", STEPS)
    b, ib = input_fit.fit_input(analytic_obs, runtime, z, DEFAULT_WIDTHS, "mixed8", STEPS)
    assert same(a, b) and ia == ib


@pytest.mark.slow
@pytest.mark.parametrize("source", ["rgl", "table"])
def test_side_by_side_fits_give_what_one_after_the_other_gives(monkeypatch, runtime, rgl_obs, analytic_obs, source):
    """On two cores the fits run in threads (an RGL file's two candidates; a table's mapped fit
    beside its highlight fit, kept only when that renders worse than its start): the stored
    network and its metadata are those of one core."""
    obs = rgl_obs if source == "rgl" else analytic_obs
    z, _ = runtime.encode(obs, seed=0)
    mean_cos = runtime.uses_mean_cos(obs)
    fitted = []
    from brdfz.runtime.mainnet import table_fit

    real = table_fit.fit_table

    def spy(table, settings, **kw):
        fitted.append(settings.objective)
        return real(table, settings, **kw)

    monkeypatch.setattr(table_fit, "fit_table", spy)
    out = {}
    for threads in ("1", "2"):
        monkeypatch.setenv("BRDFZ_THREADS", threads)
        out[threads] = input_fit.fit_input(obs, runtime, z, DEFAULT_WIDTHS, "mixed8", STEPS,
                                           mean_cos_input=mean_cos)
    assert same(out["1"][0], out["2"][0]) and out["1"][1] == out["2"][1]
    if source == "table":  # with two cores the mapped fit always runs, with one only when needed
        assert fitted.count("mapped") in (1, 2) and fitted.count("highlight") == 2


def test_side_by_side_keeps_order_and_raises():
    import time

    assert input_fit.side_by_side([lambda: (time.sleep(0.05), 1)[1], lambda: 2]) == [1, 2]

    def bad():
        raise ValueError("fit failed")

    with pytest.raises(ValueError, match="fit failed"):
        input_fit.side_by_side([lambda: 1, bad])


_WITHOUT_TORCH = """
import sys
sys.modules["torch"] = None  # `import torch` fails, as where it is not installed
from brdfz.cli.main import main
main()
"""
_WITH_TORCH = """
import torch  # importable and loaded
from brdfz.cli.main import main
main()
"""


@pytest.mark.slow  # two processes, two fits
def test_the_archive_does_not_depend_on_torch_being_installed(tmp_path):
    pytest.importorskip("torch")
    args = ["encode", "--mode", "mainnet", "--finetune-steps", str(STEPS), DEMO_RGL, "-q", "-o"]
    out = {}
    for label, code in (("without", _WITHOUT_TORCH), ("with", _WITH_TORCH)):
        path = tmp_path / f"{label}.brdfz"
        r = subprocess.run([sys.executable, "-c", code, *args, str(path)], capture_output=True, text=True,
                           timeout=600)
        assert r.returncode == 0, r.stderr
        out[label] = path.read_bytes()
    assert out["with"] == out["without"]
