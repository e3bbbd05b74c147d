"""What could a per-material correction of the released decoder's head buy at all? (issue 11)

``latent_oracle.py`` fitted z and the shipped 6-value latent+ correction to the bench's own renders
and found, on the RGL files, no more than +0.4 dB over the released encoder's latent. Issue 11
allows up to 64 bytes of latent+ payload: is 13 values the limit, or the decoder itself?

This script cheats the same way, harder: it fits corrections of the decoder's last two layers, the
latent fixed at the encoder's output, to **the bench's own renders** (default, Grace, Uffizi; by
default at the bench's own 128x128 and 512 lights, so the fitted quantity *is* the bench score) and
scores them with the bench protocol on a full decode (every phi_d bin):

  - ``c6``: the shipped correction (per-channel log-gain and mapped offset), 6 values;
  - ``b5-K26+c6``: c6 plus a 26-D update of the last hidden layer's bias in a fixed random
    orthonormal subspace (seed 0): 32 values, exactly 64 bytes as float16 (scored rounded);
  - ``b5+c6``: c6 plus the whole last hidden-layer bias, 406 values (812 bytes);
  - ``head``: the last hidden bias, the whole output layer (weights and biases) and the gains,
    1,606 values (3.2 KB as float16: a mainNet's size), 25 times the budget.

The objective is the bench's mean PSNR over the three environments (the sum of the log MSEs),
maximized by L-BFGS (torch, float32 for the (N, 400) layer and float64 after; benchmark only, the
shipped paths need no torch). A family's gain estimates the ceiling for corrections of its kind
(a local fit, so not a strict bound); a shipped encode sees none of these environments and gets less.
``--fit-resolution 32`` fits to 32x32 spheres instead (``latent_oracle.py``'s scene): on the two
files measured that way the fit did not transfer to 128x128, even for the same lighting
(``2026-12-16e-latent-ceiling-32px.{json,log}``).

    python benchmarks/experiments/latent_ceiling.py --name 2026-12-16e-latent-ceiling --families c6,b5-K26+c6,head \\
        ../shared/data/rgl/{cardboard_rgb,cc_nothern_aurora_rgb,satin_purple_rgb,vch_golden_yellow_rgb}.bsdf \\
        .cache/brdfz/nbrdf/{gray-plastic,aluminium}.binary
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

from latent_inputs import latent_input  # noqa: E402

from brdfz.bench.envmap import report_envmaps  # noqa: E402
from brdfz.bench.render import LitSphere  # noqa: E402
from brdfz.geometry import cos_terms  # noqa: E402
from brdfz.runtime.guard import FIT, GenericRenders, sphere_set  # noqa: E402
from brdfz.runtime.grid import grid_mean_cos  # noqa: E402
from brdfz.runtime.model import NPRuntime  # noqa: E402

NPZ = os.path.join(os.path.dirname(HERE), "..", "shared", "data", "npbrdf", "npbrdf_reference.npz")
FIT_LIGHTS = 512
FAMILIES = ("c6", "b5-K26+c6", "b5+c6", "head")


class Head:
    """The released decoder up to its last hidden layer's pre-activation (numpy, float32, cached
    per point set), and its last two layers in torch for the corrections."""

    def __init__(self, npz: str):
        a = np.load(npz)
        self.W = [a[f"dec.{i}.w"].astype(np.float32) for i in range(7)]
        self.B = [a[f"dec.{i}.b"].astype(np.float32) for i in range(7)]

    def pre5(self, x: np.ndarray, z: np.ndarray, chunk: int = 65536) -> np.ndarray:
        """x @ ... @ W5 without b5 (N, 400): what every head correction starts from."""
        W, B = self.W, self.B
        out = np.empty((x.shape[0], 400), np.float32)
        zb = np.asarray(z, np.float32) @ W[0][4:] + B[0]
        for s in range(0, x.shape[0], chunk):
            h = np.maximum(x[s:s + chunk] @ W[0][:4] + zb, 0)
            for i in range(1, 5):
                h = np.maximum(h @ W[i] + B[i], 0)
            out[s:s + chunk] = h @ W[5]
        return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("files", nargs="*")
    ap.add_argument("--name", required=True)
    ap.add_argument("--iterations", type=int, default=60, help="L-BFGS iterations per family (not converged at 60)")
    ap.add_argument("--families", default=",".join(FAMILIES))
    ap.add_argument("--fit-resolution", type=int, default=128, help="sphere size fitted to (the bench's: 128)")
    ap.add_argument("--summarize", action="store_true", help="only print the summary of an existing run")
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
    envs = report_envmaps()
    scenes = [LitSphere(e) for e in envs]
    oracle_spheres = sphere_set(tuple(LitSphere(e, args.fit_resolution, FIT_LIGHTS) for e in envs))
    x_grid = rt.grid_features.astype(np.float32)
    rows = []
    for path in args.files:
        t0 = time.perf_counter()
        inp = latent_input(rt, path, scenes)
        name, mc, mu = inp.name, inp.mean_cos, inp.mu
        oracle = GenericRenders(inp.obs, FIT, spheres=oracle_spheres)
        x_bins = rt.features(*oracle.angles).astype(np.float32)
        pre_bins = head.pre5(x_bins, mu)
        # The numpy head must be the shipped decoder: a check on the oracle's bins.
        y_np = np.maximum(np.maximum(pre_bins + head.B[5], 0) @ head.W[6] + head.B[6], 0)
        y_rt = rt.decode_mapped(x_bins, np.asarray(mu, np.float32))
        assert np.max(np.abs(y_np - y_rt)) < 1e-3, np.max(np.abs(y_np - y_rt))
        if mc:
            ci, co = cos_terms(*oracle.angles)
            div_bins = np.clip(0.5 * (ci + co), 1e-3, None)[:, None]
        else:
            div_bins = np.ones((x_bins.shape[0], 1))
        pre_grid = head.pre5(x_grid, mu)
        gdiv = grid_mean_cos()[:, None] if mc else 1.0

        def score(params):
            return inp.score_valid(corrected_fr(head, pre_grid, params, conv, gdiv))

        print(f"  {name}: setup {time.perf_counter() - t0:.1f} s", file=sys.stderr, flush=True)
        target = Target(torch, oracle, pre_bins, div_bins, head, conv)
        row = {"name": name, "set": inp.set, "psnr": {"encoder": score({})}, "values": {},
               "fitted_psnr": {"encoder": target.psnrs({})}, "fit_seconds": {}}
        for fam in families:
            t1 = time.perf_counter()
            params, n = fit_family(torch, target, fam, args.iterations)
            row["fit_seconds"][fam] = round(time.perf_counter() - t1, 1)
            row["values"][fam] = n
            row["psnr"][fam] = score(params)
            row["fitted_psnr"][fam] = target.psnrs({k: torch.from_numpy(np.asarray(v)) for k, v in params.items()})
            print(f"  {name} {fam}: {row['fit_seconds'][fam]} s fit, {time.perf_counter() - t1:.1f} s with scoring",
                  file=sys.stderr, flush=True)
        row["seconds"] = round(time.perf_counter() - t0, 1)
        rows.append(row)
        print(f"{name} ({row['seconds']:.0f} s) " + "  ".join(
            f"{k} {'/'.join(f'{p:.2f}' for p in v)}" for k, v in row["psnr"].items()), flush=True)
        with open(out, "w") as f:
            json.dump({"protocol": "benchmarks/PROTOCOL.md, 128x128, 512 lights, full decode (every phi_d bin); "
                       f"fitted to the same three environments at {args.fit_resolution}x{args.fit_resolution}, "
                       f"{FIT_LIGHTS} lights; latent = the released encoder's",
                       "command": " ".join(["python"] + sys.argv), "envs": ["default", "grace", "uffizi"],
                       "rows": rows}, f, indent=1)
    summarize(rows)


def parse_families(text: str) -> list:
    families = [f for f in text.split(",") if f]
    for fam in families:
        if fam not in FAMILIES:
            sys.exit(f"--families: unknown family {fam!r} (known: {', '.join(FAMILIES)})")
    return families


def corrected_fr(head, pre, params, conv, div, plan=None) -> np.ndarray:
    """f_r of the corrected decoder at ``pre``'s points (interpolated by ``plan`` if given)."""
    y = head_numpy(head, pre, params)
    if plan is not None:
        y = plan.interpolate(y)
    offset = np.asarray(params.get("offset", 0.0), np.float64)
    return conv.unmap_values(y + offset) / div * np.exp(np.asarray(params.get("gain", 0.0), np.float64))


def head_numpy(head, pre, p):
    """evaluate_head in numpy float32 (the grid: a few hundred thousand points)."""
    b5 = head.B[5] + np.asarray(p.get("b5", 0.0), np.float32)
    W6 = head.W[6] + np.asarray(p.get("W6", 0.0), np.float32)
    b6 = head.B[6] + np.asarray(p.get("b6", 0.0), np.float32)
    return np.maximum(np.maximum(pre + b5, 0) @ W6 + b6, 0)


def evaluate_head(torch, head, pre, p, conv):
    """Mapped output (before the c6 offset) of the corrected last two layers (float32 inside, float64 out)."""
    b5 = torch.from_numpy(head.B[5])
    W6 = torch.from_numpy(head.W[6])
    b6 = torch.from_numpy(head.B[6])
    if "b5" in p:
        b5 = b5 + p["b5"].float()
    if "W6" in p:
        W6 = W6 + p["W6"].float()
        b6 = b6 + p["b6"].float()
    # In row chunks of 6.5 MB: glibc serves those from its heap and reuses them, where one (N, 400)
    # block would be a fresh mmap (page faults) at every evaluation.
    parts = [torch.relu(torch.relu(pre[s:s + 4096] + b5) @ W6 + b6) for s in range(0, pre.shape[0], 4096)]
    return (torch.cat(parts).double(),)


class Target:
    """The bench scenes' images at the oracle's bins as differentiable functions of f_r."""

    def __init__(self, torch, oracle, pre_bins, div_bins, head, conv):
        self.torch = torch
        self.pre = torch.from_numpy(pre_bins)  # float32: the (N, 400) part dominates the cost
        self.div = torch.from_numpy(np.asarray(div_bins, np.float64))
        self.head, self.conv = head, conv
        self._y = None
        self.spheres = []
        for s, pos in zip(oracle.spheres, oracle.pos):
            known = oracle.known[pos]
            pix = np.zeros(s.idx.size, np.int64)
            pix[s._starts] = 1
            pix = np.cumsum(pix) - 1  # run index = lit-pixel index
            self.spheres.append((torch.from_numpy(pos.astype(np.int64)),
                                 torch.from_numpy(np.where(known[:, None], s.coef, 0.0)),
                                 torch.from_numpy(pix), s._lit_pixels.size))
        self.refs, self.peaks = [], []
        for im, s in zip(oracle.ref_images, oracle.spheres):
            self.refs.append(torch.from_numpy(im[s._lit_pixels]))
            self.peaks.append(max(float(im.max()), 1e-12))
        self.n_pixels = [im.shape[0] for im in oracle.ref_images]

    def fr(self, p):
        torch = self.torch
        if "b5" in p or "W6" in p:
            y = evaluate_head(torch, self.head, self.pre, p, self.conv)[0]
        else:  # the decoder's own output: computed once
            if self._y is None:
                self._y = evaluate_head(torch, self.head, self.pre, {}, self.conv)[0]
            y = self._y
        if "offset" in p:
            y = y + p["offset"]
        v = self.conv.y_scale * torch.clamp(y, 0, 8.0)  # 8 mapped units: f_r ~ 1e4
        for _ in range(self.conv.log1p_times):
            v = torch.expm1(v)
        f = v / self.div
        if "gain" in p:
            f = f * torch.exp(p["gain"])
        return f

    def log_errors(self, p):
        """Per environment, log(MSE / peak^2) (= -0.1 ln 10 x the PSNR)."""
        torch = self.torch
        f = self.fr(p)
        out = []
        for (pos, coef, pix, n_lit), ref, peak, n_pix in zip(self.spheres, self.refs, self.peaks, self.n_pixels):
            img = torch.zeros((n_lit, 3), dtype=torch.float64).index_add_(0, pix, f[pos] * coef)
            # Unlit pixels render 0 on both sides: they count in the mean, not in the sum.
            out.append(torch.log(torch.sum((img - ref) ** 2) / (3 * n_pix * peak * peak)))
        return out

    def loss(self, p):
        return sum(self.log_errors(p))

    def psnrs(self, p) -> list:
        with self.torch.no_grad():
            return [round(-10 * float(e) / np.log(10), 3) for e in self.log_errors(p)]


def fit_family(torch, target: Target, fam: str, iterations: int):
    """Parameters of one family minimizing the oracle loss; (numpy params, value count)."""
    zeros = lambda *s: torch.zeros(s, dtype=torch.float64, requires_grad=True)  # noqa: E731
    p = {"gain": zeros(3), "offset": zeros(3)}
    basis = None
    if fam == "b5-K26+c6":
        q, _ = np.linalg.qr(np.random.default_rng(0).standard_normal((400, 26)))
        basis = torch.from_numpy(q)
        p["u"] = zeros(26)
    elif fam == "b5+c6":
        p["b5"] = zeros(400)
    elif fam == "head":
        p["b5"], p["W6"], p["b6"] = zeros(400), zeros(400, 3), zeros(3)
        del p["offset"]  # the output bias covers the offset
    elif fam != "c6":
        raise ValueError(f"unknown family {fam!r}")

    def expand(p):
        q = dict(p)
        if "u" in q:
            q["b5"] = basis @ q.pop("u")
        return q

    leaves = list(p.values())
    opt = torch.optim.LBFGS(leaves, lr=1.0, max_iter=iterations, history_size=20, line_search_fn="strong_wolfe",
                            tolerance_grad=1e-12, tolerance_change=1e-12)

    def closure():
        opt.zero_grad()
        loss = target.loss(expand(p))
        loss.backward()
        return loss

    opt.step(closure)
    with torch.no_grad():
        if fam == "b5-K26+c6":  # what a 64-byte entry would store: 32 float16 values
            for t in p.values():
                t.copy_(t.to(torch.float16).to(torch.float64))
        final = {k: v.detach().clone() for k, v in expand(p).items()}
    n = sum(int(t.numel()) for t in leaves)
    return {k: v.numpy() for k, v in final.items()}, n


def summarize(rows):
    print("mean gain over the encoder's latent (default / Grace / Uffizi), per set:")
    for st in ("nbrdf", "rgl"):
        sub = [r for r in rows if r["set"] == st]
        if not sub:
            continue
        for k in [k for k in sub[0]["psnr"] if k != "encoder"]:
            g = np.mean([np.array(r["psnr"][k]) - np.array(r["psnr"]["encoder"]) for r in sub], axis=0)
            print(f"  {st:5s} {k:10s} ({sub[0]['values'][k]:4d} values) n={len(sub)} "
                  + " / ".join(f"{x:+.2f}" for x in g))


if __name__ == "__main__":
    main()
