#!/usr/bin/env python
"""fp32 vs int8 decoder on one training table (gold-paint from the cache): 2-thread decode time and
rendering PSNR under the default environment.    python benchmarks/experiments/int8_decoder_check.py"""
import time
from brdfz.bench.envmap import default_envmap
from brdfz.bench.render import LitSphere, psnr
from brdfz.codec import EncodeSettings, encode_observations
from brdfz.formats.merl import read_merl
from brdfz.runtime.model import NPRuntime

ref = read_merl(".cache/brdfz/reference/gold-paint.binary")
lit = LitSphere(default_envmap())
img = lit.render(ref)
for prec in ("fp32", "int8"):
    rt = NPRuntime(precision=prec)
    z = encode_observations(ref.to_observations(), rt, EncodeSettings()).entry.z
    t = time.perf_counter()
    tab = rt.decode_table(z)
    print(prec, f"{time.perf_counter() - t:.2f} s", f"{psnr(img, lit.render(tab)):.2f} dB")
