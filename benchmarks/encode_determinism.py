"""What "deterministic" means for encode: the same archive bytes on one kind of CPU, and how far
the values move when numpy and OpenBLAS take other SIMD code paths (as on another kind of CPU).

    python benchmarks/encode_determinism.py [--rgl N] [--out FILE.json]

Each input is encoded (latent and mainnet modes) in fresh processes: twice with the machine's own
code paths, and once with numpy's dispatched SIMD features switched off
(``NPY_DISABLE_CPU_FEATURES``) and OpenBLAS forced to its oldest x86-64 kernels
(``OPENBLAS_CORETYPE=Prescott``). ONNX Runtime picks its kernels from the CPU and has no such
switch, so this reaches part of what a different CPU changes, not all of it.
Reports per run whether the archive bytes match the first run, the largest change of a stored
value (latent z, correction, or dequantized mainNet weight) and the largest relative change of
the decoded table.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import platform
import subprocess
import sys
import tempfile

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.dirname(HERE))

from brdfz.archive import Archive, LatentEntry, MainnetEntry  # noqa: E402
from brdfz.bench.paths import shared_path  # noqa: E402


def _simd_off() -> str:
    from numpy._core._multiarray_umath import __cpu_baseline__, __cpu_dispatch__, __cpu_features__

    return " ".join(f for f in __cpu_dispatch__ if __cpu_features__.get(f) and f not in __cpu_baseline__)


def _cpu() -> str:
    try:
        out = subprocess.run(["lscpu"], capture_output=True, text=True).stdout
        name = next(line.split(":", 1)[1].strip() for line in out.splitlines() if line.startswith("Model name"))
        flags = next(line.split(":", 1)[1].split() for line in out.splitlines() if line.startswith("Flags"))
        simd = [f for f in flags if f.startswith(("avx", "fma", "amx"))]
        return f"{name} ({' '.join(simd)})"
    except (OSError, StopIteration):
        return platform.processor()


def encode(src: str, mode: str, out: str, env: dict) -> bytes:
    cmd = [sys.executable, "-m", "brdfz.cli.main", "encode", src, "-o", out, "-f", "-q"]
    if mode == "mainnet":
        cmd += ["--mode", "mainnet"]
    subprocess.run(cmd, check=True, env={**os.environ, **env}, capture_output=True)
    with open(out, "rb") as f:
        return f.read()


def stored_values(arc: Archive) -> np.ndarray:
    e = arc.entries[0]
    if isinstance(e, LatentEntry):
        parts = [e.z] + ([e.correction[1]] if e.correction is not None else [])
    elif isinstance(e, MainnetEntry):
        parts = [a.ravel() for W, b in e.stored_layers() for a in (W, b)]
    else:
        raise SystemExit(f"unexpected entry kind {type(e).__name__}")
    return np.concatenate([np.asarray(p, np.float64).ravel() for p in parts])


def decoded(data: bytes) -> np.ndarray:
    from brdfz.runtime.entry_table import decode_entry

    t = decode_entry(Archive.from_bytes(data).entries[0])
    return t.rgb[t.valid].astype(np.float64)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rgl", type=int, default=2, help="how many RGL files (alphabetical) to encode")
    ap.add_argument("--out", default=None, help="write the results as JSON here")
    args = ap.parse_args()
    folder = shared_path("data", "rgl")
    inputs = sorted(os.path.join(folder, f) for f in os.listdir(folder) if f.endswith(".bsdf"))[: args.rgl]
    runs = {"native": {}, "native-again": {}, "numpy-baseline+openblas-prescott":
            {"NPY_DISABLE_CPU_FEATURES": _simd_off(), "OPENBLAS_CORETYPE": "Prescott"}}
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for src in inputs:
            for mode in ("latent", "mainnet"):
                first = None
                for label, env in runs.items():
                    data = encode(src, mode, os.path.join(tmp, "x.brdfz"), env)
                    if first is None:
                        first, v0, t0 = data, stored_values(Archive.from_bytes(data)), decoded(data)
                    v, t = stored_values(Archive.from_bytes(data)), decoded(data)
                    row = {"input": os.path.basename(src), "mode": mode, "run": label,
                           "sha256": hashlib.sha256(data).hexdigest()[:16], "same_bytes": data == first,
                           "max_stored_change": float(np.abs(v - v0).max()),
                           "max_table_rel_change": float((np.abs(t - t0) / np.maximum(np.abs(t0), 1e-6)).max())}
                    rows.append(row)
                    print(f"{row['input']:28s} {mode:8s} {label:34s} {row['sha256']} same={row['same_bytes']!s:5s} "
                          f"stored {row['max_stored_change']:.2e}  table {row['max_table_rel_change']:.2e}", flush=True)
    result = {"cpu": _cpu(), "numpy_simd_switched_off": _simd_off(), "rows": rows,
              "command": "python benchmarks/encode_determinism.py " + " ".join(sys.argv[1:])}
    if args.out:
        with open(args.out, "w") as f:
            json.dump(result, f, indent=1)
    print(result["cpu"])


if __name__ == "__main__":
    main()
