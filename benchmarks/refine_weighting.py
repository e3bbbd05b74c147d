#!/usr/bin/env python
"""Latent refinement weighting: encoder mean alone vs refinement with each error weighting.

    python benchmarks/refine_weighting.py [FILES...] [--held-out] [--rgl] [--only a,b] --name STEM

Each variant runs the real encode path (``brdfz.codec.encode_observations``) with the shipped
model and differs only in ``EncodeSettings``: ``latent-plain`` (no refinement), ``latent-uniform``
(refinement on the plain mapped-domain error) and ``latent-render`` (refinement weighted by
``brdfz.features.render_weight``, the default). Scored by the bench's protocol
(benchmarks/PROTOCOL.md) in the embedded default environment and the shared Grace and Uffizi
probes; writes ``benchmarks/results/STEM.md`` and ``.json``.
"""

from __future__ import annotations

import argparse
import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

from brdfz.bench.envmap import load_envmap  # noqa: E402
from brdfz.bench.methods import BenchContext, register_method  # noqa: E402
from brdfz.bench.ours import Latent  # noqa: E402
from brdfz.bench.paths import shared_path  # noqa: E402
from brdfz.bench.report import markdown, to_json  # noqa: E402
from brdfz.bench.runner import collect_materials, run_bench  # noqa: E402
from brdfz.codec import EncodeSettings  # noqa: E402
from brdfz.corpus.cache import cache_dir  # noqa: E402
from brdfz.corpus.split import HELD_OUT, RGL_MEASURED  # noqa: E402

VARIANTS = {
    "latent-plain": dict(refine=False),
    "latent-uniform": dict(refine=True, refine_weighting="uniform"),
    "latent-render": dict(refine=True, refine_weighting="render"),
}


def variant(name: str, settings: dict, fraction: float):
    class Variant(Latent):
        description = f"brdfz latent, EncodeSettings({', '.join(f'{k}={v!r}' for k, v in settings.items())})"

        def encode_settings(self) -> EncodeSettings:
            return EncodeSettings(mode="latent", fraction=fraction, **settings)

    Variant.name = name
    register_method(name, Variant, description=Variant.description)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("inputs", nargs="*", help="MERL .binary / RGL .bsdf files")
    ap.add_argument("--held-out", action="store_true", help="the 18 held-out reference tables (cache)")
    ap.add_argument("--rgl", action="store_true", help="the 19 RGL .bsdf files of ../shared")
    ap.add_argument("--only", default="", help="comma-separated reference table names (cache)")
    ap.add_argument("--fraction", type=float, default=1.0, help="encode from this random fraction of entries")
    ap.add_argument("--name", required=True, help="result file stem in benchmarks/results")
    ap.add_argument("-f", "--force", action="store_true")
    args = ap.parse_args()

    ref = cache_dir("reference")
    names = [n for n in args.only.split(",") if n] + (list(HELD_OUT) if args.held_out else [])
    inputs = list(args.inputs) + [os.path.join(ref, n + ".binary") for n in names]
    if args.rgl:
        inputs += [os.path.join(shared_path("data", "rgl") or "../shared/data/rgl", n + ".bsdf") for n in RGL_MEASURED]
    missing = [p for p in inputs if not os.path.exists(p)]
    if not inputs or missing:
        sys.exit(f"refine_weighting: no inputs or missing: {', '.join(missing[:3])}"
                 " (materialize reference tables with `brdfz corpus materialize`)")
    out = os.path.join(os.path.dirname(os.path.abspath(__file__)), "results", args.name)
    if not args.force and any(os.path.exists(out + e) for e in (".md", ".json")):
        sys.exit(f"refine_weighting: {out}.md/.json exist (use -f)")
    for n, s in VARIANTS.items():
        variant(n, s, args.fraction)
    probes = [shared_path("data", "envmaps", f) for f in ("grace.exr", "uffizi.exr")]
    if None in probes:
        sys.exit("refine_weighting: needs ../shared/data/envmaps (or $BRDFZ_SHARED)")
    envs = [load_envmap(e) for e in ["default"] + probes]
    report = run_bench(collect_materials(inputs), envs, list(VARIANTS), BenchContext(),
                       progress=lambda m: print(m, file=sys.stderr, flush=True),
                       command="python benchmarks/refine_weighting.py " + " ".join(sys.argv[1:]))
    with open(out + ".md", "w") as f:
        f.write(markdown(report))
    with open(out + ".json", "w") as f:
        f.write(to_json(report))
    print(markdown(report).split("## Per material")[0])


if __name__ == "__main__":
    main()
