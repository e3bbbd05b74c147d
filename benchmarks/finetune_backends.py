"""The mainNet fine-tuning's cost: numpy against torch per Adam step, and two fits side by side
(threads) against one after the other. Ratios within one run, alternating, so that the machine's
drift between minutes cancels.

    python benchmarks/finetune_backends.py [--steps 400] [--repeats 3] [--out FILE.json]

The fit is the encoder's: the default mainNet (4-16-32-32-16-3) on 65,536 points of an analytic
BRDF, 4,096-point mini-batches, the mixed8 quantization-aware steps for half of them (as the
int8 dtypes' continuation runs), one thread per fit (``threads.SingleThreaded``).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.dirname(HERE))

import numpy as np  # noqa: E402

from brdfz.runtime.mainnet.finetune import finetune_layers  # noqa: E402
from brdfz.runtime.mainnet.input_fit import side_by_side  # noqa: E402
from brdfz.mainnet import DEFAULT_WIDTHS, init_layers  # noqa: E402


def _points(n: int):
    from brdfz.corpus.analytic import analytic_table
    from brdfz.mainnet import mainnet_features as angle_features, map_values

    obs = analytic_table("ggx-red-plastic").to_observations()
    idx = np.random.default_rng(0).choice(len(obs), size=n, replace=False)
    x = angle_features(obs.theta_h[idx], obs.theta_d[idx], obs.phi_d[idx]).astype(np.float32)
    return x, map_values(obs.rgb[idx]).astype(np.float32)


def _cpu() -> str:
    from benchmarks.encode_determinism import _cpu as cpu

    return cpu()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=int, default=400)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--out", default=None)
    a = ap.parse_args(argv)
    x, y = _points(65536)
    start = init_layers(DEFAULT_WIDTHS, 0, y_mean=y.mean(0))

    def fit(backend, seed=0):
        return lambda: finetune_layers(start, x, y, a.steps, seed=seed, qat_dtype="mixed8", backend=backend,
                                       qat_fraction_=0.5)

    fit("numpy")()
    backends = ["numpy"]
    try:
        import torch  # noqa: F401

        backends.append("torch")
        fit("torch")()
    except ImportError:
        pass
    step_ms = {b: [] for b in backends}
    pair_s = {"one after the other": [], "side by side": []}
    os.environ["BRDFZ_THREADS"] = "2"
    for _ in range(a.repeats):
        for b in backends:
            t = time.perf_counter()
            fit(b)()
            step_ms[b].append(round((time.perf_counter() - t) / a.steps * 1000, 3))
        t = time.perf_counter()
        seq = [fit("numpy", 0)(), fit("numpy", 1)()]
        pair_s["one after the other"].append(round(time.perf_counter() - t, 3))
        t = time.perf_counter()
        par = side_by_side([fit("numpy", 0), fit("numpy", 1)])
        pair_s["side by side"].append(round(time.perf_counter() - t, 3))
        same = all(np.array_equal(p, q) for (la, _), (lb, _) in zip(seq, par)
                   for (W1, b1), (W2, b2) in zip(la, lb) for p, q in ((W1, W2), (b1, b2)))
        assert same, "side-by-side fits differ from sequential ones"
    med = {b: float(np.median(v)) for b, v in step_ms.items()}
    pair = {k: float(np.median(v)) for k, v in pair_s.items()}
    out = {
        "command": "python benchmarks/finetune_backends.py " + " ".join(argv if argv is not None else sys.argv[1:]),
        "cpu": _cpu(), "cpu_count": os.cpu_count(), "load_average_at_start": os.getloadavg(),
        "steps": a.steps, "repeats": a.repeats,
        "ms_per_step": step_ms, "median_ms_per_step": med,
        "two_fits_seconds": pair_s, "median_two_fits_seconds": pair,
        "side_by_side_over_sequential": round(pair["side by side"] / pair["one after the other"], 3),
        "side_by_side_identical": True,
    }
    if "torch" in med:
        out["numpy_over_torch"] = round(med["numpy"] / med["torch"], 3)
    text = json.dumps(out, indent=1)
    print(text)
    if a.out:
        with open(a.out, "w") as f:
            f.write(text + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
