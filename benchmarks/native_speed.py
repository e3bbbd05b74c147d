#!/usr/bin/env python3
"""Speed of brdfz/native's evaluator against the ONNX Runtime path, one thread each.

    python benchmarks/native_speed.py [--points 1000000] [--repeat 5]

The default mainNet (4-16-32-32-16-3, random He-initialised weights, float32) evaluated at the
same random direction pairs:

- C, ``brdfz_mainnet_eval``: directions -> features -> network -> f_r, everything, float32;
- ONNX Runtime (``brdfz.runtime.mainnet.mainnet_eval_onnx``, 1 thread): the network alone, on
  features computed beforehand, then the float32 output mapping in numpy, and the numpy features
  from the directions, each timed separately; their sum is brdfz's Python path;

and the full 90 x 90 x 180 MERL table: ``brdfz_mainnet_merl_table`` against
``brdfz.runtime.mainnet.decode_mainnet_table(threads=1)``. The C library is built twice, with the
Makefile's portable default CFLAGS and with ``-O3 -march=native``. Best of --repeat runs.
"""

from __future__ import annotations

import argparse
import ctypes
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(HERE)
sys.path.insert(0, REPO)

NATIVE = os.path.join(REPO, "brdfz", "native")
F32P = np.ctypeslib.ndpointer(np.float32, flags="C_CONTIGUOUS")


def build(folder: str, cflags: str | None) -> ctypes.CDLL:
    cmd = ["make", "-s", "-C", NATIVE, f"BUILD={folder}", "shared"] + ([f"CFLAGS={cflags}"] if cflags else [])
    subprocess.run(cmd, check=True)
    lib = ctypes.CDLL(os.path.join(folder, "libbrdfz.so"))
    vp = ctypes.c_void_p
    lib.brdfz_open_memory.argtypes = [ctypes.c_char_p, ctypes.c_size_t, vp, ctypes.POINTER(vp), vp]
    lib.brdfz_get_mainnet.argtypes = [vp, ctypes.c_size_t, ctypes.POINTER(vp), vp]
    lib.brdfz_mainnet_eval.argtypes = [vp, F32P, F32P, ctypes.c_size_t, F32P, vp]
    lib.brdfz_mainnet_merl_table.argtypes = [vp, F32P, vp]
    lib.brdfz_close.argtypes = [vp]
    return lib


def best(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--points", type=int, default=1_000_000)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()

    from brdfz.archive import Archive, MainnetEntry
    from brdfz.mainnet import DEFAULT_WIDTHS, mainnet_features, random_layers
    from brdfz.geometry import dirs_to_rusinkiewicz
    from brdfz.runtime.mainnet import decode_mainnet_table, mainnet_eval_onnx
    from brdfz.runtime.mainnet.decode import _stored_from_mapped32

    layers = random_layers(DEFAULT_WIDTHS, seed=0)
    data = Archive([MainnetEntry("bench", layers, "float32")]).to_bytes()
    rng = np.random.default_rng(0)

    def hemisphere(n):
        v = rng.normal(size=(n, 3))
        v /= np.linalg.norm(v, axis=1, keepdims=True)
        v[:, 2] = np.abs(v[:, 2])
        return v.astype(np.float32)

    n = args.points
    wi, wo = hemisphere(n), hemisphere(n)
    x = mainnet_features(*dirs_to_rusinkiewicz(wi.astype(np.float64), wo.astype(np.float64)))
    rgb = np.empty((n, 3), np.float32)
    table = np.empty((90 * 90 * 180, 3), np.float32)

    print(f"points: {n:,}; best of {args.repeat}; mainNet {'-'.join(map(str, DEFAULT_WIDTHS))} float32, 1 thread")
    t_feat = best(lambda: mainnet_features(*dirs_to_rusinkiewicz(wi.astype(np.float64), wo.astype(np.float64))),
                  args.repeat)
    y = mainnet_eval_onnx(layers, x[:1000], threads=1)  # session start-up, not timed
    t_ort = best(lambda: mainnet_eval_onnx(layers, x, threads=1), args.repeat)
    y = mainnet_eval_onnx(layers, x, threads=1)
    t_map = best(lambda: _stored_from_mapped32(y), args.repeat)
    print(f"  ONNX Runtime, network only (features given): {t_ort * 1e9 / n:7.1f} ns/point  "
          f"({n / t_ort / 1e6:.2f} M points/s); + numpy float32 output mapping {t_map * 1e9 / n:.1f} ns/point")
    t_path = t_feat + t_ort + t_map
    print(f"  brdfz's Python path, directions to f_r (numpy features {t_feat * 1e9 / n:.1f} + ONNX Runtime + "
          f"mapping): {t_path * 1e9 / n:7.1f} ns/point ({n / t_path / 1e6:.2f} M points/s)")
    decode_mainnet_table(layers, threads=1)
    t_ort_table = best(lambda: decode_mainnet_table(layers, threads=1), args.repeat)
    print(f"  ONNX Runtime table decode (decode_mainnet_table, threads=1): {t_ort_table * 1e3:.1f} ms")

    with tempfile.TemporaryDirectory() as tmp:
        for label, cflags in (("default CFLAGS (-O3 -g, portable)", None), ("-O3 -march=native", "-O3 -march=native")):
            lib = build(os.path.join(tmp, label.split()[0].strip("-")), cflags)
            arc, net = ctypes.c_void_p(), ctypes.c_void_p()
            assert lib.brdfz_open_memory(data, len(data), None, ctypes.byref(arc), None) == 0
            assert lib.brdfz_get_mainnet(arc, 0, ctypes.byref(net), None) == 0
            t_c = best(lambda: lib.brdfz_mainnet_eval(net, wi, wo, n, rgb, None), args.repeat)
            t_table = best(lambda: lib.brdfz_mainnet_merl_table(net, table, None), args.repeat)
            lib.brdfz_close(arc)
            print(f"  C {label}: eval, directions to f_r: {t_c * 1e9 / n:7.1f} ns/point "
                  f"({n / t_c / 1e6:.2f} M points/s, {t_path / t_c:.2f}x the Python path, "
                  f"{t_ort / t_c:.2f}x ONNX Runtime's network alone); "
                  f"table {t_table * 1e3:.1f} ms ({t_ort_table / t_table:.2f}x faster)")


if __name__ == "__main__":
    main()
