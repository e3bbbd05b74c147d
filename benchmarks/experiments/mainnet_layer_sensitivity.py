#!/usr/bin/env python
"""Which mainNet layers int8 hurts: round single weight matrices of a float16 mainNet entry to int8
(per tensor or per column) after the fact and render (bench renderer, 64x64 sphere, 128 lights,
default / Grace / Uffizi): the evidence behind the layout of the ``mixed`` dtype.

    BRDFZ_THREADS=1 python benchmarks/experiments/mainnet_layer_sensitivity.py black-oxidized-steel blue-fabric

Inputs are NBRDF MERL tables (.cache/brdfz/nbrdf/NAME.binary); the mainNet is encoded as
``brdfz encode --mode mainnet --dtype float16`` does, with the model that has a hyperNet (np7).
Prints the PSNR change (dB, mean of the three environments) of each rounding against the entry.
"""

from __future__ import annotations

import argparse
import os
import sys

import numpy as np

# This script lives in benchmarks/experiments/; HERE is benchmarks/, where results/ is.
HERE = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.dirname(HERE))

from brdfz.archive.weights import quantize_int8, quantize_int8_columns  # noqa: E402
from brdfz.bench.envmap import report_envmaps  # noqa: E402
from brdfz.bench.render import LitSphere, lookup_values, psnr  # noqa: E402
from brdfz.codec import EncodeSettings, encode_observations  # noqa: E402
from brdfz.corpus.cache import cache_dir  # noqa: E402
from brdfz.formats.merl import read_merl  # noqa: E402
from brdfz.runtime.mainnet import decode_mainnet_table  # noqa: E402
from brdfz.runtime.model import NPRuntime  # noqa: E402


def f16(t):
    return np.asarray(t, np.float32).astype(np.float16).astype(np.float32)


def i8(t):
    s, q = quantize_int8(t)
    return (np.float32(s) * q.astype(np.float32)).astype(np.float32)


def i8c(W):
    s, q = quantize_int8_columns(W)
    return (s.astype(np.float32)[None, :] * q.astype(np.float32)).astype(np.float32)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("materials", nargs="+")
    ap.add_argument("--model", default=os.path.join(os.path.dirname(HERE), "brdfz", "models", "np7"))
    args = ap.parse_args(argv)
    rt = NPRuntime(args.model)
    scenes = [LitSphere(e, 64, 128) for e in report_envmaps()]
    for name in args.materials:
        t = read_merl(os.path.join(cache_dir("nbrdf"), f"{name}.binary"))
        L = encode_observations(t.to_observations(), rt, EncodeSettings(mode="mainnet", mainnet_dtype="float16")).entry.layers
        ref = lookup_values(t)
        refs = [s.render(ref) for s in scenes]

        def score(layers):
            d = lookup_values(decode_mainnet_table(layers))
            return float(np.mean([psnr(r, s.render(d)) for r, s in zip(refs, scenes)]))

        base, n = score(L), len(L)
        print(f"{name}: float16 entry {base:.2f} dB")
        for j in range(n):
            for label, fn in (("per tensor", i8), ("per column", i8c)):
                Q = [((fn(W) if i == j else W), b) for i, (W, b) in enumerate(L)]
                print(f"  only W{j + 1} int8 {label}: {score(Q) - base:+.2f}")
        for label, keep, fn in (("first fp16, per-tensor int8 after", (0,), i8),
                                ("first+last fp16, per-column int8 between (mixed)", (0, n - 1), i8c),
                                ("first+last fp16, per-tensor int8 between", (0, n - 1), i8)):
            Q = [((f16(W) if i in keep else fn(W)), f16(b)) for i, (W, b) in enumerate(L)]
            print(f"  {label}: {score(Q) - base:+.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
