"""Training loop: single process, or several under ``torchrun`` (DistributedDataParallel, gloo/nccl).

Each step draws one global batch from (seed, step); rank r of W takes materials r, r+W, ... and
DDP averages gradients, so the update equals the single-process update of the same global batch.
"""

from __future__ import annotations

import json
import math
import os
import sys
import time
from dataclasses import asdict, dataclass, field

import numpy as np
import torch

from .data import PointSampler, load_material
from .np import NeuralProcess, NPConfig


@dataclass
class TrainConfig:
    steps: int = 20000
    batch_materials: int = 16  # materials per step (the paper: 16)
    n_targets: int = 2048  # target points per material per step (the paper: 16,200)
    lr: float = 5e-4  # peak Adam learning rate (the paper: 1e-4 constant over 40k steps)
    warmup: int = 200
    min_lr_ratio: float = 0.05  # cosine decay to lr * min_lr_ratio at the last step
    seed: int = 0
    device: str = "cpu"
    precision: str = "bf16"  # "bf16" autocast (CPU AMX / CUDA) or "fp32"
    log_every: int = 50
    val_every: int = 500
    ckpt_every: int = 500
    n_val_points: int = 4096
    model: NPConfig = field(default_factory=NPConfig)
    # The model's conventions (brdfz.conventions; None = brdfz's own): a run started from the
    # released model keeps its feature map and full-grid encoder input, so its export reads the same.
    conventions: dict | None = None
    # Manifest keys of the model a run started from that its export carries on (table decode
    # settings, latent statistics) and that model's name: an adapted model keeps its provenance.
    model_extras: dict | None = None

    def to_dict(self):
        d = asdict(self)
        d["model"] = self.model.to_dict()
        return d


def lr_at(cfg: TrainConfig, step: int) -> float:
    if step < cfg.warmup:
        return cfg.lr * (step + 1) / cfg.warmup
    t = (step - cfg.warmup) / max(1, cfg.steps - cfg.warmup)
    return cfg.lr * (cfg.min_lr_ratio + (1 - cfg.min_lr_ratio) * 0.5 * (1 + math.cos(math.pi * min(t, 1.0))))


def _dist():
    import torch.distributed as dist

    if int(os.environ.get("WORLD_SIZE", "1")) > 1 and not dist.is_initialized():
        backend = "nccl" if torch.cuda.is_available() and os.environ.get("BRDFZ_BACKEND") != "gloo" else "gloo"
        dist.init_process_group(backend)
    if dist.is_available() and dist.is_initialized():
        return dist.get_rank(), dist.get_world_size()
    return 0, 1


def mapped_psnr(y_hat: np.ndarray, y: np.ndarray) -> float:
    mse = float(np.mean((y_hat - y) ** 2))
    peak = float(np.max(y))
    return float("inf") if mse == 0 else 10 * math.log10(peak * peak / mse)


@torch.no_grad()
def validate(model: NeuralProcess, val_sets, device) -> float:
    """Mean mapped-domain PSNR: encode from one random point set, decode another (fixed seeds)."""
    model.eval()
    scores = []
    for ctx_x, ctx_y, tgt_x, tgt_y in val_sets:
        mu, _ = model.encode(torch.from_numpy(ctx_x)[None].to(device), torch.from_numpy(ctx_y)[None].to(device))
        y_hat = model.decode(torch.from_numpy(tgt_x)[None].to(device), mu)[0].float().cpu().numpy()
        scores.append(mapped_psnr(y_hat, tgt_y))
    model.train()
    return float(np.mean(scores)) if scores else float("nan")


def make_val_sets(materials, n_points: int, seed: int):
    out = []
    for k, m in enumerate(materials):
        rng = np.random.default_rng([seed, 1_000_003, k])
        a = rng.integers(0, m.x.shape[0], n_points)
        b = rng.integers(0, m.x.shape[0], n_points)
        out.append((m.x[a], m.y[a], m.x[b], m.y[b]))
    return out


def save_checkpoint(path: str, model, opt, step: int, cfg: TrainConfig, history: list):
    tmp = path + ".tmp"
    torch.save({"model": model.state_dict(), "opt": opt.state_dict(), "step": step,
                "config": cfg.to_dict(), "history": history}, tmp)
    os.replace(tmp, path)


def load_checkpoint(path: str):
    return torch.load(path, map_location="cpu", weights_only=False)


def model_from_checkpoint(ckpt) -> NeuralProcess:
    model = NeuralProcess(NPConfig.from_dict(ckpt["config"]["model"]))
    model.load_state_dict(ckpt["model"])
    return model.eval()


def train(cfg: TrainConfig, files, out_dir: str, val_files=(), resume: bool = False, log=None,
          materials=None, stop_at: int | None = None, init_state: dict | None = None):
    """Train and write ``out_dir/checkpoint.pt`` (+ ``log.jsonl``). Returns the final model.

    ``stop_at`` ends this run early at that step (checkpointed) without changing the schedule,
    so that ``resume`` continues exactly where an interruption left off. ``init_state`` (a model
    state dict of the same config) replaces the random initialization: a warm start with a fresh
    optimizer and schedule; a resumed checkpoint takes precedence over it.
    """
    rank, world = _dist()
    if cfg.batch_materials % world:
        raise ValueError(f"batch_materials={cfg.batch_materials} is not divisible by world size {world}")
    log = log or (lambda s: print(s, file=sys.stderr, flush=True))
    say = log if rank == 0 else (lambda s: None)
    device = torch.device(cfg.device)
    torch.manual_seed(cfg.seed)
    os.makedirs(out_dir, exist_ok=True)
    ckpt_path = os.path.join(out_dir, "checkpoint.pt")

    t0 = time.perf_counter()
    conv = None
    if cfg.conventions is not None:
        from ..conventions import Conventions

        conv = Conventions.from_manifest({"conventions": cfg.conventions})
    materials = materials if materials is not None else [load_material(f, conv) for f in files]
    val = make_val_sets([load_material(f, conv) for f in val_files], cfg.n_val_points, cfg.seed)
    say(f"loaded {len(materials)} training and {len(val)} validation materials in "
        f"{time.perf_counter() - t0:.1f} s ({sum(m.x.shape[0] for m in materials):,} points)")
    sampler = PointSampler(materials, cfg.seed)

    model = NeuralProcess(cfg.model).to(device)
    if init_state is not None:
        model.load_state_dict(init_state)
    opt = torch.optim.Adam(model.parameters(), lr=cfg.lr)
    start, history = 0, []
    if resume and os.path.exists(ckpt_path):
        ck = load_checkpoint(ckpt_path)
        model.load_state_dict(ck["model"])
        opt.load_state_dict(ck["opt"])
        start, history = ck["step"], ck["history"]
        say(f"resumed from {ckpt_path} at step {start}")
    ddp = model
    if world > 1:
        from torch.nn.parallel import DistributedDataParallel

        ddp = DistributedDataParallel(model)
    autocast = torch.autocast(device.type, dtype=torch.bfloat16, enabled=cfg.precision == "bf16")

    t_last, pts, t_data = time.perf_counter(), 0, 0.0
    end = min(cfg.steps, stop_at or cfg.steps)
    for step in range(start, end):
        td = time.perf_counter()
        which, x, y, n_ctx = sampler.batch(step, cfg.batch_materials, cfg.n_targets)
        noise = torch.from_numpy(np.random.default_rng([cfg.seed, step, 7]).standard_normal(
            (cfg.batch_materials, cfg.model.latent_dim)).astype(np.float32))
        sl = slice(rank, None, world)
        xb = torch.from_numpy(x[sl]).to(device)
        yb = torch.from_numpy(y[sl]).to(device)
        t_data += time.perf_counter() - td
        for g in opt.param_groups:
            g["lr"] = lr_at(cfg, step)
        with autocast:
            loss, metrics = ddp(xb, yb, n_ctx, noise[sl].to(device))  # forward() is the ELBO
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        pts += cfg.batch_materials * cfg.n_targets
        done = step + 1
        if done % cfg.log_every == 0 or done == cfg.steps:
            now = time.perf_counter()
            rec = {"step": done, "loss": float(loss.detach()), "mse": float(metrics["mse"]), "kl": float(metrics["kl"]),
                   "lr": lr_at(cfg, step), "s_per_step": (now - t_last) / cfg.log_every * 1.0,
                   "points_per_s": pts / (now - t_last), "data_fraction": t_data / (now - t_last)}
            if val and (done % cfg.val_every == 0 or done == cfg.steps):
                rec["val_psnr_mapped"] = validate(model, val, device)
            history.append(rec)
            say(" ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}" for k, v in rec.items()))
            if rank == 0:
                with open(os.path.join(out_dir, "log.jsonl"), "a") as f:
                    f.write(json.dumps(rec) + "\n")
            t_last, pts, t_data = time.perf_counter(), 0, 0.0
        if rank == 0 and (done % cfg.ckpt_every == 0 or done == end):
            save_checkpoint(ckpt_path, model, opt, done, cfg, history)
    return model
