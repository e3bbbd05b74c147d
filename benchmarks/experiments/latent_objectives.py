"""Which objective, seeing none of the bench's environments, lets a latent+ correction transfer? (issue 11)

The shipped latent+ correction is fitted to brdfz's FIT renders (two generated environments, 16x16
spheres, 32 lights: a few thousand bins). ``latent_ceiling.py`` shows what the same corrections gain
when fitted to the bench's own renders; this script asks how much of that an honest objective keeps.
With the latent fixed at the released encoder's output, each family of ``latent_ceiling.py``
(``c6``, ``b5-K26+c6``) is fitted by L-BFGS to:

  - ``fit``: the FIT renders (brdfz.runtime.guard), log MSE summed over the two environments;
  - ``point``: every kind of point light at once: the linear error of f_r cos theta_i, weighted by
    cos theta_o (the sphere's pixel density), on 30,000 bins drawn with the measure of
    (omega_i, omega_o) pairs (sin theta_h sin theta_d cos theta_d per unit of the angles; seed 0);
  - ``grid``: the error of f_r cos theta_i on 30,000 bins drawn uniformly over the MERL grid (whose
    theta_h axis is dense near the highlight; seed 0);
  - ``fit+grid``: the sum of the two log errors.

Scored with the bench protocol (128x128, 512 lights; default, Grace, Uffizi).

    python benchmarks/experiments/latent_objectives.py --name 2026-12-16e-latent-objectives --iterations 30 --families c6 \\
        .cache/brdfz/nbrdf/{gray-plastic,aluminium,blue-fabric}.binary ../shared/data/rgl/{cardboard_rgb,satin_purple_rgb}.bsdf
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np

# This script lives in benchmarks/experiments/; HERE is benchmarks/, where results/ is.
HERE = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.dirname(HERE))
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))  # latent_inputs

from latent_ceiling import NPZ, Head, Target, corrected_fr, fit_family, parse_families  # noqa: E402
from latent_inputs import latent_input  # noqa: E402

from brdfz.bench.envmap import report_envmaps  # noqa: E402
from brdfz.bench.render import LitSphere  # noqa: E402
from brdfz.brdf import merl_geometric_mask  # noqa: E402
from brdfz.geometry import cos_terms  # noqa: E402
from brdfz.runtime.guard import FIT, GenericRenders, bin_angles, reference_at_bins  # noqa: E402
from brdfz.runtime.grid import grid_mean_cos  # noqa: E402
from brdfz.runtime.model import NPRuntime  # noqa: E402
from brdfz.runtime.phi_stride import phi_stride_plan  # noqa: E402

POINT_BINS = 30000
OBJECTIVES = ("fit", "point", "grid", "fit+grid")


def point_bins(n: int, measure: str, seed: int = 0) -> np.ndarray:
    """Valid bins drawn with the measure of (omega_i, omega_o) pairs (``pairs``) or uniformly over
    the MERL grid (``grid``: dense near the highlight), as sorted flat MERL indices."""
    mask = merl_geometric_mask()
    flat = np.flatnonzero(mask.ravel())
    if measure == "grid":
        w = np.ones(flat.size)
    else:
        th, td, _ = bin_angles(flat)
        i = flat // (90 * 180)
        # theta_h bins are uniform in sqrt(theta_h): bin i spans a width proportional to 2i + 1.
        w = np.sin(th) * (2 * i + 1) * np.sin(td) * np.cos(td)
    pick = np.random.default_rng(seed).choice(flat.size, size=n, replace=False, p=w / w.sum())
    return np.sort(flat[pick])


class PointTarget(Target):
    """The error of f_r cos theta_i sqrt(cos theta_o) at sampled bins (see the module docstring)."""

    def __init__(self, torch, obs, flat, head, conv, z, mean_cos, pixel_density: bool = True):
        self.torch, self.head, self.conv, self._y = torch, head, conv, None
        angles = bin_angles(flat)
        self.pre = torch.from_numpy(head.pre5(conv.angle_features(*angles).astype(np.float32), z))
        ci, co = cos_terms(*angles)
        div = np.clip(0.5 * (ci + co), 1e-3, None)[:, None] if mean_cos else np.ones((flat.size, 1))
        self.div = torch.from_numpy(div)
        ref, known = reference_at_bins(obs, flat)
        w = np.clip(ci, 0, None) * known
        if pixel_density:
            w = w * np.sqrt(np.clip(co, 0, None))
        w = w[:, None]
        self.w = torch.from_numpy(w)
        self.ref = torch.from_numpy(ref * w)

    def loss(self, p):
        return self.torch.log(self.torch.mean((self.fr(p) * self.w - self.ref) ** 2))


class SumTarget:
    def __init__(self, *targets):
        self.targets = targets

    def loss(self, p):
        return sum(t.loss(p) for t in self.targets)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("files", nargs="*")
    ap.add_argument("--name", required=True)
    ap.add_argument("--iterations", type=int, default=100)
    ap.add_argument("--families", default="c6,b5-K26+c6")
    ap.add_argument("--summarize", action="store_true")
    ap.add_argument("-f", "--force", action="store_true")
    args = ap.parse_args(argv)
    out = os.path.join(HERE, "results", f"{args.name}.json")
    if args.summarize:
        with open(out) as f:
            return summarize(json.load(f)["rows"])
    if os.path.exists(out) and not args.force:
        sys.exit(f"{out} exists (use -f)")
    if not os.path.exists(NPZ):
        sys.exit(f"{NPZ}: missing (the released npz in ../shared is needed for the decoder's layers)")
    families = parse_families(args.families)
    import torch

    torch.set_num_threads(max(1, os.cpu_count() or 1))
    rt = NPRuntime()
    conv = rt.conventions
    head = Head(NPZ)
    scenes = [LitSphere(e) for e in report_envmaps()]
    plan = phi_stride_plan(4)
    x_grid = rt.features(*plan.angles).astype(np.float32)
    flat_point, flat_grid = point_bins(POINT_BINS, "pairs"), point_bins(POINT_BINS, "grid")
    rows = []
    for path in args.files:
        t0 = time.perf_counter()
        inp = latent_input(rt, path, scenes)
        name, obs, mc, mu = inp.name, inp.obs, inp.mean_cos, inp.mu
        fit = GenericRenders(obs, FIT)
        ci, co = cos_terms(*fit.angles)
        div_fit = np.clip(0.5 * (ci + co), 1e-3, None)[:, None] if mc else np.ones((fit.bins.size, 1))
        t_fit = Target(torch, fit, head.pre5(rt.features(*fit.angles).astype(np.float32), mu), div_fit, head, conv)
        t_point = PointTarget(torch, obs, flat_point, head, conv, mu, mc)
        t_grid = PointTarget(torch, obs, flat_grid, head, conv, mu, mc, pixel_density=False)
        targets = {"fit": t_fit, "point": t_point, "grid": t_grid, "fit+grid": SumTarget(t_fit, t_grid)}
        pre_grid = head.pre5(x_grid, mu)
        gdiv = grid_mean_cos()[:, None] if mc else 1.0

        def score(params):
            return inp.score_valid(corrected_fr(head, pre_grid, params, conv, gdiv, plan))

        row = {"name": name, "set": inp.set, "psnr": {"encoder": score({})}}
        for fam in families:
            for obj in OBJECTIVES:
                params, _ = fit_family(torch, targets[obj], fam, args.iterations)
                row["psnr"][f"{fam}@{obj}"] = score(params)
        row["seconds"] = round(time.perf_counter() - t0, 1)
        rows.append(row)
        print(f"{name} ({row['seconds']:.0f} s) " + "  ".join(
            f"{k} {'/'.join(f'{p:.2f}' for p in v)}" for k, v in row["psnr"].items()), flush=True)
        with open(out, "w") as f:
            json.dump({"protocol": "benchmarks/PROTOCOL.md, 128x128, 512 lights; latent = the released "
                       "encoder's; grid decoded every 4th phi_d bin and interpolated (the shipped path)",
                       "command": " ".join(["python"] + sys.argv), "envs": ["default", "grace", "uffizi"],
                       "rows": rows}, f, indent=1)
    summarize(rows)


def summarize(rows):
    print("mean gain over the encoder's latent (default / Grace / Uffizi), per set:")
    for st in ("nbrdf", "rgl"):
        sub = [r for r in rows if r["set"] == st]
        for k in ([k for k in sub[0]["psnr"] if k != "encoder"] if sub else []):
            g = np.mean([np.array(r["psnr"][k]) - np.array(r["psnr"]["encoder"]) for r in sub], axis=0)
            print(f"  {st:5s} {k:22s} n={len(sub)} " + " / ".join(f"{x:+.2f}" for x in g))


if __name__ == "__main__":
    main()
