"""``brdfz train`` and ``brdfz export-model`` (need the optional torch extra)."""

from __future__ import annotations

import os

import click

from .common import force_option


def register(cli: click.Group) -> None:
    cli.add_command(train)
    cli.add_command(export_model_cmd)


def _need_torch():
    try:
        import torch  # noqa: F401
    except ImportError:
        from ..errors import BrdfzError

        raise BrdfzError("training needs torch: pip install 'brdfz[train]'") from None


@click.command()
@click.argument("inputs", nargs=-1, required=True)
@click.option("-o", "--out-dir", required=True, type=click.Path(file_okay=False),
              help="Run folder: checkpoint.pt, log.jsonl.")
@click.option("--val", "val_inputs", multiple=True, help="Validation files/folders (monitoring only).")
@click.option("--exclude", multiple=True, help="Material names to leave out (repeatable).")
@click.option("--exclude-held-out", is_flag=True, help="Leave out the fixed held-out split.")
@click.option("--steps", type=click.IntRange(1), default=20000, show_default=True)
@click.option("--batch", "batch_materials", type=click.IntRange(1), default=16, show_default=True,
              help="Materials per step.")
@click.option("--targets", "n_targets", type=click.IntRange(2), default=2048, show_default=True,
              help="Target points per material per step.")
@click.option("--lr", type=float, default=5e-4, show_default=True)
@click.option("--latent-dim", type=click.IntRange(1, 64), default=7, show_default=True)
@click.option("--dec-width", type=click.IntRange(8), default=400, show_default=True)
@click.option("--dec-depth", type=click.IntRange(1), default=6, show_default=True)
@click.option("--seed", type=int, default=0, show_default=True)
@click.option("--device", type=click.Choice(["cpu", "cuda"]), default="cpu", show_default=True)
@click.option("--precision", type=click.Choice(["bf16", "fp32"]), default="bf16", show_default=True)
@click.option("--log-every", type=click.IntRange(1), default=50, show_default=True)
@click.option("--val-every", type=click.IntRange(1), default=500, show_default=True)
@click.option("--ckpt-every", type=click.IntRange(1), default=500, show_default=True)
@click.option("--resume", is_flag=True, help="Continue from OUT_DIR/checkpoint.pt.")
@click.option("--stop-at", type=click.IntRange(1), default=None,
              help="End this run at that step (checkpointed; the schedule still spans --steps).")
@click.option("--init-from", type=click.Path(exists=True),
              help="Start from these weights (a checkpoint.pt or an exported model folder such as "
                   "brdfz/models/npbrdf) with a fresh optimizer and schedule; the architecture is theirs "
                   "(--latent-dim/--dec-width/--dec-depth are ignored).")
def train(inputs, out_dir, val_inputs, exclude, exclude_held_out, steps, batch_materials, n_targets, lr,
          latent_dim, dec_width, dec_depth, seed, device, precision, log_every, val_every, ckpt_every, resume,
          stop_at, init_from):
    """Train the NP model on folders/files of MERL .binary and RGL .bsdf (works under torchrun)."""
    _need_torch()
    from ..corpus.split import HELD_OUT
    from ..errors import BrdfzError
    from ..model.data import list_inputs
    from ..model.np import NPConfig
    from ..model.train import TrainConfig
    from ..model.train import train as run

    excluded = set(exclude) | (set(HELD_OUT) if exclude_held_out else set())
    files = list_inputs(inputs, exclude=excluded)
    if os.path.exists(os.path.join(out_dir, "checkpoint.pt")) and not resume:
        raise BrdfzError("holds a checkpoint: use --resume to continue or another folder", out_dir)
    model_cfg = NPConfig(latent_dim=latent_dim, dec_widths=(dec_width,) * dec_depth)
    init_state = None
    conventions = extras = None
    if init_from:
        init = _load_init(init_from)
        model_cfg, init_state = init.cfg, init.state_dict()
        conventions, extras = _init_manifest(init_from)
    cfg = TrainConfig(steps=steps, batch_materials=batch_materials, n_targets=n_targets, lr=lr, seed=seed,
                      device=device, precision=precision, log_every=log_every, val_every=val_every,
                      ckpt_every=ckpt_every, model=model_cfg, conventions=conventions, model_extras=extras)
    run(cfg, files, out_dir, val_files=list_inputs(val_inputs) if val_inputs else (), resume=resume, stop_at=stop_at,
        init_state=init_state)


def _init_manifest(path: str):
    """(conventions, extras) of a model folder or checkpoint a run starts from."""
    import json

    if os.path.isdir(path):
        with open(os.path.join(path, "model.json")) as f:
            man = json.load(f)
        extras = {k: man[k] for k in ("table_decode", "latent_stats") if k in man}
        extras["adapted_from"] = man.get("name", os.path.basename(os.path.normpath(path)))
        return man.get("conventions"), extras
    from ..model.train import load_checkpoint

    cfg = load_checkpoint(path).get("config", {})
    return cfg.get("conventions"), cfg.get("model_extras")


def _load_init(path: str):
    from ..errors import BrdfzError
    from ..model.export import model_from_folder
    from ..model.train import load_checkpoint, model_from_checkpoint

    if os.path.isdir(path):
        return model_from_folder(path)
    try:
        return model_from_checkpoint(load_checkpoint(path))
    except Exception as e:  # torch.load raises many types on foreign files
        raise BrdfzError(f"not a brdfz checkpoint ({type(e).__name__})", path) from None


@click.command("export-model")
@click.argument("checkpoint", type=click.Path(exists=True, dir_okay=False))
@click.option("-o", "--out-dir", required=True, type=click.Path(file_okay=False))
@click.option("--name", required=True, help="Model name/version, e.g. my-npbrdf-v1.")
@force_option
def export_model_cmd(checkpoint, out_dir, name, force):
    """Export a checkpoint to the ONNX graphs of a model folder."""
    _need_torch()
    from ..errors import BrdfzError
    from ..model.export import export_model
    from ..model.train import load_checkpoint, model_from_checkpoint

    if os.path.exists(os.path.join(out_dir, "decoder.onnx")) and not force:
        raise BrdfzError("already holds a model; use -f to overwrite", out_dir)
    ck = load_checkpoint(checkpoint)
    cfg = ck.get("config", {})
    extra = dict(cfg.get("model_extras") or {}, trained_steps=ck["step"])
    man = export_model(model_from_checkpoint(ck), out_dir, name, extra, conventions=cfg.get("conventions"))
    click.echo(f"{out_dir}: {name} decoder sha256 {man['decoder_sha256'][:16]}...", err=True)
