"""Full-table latent decode with the released decoder: precision and speed of each decode path.

    python benchmarks/latent_decode.py --materials aluminium,blue-fabric,... --name 2026-12-16-latent-decode

For each NBRDF table: the latent of the released encoder, decoded as a full 90x90x180 table by
  - ``fp32``: the fp32 decoder at every valid bin (1,096,216 evaluations; the definition);
  - ``phi/k``: the fp32 decoder at every k-th phi_d bin, linear interpolation between them
    (brdfz's shipped path: k = 4, ``table_decode`` in model.json);
  - ``int8-all``: ONNX Runtime dynamic int8 quantization of every layer (per-channel weights);
  - ``int8-keep-first-last``: the same with the first and last 400-wide layers in fp32.
Rendering PSNR against the reference table (bench protocol, default / Grace / Uffizi) and wall time
with 2 threads. The loss of a path = its PSNR minus the fp32 path's.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.dirname(HERE))

from brdfz.bench.envmap import report_envmaps  # noqa: E402
from brdfz.bench.render import LitSphere, lookup_values, psnr  # noqa: E402
from brdfz.formats.merl import read_merl  # noqa: E402
from brdfz.model.import_npbrdf import int8_decoder  # noqa: E402
from brdfz.runtime.model import NPRuntime, run_decoder  # noqa: E402
from brdfz.runtime.table import table_from_mapped  # noqa: E402
from brdfz.runtime.session import make_session  # noqa: E402


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--materials", default="aluminium,blue-fabric,specular-black-phenolic,gold-metallic-paint2,"
                                           "white-fabric2,green-latex")
    ap.add_argument("--strides", default="2,4,6")
    ap.add_argument("--no-int8", action="store_true")
    ap.add_argument("--name", required=True)
    args = ap.parse_args()
    rt = NPRuntime()
    scenes = [LitSphere(e) for e in report_envmaps()]
    sessions = {}
    if not args.no_int8:
        sessions["int8-all"] = make_session(int8_decoder(rt.decoder_bytes, keep_fp32=()), rt.threads)
        sessions["int8-keep-first-last"] = make_session(int8_decoder(rt.decoder_bytes), rt.threads)
    x0 = rt.grid_features[:4096]  # warm every session (and the strided plans) before timing
    for sess in [rt._decoder, *sessions.values()]:
        sess.run(["y"], {"x": x0, "z": np.zeros((1, 7), np.float32)})
    for k in (int(v) for v in args.strides.split(",")):
        from brdfz.runtime.phi_stride import phi_stride_plan

        phi_stride_plan(k)
    rows = []
    for name in args.materials.split(","):
        table = read_merl(os.path.join(os.path.dirname(HERE), ".cache", "brdfz", "nbrdf", f"{name}.binary"))
        refs = [s.render(lookup_values(table)) for s in scenes]
        mu, _ = rt.encode(table.to_observations())
        row = {"name": name, "psnr": {}, "seconds": {}}

        def record(label, fn):
            t = time.perf_counter()
            y = fn()
            row["seconds"][label] = round(time.perf_counter() - t, 3)
            t_ = table_from_mapped(y, name, rt.conventions)
            row["psnr"][label] = [round(psnr(r, s.render(lookup_values(t_, table.valid)), s.sphere.mask), 3)
                                  for r, s in zip(refs, scenes)]

        record("fp32", lambda: rt.decode_grid_mapped(mu, phi_stride=1))
        for k in (int(v) for v in args.strides.split(",")):
            record(f"phi/{k}", lambda k=k: rt.decode_grid_mapped(mu, phi_stride=k))
        for label, sess in sessions.items():
            record(label, lambda sess=sess: run_decoder(sess, rt.grid_features, mu))
        rows.append(row)
        print(json.dumps(row), flush=True)
    labels = list(rows[0]["psnr"])
    mean = {k: {"psnr": np.mean([r["psnr"][k] for r in rows], 0).round(3).tolist(),
                "loss_vs_fp32": np.mean([np.subtract(r["psnr"][k], r["psnr"]["fp32"]) for r in rows], 0).round(3).tolist(),
                "worst_loss": np.min([np.subtract(r["psnr"][k], r["psnr"]["fp32"]) for r in rows], 0).round(3).tolist(),
                "seconds_median": float(np.median([r["seconds"][k] for r in rows]))} for k in labels}
    with open(os.path.join(HERE, "results", f"{args.name}.json"), "w") as f:
        json.dump({"command": " ".join(sys.argv), "threads": rt.threads, "rows": rows, "mean": mean}, f, indent=1)
    print(json.dumps(mean, indent=1))


if __name__ == "__main__":
    main()
