"""``brdfz train-hypernet``: distill the NP decoder into a hyperNet and ship it with the model.

Needs the optional torch extra (torch, onnx); the imports stay inside the command so that the
base package imports without them.
"""

from __future__ import annotations

import os

import click


def register(cli: click.Group) -> None:
    cli.add_command(train_hypernet)


@click.command("train-hypernet")
@click.argument("checkpoint", type=click.Path(exists=True))
@click.argument("inputs", nargs=-1)
@click.option("--model-dir", default=None, type=click.Path(exists=True, file_okay=False),
              help="Model folder exported from CHECKPOINT (brdfz export-model); gets hypernet.onnx. "
                   "Default: CHECKPOINT itself when it is a model folder.")
@click.option("--latents", "latents_npz", default=None, type=click.Path(exists=True, dir_okay=False),
              help="Training latents from an npz (array `latents`, (M, d) or (M, 2, d) = [mean, log-variance]) "
                   "instead of encoding INPUTS; e.g. the released model's own latents.")
@click.option("--steps", type=click.IntRange(1), default=2000, show_default=True)
@click.option("--batch-latents", type=click.IntRange(1), default=16, show_default=True,
              help="Latents per step.")
@click.option("--points", "n_points", type=click.IntRange(1), default=1024, show_default=True,
              help="Feature points per latent per step.")
@click.option("--lr", type=float, default=1e-3, show_default=True)
@click.option("--hidden", type=click.IntRange(8), default=256, show_default=True, help="hyperNet hidden width.")
@click.option("--hidden-layers", type=click.IntRange(1), default=2, show_default=True)
@click.option("--latent-points", type=click.IntRange(16), default=16384, show_default=True,
              help="Observations per training material used to encode its latent.")
@click.option("--exclude", multiple=True, help="Material names to leave out (repeatable).")
@click.option("--exclude-held-out", is_flag=True, help="Leave out the fixed held-out split.")
@click.option("--seed", type=int, default=0, show_default=True)
@click.option("--precision", type=click.Choice(["bf16", "fp32"]), default="bf16", show_default=True,
              help="Teacher (decoder) autocast; the hyperNet always trains in float32.")
@click.option("--log-every", type=click.IntRange(1), default=50, show_default=True)
@click.option("--ckpt-every", type=click.IntRange(1), default=250, show_default=True)
@click.option("--out", "hyper_ckpt", type=click.Path(dir_okay=False), default=None,
              help="hyperNet checkpoint [default: hypernet.pt next to CHECKPOINT].")
@click.option("--resume", is_flag=True, help="Continue from the hyperNet checkpoint.")
def train_hypernet(checkpoint, inputs, model_dir, latents_npz, steps, batch_latents, n_points, lr, hidden, hidden_layers,
                   latent_points, exclude, exclude_held_out, seed, precision, log_every, ckpt_every, hyper_ckpt,
                   resume):
    """Distill the decoder of CHECKPOINT into a hyperNet (latent -> mainNet weights), export it.

    CHECKPOINT is a training checkpoint or a model folder (e.g. brdfz/models/npbrdf). INPUTS are the
    training .binary/.bsdf files or folders: their latents define the latent distribution sampled
    during distillation (or give --latents). Writes MODEL_DIR/hypernet.onnx and records it in
    MODEL_DIR/model.json (needed by `brdfz encode --mode mainnet`).
    """
    from ..errors import BrdfzError

    try:
        import torch
    except ImportError:
        raise BrdfzError("train-hypernet needs torch: pip install 'brdfz[train]'") from None
    import hashlib
    import json
    import sys

    import numpy as np

    from ..corpus.split import HELD_OUT
    from ..model.data import list_inputs
    from ..model.export import decoder_onnx
    from ..model.hypernet import DistillConfig, distill, export_hypernet, training_latents
    from ..model.train import load_checkpoint, model_from_checkpoint

    def say(s):
        print(s, file=sys.stderr, flush=True)

    from_folder = os.path.isdir(checkpoint)
    model_dir = model_dir or (checkpoint if from_folder else None)
    if model_dir is None:
        raise click.UsageError("--model-dir is required when CHECKPOINT is a checkpoint file")
    if not inputs and not latents_npz:
        raise click.UsageError("give INPUTS (training files) or --latents")
    hyper_ckpt = hyper_ckpt or (os.path.join(os.path.abspath(checkpoint), "hypernet.pt") if from_folder
                                else os.path.join(os.path.dirname(os.path.abspath(checkpoint)), "hypernet.pt"))
    if os.path.exists(hyper_ckpt) and not resume:
        raise BrdfzError("holds a hyperNet checkpoint: use --resume to continue or --out elsewhere", hyper_ckpt)
    try:
        with open(os.path.join(model_dir, "model.json")) as f:
            manifest = json.load(f)
    except (OSError, ValueError) as e:
        raise BrdfzError(f"not a model folder: {e}", model_dir) from None
    from ..conventions import Conventions
    from ..model.export import model_from_folder
    from ..model.hypernet import feature_converter

    if from_folder:
        np_model = model_from_folder(checkpoint)
        with open(os.path.join(checkpoint, manifest["files"]["decoder"]), "rb") as f:
            sha = hashlib.sha256(f.read()).hexdigest()
    else:
        np_model = model_from_checkpoint(load_checkpoint(checkpoint))
        sha = hashlib.sha256(decoder_onnx(np_model)).hexdigest()
    if manifest.get("decoder_sha256") != sha:
        raise BrdfzError(f"was not exported from {checkpoint} (decoder hashes differ): run brdfz export-model "
                         "first", model_dir)
    to_model_features = feature_converter(Conventions.from_manifest(manifest, model_dir))

    latents = None
    if resume and os.path.exists(hyper_ckpt):
        ck = torch.load(hyper_ckpt, map_location="cpu", weights_only=False)
        latents = np.asarray(ck["latents"], np.float32)
        say(f"resuming: {latents.shape[0]} training latents from {hyper_ckpt}")
    if latents is None and latents_npz:
        try:
            with np.load(latents_npz) as z:
                lat = np.asarray(z["latents"], np.float32)
        except (OSError, ValueError, KeyError) as e:
            raise BrdfzError(f"no readable `latents` array ({e})", latents_npz) from None
        latents = lat[:, 0] if lat.ndim == 3 else lat
        if latents.ndim != 2 or latents.shape[1] != np_model.cfg.latent_dim or not np.all(np.isfinite(latents)):
            raise BrdfzError(f"latents of shape {lat.shape} do not fit a {np_model.cfg.latent_dim}-D model", latents_npz)
        say(f"{latents.shape[0]} training latents from {latents_npz}")
    if latents is None:
        excluded = set(exclude) | (set(HELD_OUT) if exclude_held_out else set())
        files = list_inputs(inputs, exclude=excluded)
        if not files:
            raise BrdfzError("no training files (.binary/.bsdf) among the inputs")
        latents, _names = training_latents(np_model, files, n_points=latent_points, seed=seed, log=say)
    cfg = DistillConfig(steps=steps, batch_latents=batch_latents, n_points=n_points, lr=lr, seed=seed,
                        precision=precision, log_every=log_every, ckpt_every=ckpt_every,
                        hidden=(hidden,) * hidden_layers)
    hyper, history = distill(np_model, latents, cfg, checkpoint=hyper_ckpt, resume=resume, log=say,
                             to_model_features=to_model_features)
    last = history[-1] if history else {}
    man = export_hypernet(hyper, model_dir, decoder_sha256=sha, extra={
        "distill_steps": steps, "distill_val_mse": last.get("val_mse"), "training_latents": int(latents.shape[0])})
    say(f"{model_dir}: hypernet.onnx ({hyper.n_params} mainNet parameters, widths "
        f"{'-'.join(map(str, hyper.widths))}), val_mse={last.get('val_mse', float('nan')):.4g}; "
        f"sha256 {man['mainnet']['hypernet_sha256'][:16]}...")
