"""The small level's residual candidates on RGL files, each rendered by the bench: the latent entry
alone, the residual fitted to the file's dense table (``residual_fit.residual_targets``) and the
one fitted to its measured samples (``residual_fit.sample_targets``), with the CHECK score (512
lights) the level chooses by and which one ``brdfz encode --level small`` stores.

    python benchmarks/experiments/residual_candidates.py --rgl vch_golden_yellow_rgb,satin_purple_rgb \\
        --json benchmarks/results/2026-12-18-residual-candidates.json
"""

from __future__ import annotations

import argparse
import json
import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.dirname(os.path.dirname(HERE)))
sys.path.insert(0, os.path.dirname(HERE))


def row(name, path):
    from size_curve import _scenes

    from brdfz.archive import LatentEntry, MainnetEntry
    from brdfz.bench.render import ReferenceScorer
    from brdfz.bench.runner import Material
    from brdfz.archive.correction import entry_decoding
    from brdfz.codec import EncodeSettings
    from brdfz.runtime.entry_table import decode_entry
    from brdfz.formats import load_observations
    from brdfz.levels import encode_level, get_level, observations_table, residual_scores
    from brdfz.runtime.truth import TruthRenders
    from brdfz.runtime.mainnet.residual_fit import fit_residual, residual_targets, sample_targets
    from brdfz.runtime.model import NPRuntime

    rt = NPRuntime()
    scorer = ReferenceScorer(Material(name, "rgl", path).load(), _scenes())
    obs = load_observations(path)
    level = get_level("small")
    latent, _, _ = encode_level(obs, get_level("tiny"), rt, EncodeSettings(level="tiny"), path, name)
    corr, mc = entry_decoding(latent)
    args = (rt, latent.z, corr, mc, 0)
    nets = {"latent": None,
            "table": fit_residual(residual_targets(observations_table(obs), *args), level.widths, level.steps),
            "samples": fit_residual(sample_targets(obs, *args), level.widths, level.steps)}
    choice = TruthRenders(obs)
    out = {"name": name, "candidates": {}}
    for key, net in nets.items():
        e = LatentEntry(name, latent.z, latent.model_hash, "", {}, dtype=latent.dtype, correction=latent.correction,
                        residual=None if net is None else MainnetEntry(name, net, level.dtype))
        out["candidates"][key] = {
            "bench_psnr": [round(float(v), 2) for v in scorer.psnrs(decode_entry(e, runtime=rt))],
            "choice_check_psnr": round(residual_scores(rt, latent, choice, [net])[0], 2)}
    stored, _, _ = encode_level(obs, level, rt, EncodeSettings(level="small"), path, name, latent)
    out["stored"] = "latent" if stored.residual is None else next(
        k for k, n in nets.items() if n is not None and np.array_equal(n[0][0], stored.residual.layers[0][0]))
    print(json.dumps(out), file=sys.stderr, flush=True)
    return out


def main(argv=None):
    from brdfz.bench.paths import shared_path

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rgl", required=True, help="comma-separated RGL file names")
    ap.add_argument("--json", required=True)
    args = ap.parse_args(argv)
    rows = [row(n, os.path.join(shared_path("data", "rgl"), n + ".bsdf")) for n in args.rgl.split(",") if n]
    doc = {"command": " ".join(["python", "benchmarks/experiments/residual_candidates.py"] + (argv or sys.argv[1:])),
           "protocol": "benchmarks/PROTOCOL.md (128x128, 512 lights), default / Grace / Uffizi", "rows": rows}
    with open(args.json, "w") as f:
        json.dump(doc, f, indent=1)


if __name__ == "__main__":
    main()
