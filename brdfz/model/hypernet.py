"""The hyperNet of Zheng et al. (2021), Sec. 6.2: latent z -> all weights of a per-BRDF mainNet.

    z (d) --normalize--> MLP d -> 256 -> 256 -> P,   params = base + scale * head(trunk(z))

``base`` is a learned mainNet (the network of an "average" material), ``scale`` a fixed
per-parameter factor (the He standard deviation of each weight's layer, 0.1 for biases) so that
the head's outputs are all O(1) whatever the layer; the head starts small, so the initial output
is ``base`` for every z: a sensible, live mainNet from the first step. The z normalization and
the base/scale are folded into the first and last dense layers on export, so ``hypernet.onnx``
is a plain MLP (``z [1, d] -> params [1, P]``, parameters in the storage order of
``brdfz.runtime.mainnet``: W1 row-major (in, out), b1, W2, b2, ...).

Post-training by distillation (:func:`distill`) from the NP decoder g: each step draws latents
from the training set's latent distribution (a third each: training latents as they are, samples
of a Gaussian fitted to them, and random convex mixes of two training latents), draws features x
(half at MERL bin centres, half uniform in the feature box above the horizon), and minimizes the
mapped-domain MSE between the batched mainNet(x; hyperNet(z)) and the teacher g(x, z). Only the
teacher runs under bf16 autocast (optional); the student is float32.
"""

from __future__ import annotations

import json
import math
import os
import sys
import time
from dataclasses import asdict, dataclass

import numpy as np
import torch
from torch import nn

from ..mainnet import DEFAULT_WIDTHS, flatten_layers, init_layers, layer_shapes, param_count
from ..runtime.mainnet.sampling import uniform_features
from .np import mlp


@dataclass
class DistillConfig:
    steps: int = 2000
    batch_latents: int = 16  # latents per step
    n_points: int = 1024  # feature points per latent per step
    lr: float = 1e-3  # peak Adam learning rate (warm-up, cosine decay to lr * min_lr_ratio)
    warmup: int = 100
    min_lr_ratio: float = 0.05
    grid_fraction: float = 0.5  # fraction of points at MERL bin centres (the rest uniform)
    clip_grad: float = 1.0
    seed: int = 0
    precision: str = "bf16"  # teacher autocast: "bf16" or "fp32"
    log_every: int = 50
    ckpt_every: int = 250
    hidden: tuple = (256, 256)
    widths: tuple = DEFAULT_WIDTHS

    def to_dict(self) -> dict:
        return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()}


class HyperNet(nn.Module):
    def __init__(self, latent_dim: int, widths=DEFAULT_WIDTHS, hidden=(256, 256), seed: int = 0):
        super().__init__()
        self.latent_dim = int(latent_dim)
        self.widths = tuple(int(w) for w in widths)
        self.hidden = tuple(int(h) for h in hidden)
        self.n_params = param_count(self.widths)
        g = torch.Generator().manual_seed(seed)
        self.trunk = mlp((self.latent_dim, *self.hidden), final_relu=True)
        self.head = nn.Linear(self.hidden[-1], self.n_params)
        with torch.no_grad():
            for m in list(self.trunk) + [self.head]:
                if isinstance(m, nn.Linear):
                    bound = 1.0 / math.sqrt(m.in_features)
                    m.weight.uniform_(-bound, bound, generator=g)
                    m.bias.zero_()
            self.head.weight.mul_(0.05)
        self.base = nn.Parameter(torch.from_numpy(flatten_layers(init_layers(self.widths, seed))))
        scale = []
        for (a, b), _ in layer_shapes(self.widths):
            scale += [math.sqrt(2.0 / a)] * (a * b) + [0.1] * b
        self.register_buffer("scale", torch.tensor(scale, dtype=torch.float32))
        self.register_buffer("z_mean", torch.zeros(self.latent_dim))
        self.register_buffer("z_std", torch.ones(self.latent_dim))

    def config(self) -> dict:
        return {"latent_dim": self.latent_dim, "widths": list(self.widths), "hidden": list(self.hidden)}

    def set_latent_stats(self, latents: np.ndarray) -> None:
        lat = np.asarray(latents, np.float64)
        with torch.no_grad():
            self.z_mean.copy_(torch.from_numpy(lat.mean(0)).float())
            self.z_std.copy_(torch.from_numpy(np.maximum(lat.std(0), 1e-3)).float())

    def forward(self, z: torch.Tensor) -> torch.Tensor:
        """z (B, d) -> flat mainNet parameters (B, P)."""
        u = (z - self.z_mean) / self.z_std
        return self.base + self.scale * self.head(self.trunk(u))

    def folded_layers(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """Dense (W (in, out), b) layers computing forward() with normalization and base folded in."""
        lin = [m for m in self.trunk if isinstance(m, nn.Linear)] + [self.head]
        layers = [(m.weight.detach().double().numpy().T.copy(), m.bias.detach().double().numpy().copy())
                  for m in lin]
        mean, std = self.z_mean.double().numpy(), self.z_std.double().numpy()
        W0, b0 = layers[0]
        layers[0] = (W0 / std[:, None], b0 - (mean / std) @ W0)
        scale, base = self.scale.double().numpy(), self.base.detach().double().numpy()
        Wh, bh = layers[-1]
        layers[-1] = (Wh * scale[None, :], bh * scale + base)
        return [(W.astype(np.float32), b.astype(np.float32)) for W, b in layers]


def mainnet_forward(params: torch.Tensor, x: torch.Tensor, widths=DEFAULT_WIDTHS) -> torch.Tensor:
    """Batched mainNet: params (B, P), x (B, N, 4) -> mapped y (B, N, 3), ReLU on every layer."""
    B = params.shape[0]
    pos, h = 0, x
    for (a, b), _ in layer_shapes(widths):
        W = params[:, pos:pos + a * b].reshape(B, a, b)
        pos += a * b
        bias = params[:, pos:pos + b]
        pos += b
        h = torch.relu(torch.baddbmm(bias.unsqueeze(1), h, W))
    return h


# ------------------------------------------------------------------------------------ sampling


class LatentSampler:
    """Latents like the training set's: as they are, Gaussian-fitted, and convex pair mixes."""

    def __init__(self, latents: np.ndarray):
        lat = np.asarray(latents, np.float64)
        if lat.ndim != 2 or lat.shape[0] < 1:
            raise ValueError("latents must be (M, d) with M >= 1")
        self.latents = lat
        self.mean = lat.mean(0)
        d = lat.shape[1]
        cov = np.cov(lat.T) if lat.shape[0] > 1 else np.zeros((d, d))
        cov = np.atleast_2d(cov)
        ridge = 1e-6 + 1e-3 * float(np.mean(np.diag(cov)) if cov.size else 0.0)
        self.chol = np.linalg.cholesky(cov + ridge * np.eye(d))

    def sample(self, rng: np.random.Generator, n: int) -> np.ndarray:
        m, d = self.latents.shape
        kind = rng.integers(0, 3, n)
        out = np.empty((n, d))
        a = rng.integers(0, m, n)
        b = rng.integers(0, m, n)
        t = rng.random(n)[:, None]
        g = self.mean + rng.standard_normal((n, d)) @ self.chol.T
        out[:] = self.latents[a]
        out[kind == 1] = g[kind == 1]
        mix = (1 - t) * self.latents[a] + t * self.latents[b]
        out[kind == 2] = mix[kind == 2]
        return out.astype(np.float32)


def sample_features(rng: np.random.Generator, b: int, n: int, grid_fraction: float) -> np.ndarray:
    from ..runtime.grid import merl_grid_features

    grid = merl_grid_features()
    ng = int(round(grid_fraction * n))
    x = np.empty((b, n, 4), np.float32)
    if ng:
        x[:, :ng] = grid[rng.integers(0, grid.shape[0], (b, ng))]
    if n - ng:
        x[:, ng:] = uniform_features(rng, b * (n - ng)).reshape(b, n - ng, 4)
    return x


# ------------------------------------------------------------------------------ training latents


@torch.no_grad()
def training_latents(np_model, files, n_points: int = 16384, seed: int = 0, log=None):
    """Encoder means of each training file, from a fixed random subset of its observations.

    Returns (latents (M, d) float32, names). Files are loaded one at a time (bounded memory).
    """
    from .data import load_material

    log = log or (lambda s: None)
    np_model = np_model.eval()
    lat, names = [], []
    t0 = time.perf_counter()
    for k, f in enumerate(files):
        m = load_material(f)
        rng = np.random.default_rng([seed, 31337, k])
        idx = rng.choice(m.x.shape[0], size=min(n_points, m.x.shape[0]), replace=False)
        mu, _ = np_model.encode(torch.from_numpy(m.x[idx])[None], torch.from_numpy(m.y[idx])[None])
        lat.append(mu[0].float().numpy())
        names.append(m.name)
        if (k + 1) % 10 == 0 or k + 1 == len(files):
            log(f"encoded {k + 1}/{len(files)} training materials ({time.perf_counter() - t0:.1f} s)")
    return np.stack(lat).astype(np.float32), names


# -------------------------------------------------------------------------------- distillation


def _lr_at(cfg: DistillConfig, step: int) -> float:
    if step < cfg.warmup:
        return cfg.lr * (step + 1) / cfg.warmup
    t = (step - cfg.warmup) / max(1, cfg.steps - cfg.warmup)
    return cfg.lr * (cfg.min_lr_ratio + (1 - cfg.min_lr_ratio) * 0.5 * (1 + math.cos(math.pi * min(t, 1.0))))


def _teacher(np_model, x: np.ndarray, z: np.ndarray, precision: str, to_model_features=None) -> torch.Tensor:
    """The decoder's mapped values at mainNet features x (B, N, 4), converted to the model's own features."""
    if to_model_features is not None:
        x = to_model_features(x.reshape(-1, x.shape[-1])).reshape(x.shape[:-1] + (-1,))
    with torch.no_grad(), torch.autocast("cpu", dtype=torch.bfloat16, enabled=precision == "bf16"):
        return np_model.decode(torch.from_numpy(np.ascontiguousarray(x, np.float32)), torch.from_numpy(z)).float()


def feature_converter(conventions):
    """mainNet features (brdfz.mainnet) -> a model's own features, or None when they are the same."""
    from ..conventions import BRDFZ_NP7, Conventions

    if conventions.features == Conventions.from_manifest({"conventions": BRDFZ_NP7}).features:
        return None

    def convert(x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, np.float64)
        th = np.clip(x[:, 0], 0, None) ** 2 * (np.pi / 2)
        td = x[:, 1] * (np.pi / 2)
        pd = np.mod(0.5 * np.arctan2(x[:, 2], x[:, 3]), np.pi)
        return conventions.angle_features(th, td, pd)

    return convert


def save_hypernet_checkpoint(path: str, hyper: HyperNet, opt, step: int, cfg: DistillConfig,
                             history: list, latents: np.ndarray, extra: dict | None = None) -> None:
    tmp = path + ".tmp"
    torch.save({"hyper": hyper.state_dict(), "hyper_config": hyper.config(), "opt": opt.state_dict(),
                "step": step, "config": cfg.to_dict(), "history": history,
                "latents": np.asarray(latents, np.float32), "extra": extra or {}}, tmp)
    os.replace(tmp, path)


def hypernet_from_checkpoint(ck) -> HyperNet:
    c = ck["hyper_config"]
    hyper = HyperNet(c["latent_dim"], tuple(c["widths"]), tuple(c["hidden"]))
    hyper.load_state_dict(ck["hyper"])
    return hyper.eval()


def distill(np_model, latents: np.ndarray, cfg: DistillConfig | None = None, checkpoint: str | None = None,
            resume: bool = False, log=None, extra: dict | None = None, to_model_features=None, **overrides):
    """Distill the decoder of ``np_model`` into a HyperNet. Returns (hyper, history).

    ``latents`` (M, d): latents of the training materials (:func:`training_latents`). Keyword
    ``overrides`` set DistillConfig fields (``steps=...``). With ``checkpoint``, the state is saved
    there every ``ckpt_every`` steps and at the end; ``resume`` continues from it.
    history: one record per log step with the step's loss and a fixed validation MSE.
    """
    cfg = cfg or DistillConfig()
    for k, v in overrides.items():
        if not hasattr(cfg, k):
            raise TypeError(f"unknown distillation setting {k!r}")
        setattr(cfg, k, tuple(v) if isinstance(v, list) else v)
    log = log or (lambda s: print(s, file=sys.stderr, flush=True))
    np_model = np_model.eval()
    for p in np_model.parameters():
        p.requires_grad_(False)
    latents = np.asarray(latents, np.float32)
    torch.manual_seed(cfg.seed)
    hyper = HyperNet(latents.shape[1], cfg.widths, cfg.hidden, seed=cfg.seed)
    hyper.set_latent_stats(latents)
    sampler = LatentSampler(latents)

    # Fixed validation set: the training latents themselves (up to 16), at fixed points, fp32 teacher.
    vrng = np.random.default_rng([cfg.seed, 999])
    vz = latents[vrng.choice(latents.shape[0], size=min(16, latents.shape[0]), replace=False)]
    vx = sample_features(vrng, vz.shape[0], 1024, cfg.grid_fraction)
    vy = _teacher(np_model, vx, vz, "fp32", to_model_features)
    with torch.no_grad():  # start from a mainNet that outputs the mean teacher value
        hyper.base.data[-hyper.widths[-1]:] = vy.mean(dim=(0, 1)).clamp_min(0.05)

    opt = torch.optim.Adam(hyper.parameters(), lr=cfg.lr)
    start, history = 0, []
    if resume and checkpoint and os.path.exists(checkpoint):
        ck = torch.load(checkpoint, map_location="cpu", weights_only=False)
        hyper.load_state_dict(ck["hyper"])
        opt.load_state_dict(ck["opt"])
        start, history = int(ck["step"]), list(ck["history"])
        log(f"resumed from {checkpoint} at step {start}")

    def val_mse() -> float:
        with torch.no_grad():
            return float(((mainnet_forward(hyper(torch.from_numpy(vz)), torch.from_numpy(vx), hyper.widths)
                           - vy) ** 2).mean())

    if start == 0:
        history.append({"step": 0, "val_mse": val_mse()})
        log(f"distill: {latents.shape[0]} training latents, {hyper.n_params} mainNet parameters, "
            f"val_mse={history[0]['val_mse']:.4g} at the start")
    t_last, t_teacher = time.perf_counter(), 0.0
    hyper.train()
    for step in range(start, cfg.steps):
        rng = np.random.default_rng([cfg.seed, step])
        z = sampler.sample(rng, cfg.batch_latents)
        x = sample_features(rng, cfg.batch_latents, cfg.n_points, cfg.grid_fraction)
        tt = time.perf_counter()
        y = _teacher(np_model, x, z, cfg.precision, to_model_features)
        t_teacher += time.perf_counter() - tt
        for g in opt.param_groups:
            g["lr"] = _lr_at(cfg, step)
        pred = mainnet_forward(hyper(torch.from_numpy(z)), torch.from_numpy(x), hyper.widths)
        loss = ((pred - y) ** 2).mean()
        opt.zero_grad(set_to_none=True)
        loss.backward()
        if cfg.clip_grad:
            torch.nn.utils.clip_grad_norm_(hyper.parameters(), cfg.clip_grad)
        opt.step()
        done = step + 1
        if done % cfg.log_every == 0 or done == cfg.steps:
            now = time.perf_counter()
            rec = {"step": done, "loss": float(loss.detach()), "val_mse": val_mse(), "lr": _lr_at(cfg, step),
                   "s_per_step": (now - t_last) / cfg.log_every, "teacher_fraction": t_teacher / (now - t_last)}
            history.append(rec)
            log(" ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}" for k, v in rec.items()))
            t_last, t_teacher = time.perf_counter(), 0.0
        if checkpoint and (done % cfg.ckpt_every == 0 or done == cfg.steps):
            save_hypernet_checkpoint(checkpoint, hyper, opt, done, cfg, history, latents, extra)
    return hyper.eval(), history


# --------------------------------------------------------------------------------------- export


def hypernet_onnx(hyper: HyperNet) -> bytes:
    from .export import mlp_onnx

    return mlp_onnx(hyper.folded_layers(), "hypernet", "z", "params", final_relu=False,
                    doc=f"brdfz hyperNet: latent z -> mainNet parameters, widths "
                        f"{'-'.join(map(str, hyper.widths))}, order W1 b1 W2 b2 ... (W row-major (in, out))")


def export_hypernet(hyper: HyperNet, model_folder: str, decoder_sha256: str | None = None,
                    extra: dict | None = None) -> dict:
    """Write ``hypernet.onnx`` into a model folder and record it in its ``model.json``.

    The manifest is read, updated and rewritten: ``files.hypernet`` and a ``mainnet`` section
    (widths, parameter count, hyperNet hash, and the decoder hash it was distilled from; the
    runtime refuses a hyperNet distilled from another decoder). Other keys are kept.
    """
    import hashlib

    from .export import _write

    manifest_path = os.path.join(model_folder, "model.json")
    try:
        with open(manifest_path) as f:
            manifest = json.load(f)
    except (OSError, ValueError) as e:
        from ..errors import ModelError

        raise ModelError(f"cannot read the model manifest: {e}", manifest_path) from None
    data = hypernet_onnx(hyper)
    _write(os.path.join(model_folder, "hypernet.onnx"), data)
    section = {"widths": list(hyper.widths), "params": hyper.n_params, "latent_dim": hyper.latent_dim,
               "hidden": list(hyper.hidden), "hypernet_sha256": hashlib.sha256(data).hexdigest(),
               "decoder_sha256": decoder_sha256 or manifest.get("decoder_sha256"),
               "definition": "relu(h @ W + b) on every layer, x = angle features, output = mapped y"}
    section.update(extra or {})
    manifest["mainnet"] = section
    manifest.setdefault("files", {})["hypernet"] = "hypernet.onnx"
    _write(manifest_path, (json.dumps(manifest, indent=2, sort_keys=True) + "\n").encode())
    return manifest
