"""``brdfz encode`` and ``brdfz decode``."""

from __future__ import annotations

import io
import os
import sys

import click

from ..archive.storage import DEFAULT_LATENT_DTYPE, DEFAULT_MAINNET_DTYPE, DEFAULT_METADATA
from .common import Progress, emit_json, force_option, json_option, quiet_option, verbose_option


def register(cli: click.Group) -> None:
    cli.add_command(encode)
    cli.add_command(decode)


def _default_output(path: str, new_ext: str) -> str:
    base, ext = os.path.splitext(path)
    return (base if ext else path) + new_ext


@click.command()
@click.argument("inputs", nargs=-1, required=True)
@click.option("-o", "--output", default=None,
              help="Output .brdfz ('-' = stdout). With several inputs: one library archive.")
@click.option("--mode", type=click.Choice(["latent", "mainnet"]), default="latent", show_default=True,
              help="latent: 7 floats decoded by the shared model; mainnet: a standalone small network.")
@click.option("--refine/--no-refine", default=True, show_default=True,
              help="Refine the encoder's latent on the input's own observations.")
@click.option("--iterations", type=click.IntRange(1, 100), default=None,
              help="Refinement iterations (Levenberg-Marquardt; default 4 in latent mode, 8 in mainnet mode).")
@click.option("--refine-objective", type=click.Choice(["render", "mapped"]), default=None,
              help="What refinement minimizes: render = image error of small renders under generated "
                   "environments (latent default; kept only if it renders better), mapped = the "
                   "decoder's training error (mainnet default).")
@click.option("--correction/--no-correction", default=None,
              help="latent+ (latent mode's default): also store a 12-byte per-channel gain/offset correction "
                   "when it renders better. --no-correction: a plain latent entry.")
@click.option("--dtype", "mainnet_dtype", type=click.Choice(["float16", "mixed8", "mixed", "int8", "float32"]), default=DEFAULT_MAINNET_DTYPE,
              show_default=True, help="mainnet weight storage.")
@click.option("--finetune-steps", type=click.IntRange(0, 100000), default=1000, show_default=True,
              help="mainnet: fine-tuning steps on the observations.")
@click.option("--latent-dtype", type=click.Choice(["float16", "float32"]), default=DEFAULT_LATENT_DTYPE,
              show_default=True, help="latent: storage of z (archive format 2.0).")
@click.option("--metadata", "metadata_mode", type=click.Choice(["compact", "full"]), default=DEFAULT_METADATA,
              show_default=True, help="compact: only the encoder's error estimates (a few bytes); full: also "
                                      "source file, encoder settings and the model's name.")
@click.option("--fraction", type=click.FloatRange(0, 1, min_open=True), default=1.0,
              help="Use only this random fraction of the observations (sparse-input experiments).")
@click.option("--name", "entry_name", default=None, help="Entry name (default: input file name without extension).")
@click.option("--embed-model", is_flag=True, help="Embed the ONNX decoder: a self-contained archive.")
@click.option("--model", "model_path", default=None,
              help="Model folder or shipped model name (default: npbrdf in latent mode, np7 in mainnet mode).")
@click.option("--seed", type=int, default=0, show_default=True)
@click.option("-k", "--keep", is_flag=True, help="Keep input files (the default).")
@click.option("--rm", "remove_input", is_flag=True, help="Remove input files after a successful encode.")
@force_option
@quiet_option
@verbose_option
@json_option
def encode(inputs, output, mode, refine, iterations, refine_objective, correction, mainnet_dtype, finetune_steps, fraction, entry_name,
           embed_model, model_path, seed, keep, remove_input, force, quiet, verbose, as_json, latent_dtype,
           metadata_mode):
    """Encode MERL .binary / RGL .bsdf files ('-' = stdin) into .brdfz archives."""
    from ..archive import Archive, ModelEntry, write_archive
    from ..archive.storage import stored_form
    from ..codec import EncodeSettings, encode_observations
    from ..errors import BrdfzError
    from ..fileio import read_input
    from ..formats import load_observations
    from ..runtime.embedded import embedded_metadata
    from ..runtime.model import NPRuntime

    if keep and remove_input:
        raise click.UsageError("-k/--keep and --rm contradict each other")
    if entry_name and len(inputs) > 1:
        raise click.UsageError("--name needs a single input")
    if "-" in inputs and output is None:
        output = "-"
    if output == "-" and sys.stdout.isatty():
        raise BrdfzError("refusing to write binary data to a terminal (use -o FILE)")
    from ..runtime.model import default_model

    runtime = NPRuntime(model_path or (None if mode == "latent" else default_model(mode)))
    if correction and mode != "latent":
        raise click.UsageError("--correction is for latent entries (--mode latent)")
    correction = (mode == "latent") if correction is None else correction
    settings = EncodeSettings(mode=mode, refine=refine, refine_iterations=iterations,
                              refine_objective=refine_objective, correction=correction, fraction=fraction,
                              seed=seed, mainnet_dtype=mainnet_dtype, finetune_steps=finetune_steps)
    jobs = []  # (input, output or None for library mode)
    if output is None:
        for p in inputs:
            jobs.append((p, _default_output(p, ".brdfz")))
        for _, out in jobs:
            if os.path.exists(out) and not force:
                raise BrdfzError("already exists; use -f to overwrite", out)
    rows, entries = [], []
    with Progress(len(inputs), "encoding", quiet) as bar:
        for p in inputs:
            data = read_input(p) if p == "-" else _read(p)
            obs = load_observations(p, data)
            res = encode_observations(obs, runtime, settings, source_file=p, name=entry_name)
            res.entry = stored_form(res.entry, metadata_mode, latent_dtype)
            entries.append(res.entry)
            rows.append({"input": p, "entry": res.entry.name, "mode": mode, "observations": res.n_observations,
                         "seconds": {k: round(v, 4) for k, v in res.seconds.items()}})
            if res.candidates:
                rows[-1].update(kept=res.choice, check_psnr=res.candidates)
            if output is None:
                arch = Archive([res.entry])
                if embed_model and mode == "latent":
                    arch.add(ModelEntry(runtime.name, runtime.decoder_bytes, embedded_metadata(runtime)))
                write_archive(arch, _default_output(p, ".brdfz"), force=force)
                rows[-1]["output"] = _default_output(p, ".brdfz")
                rows[-1]["bytes"] = os.path.getsize(rows[-1]["output"])
            bar.update(1)
    if output is not None:
        arch = Archive([])
        for e in entries:
            arch.add(e)
        if embed_model and mode == "latent":
            arch.add(ModelEntry(runtime.name, runtime.decoder_bytes, embedded_metadata(runtime)))
        data = arch.to_bytes()
        write_archive(arch, output, force=force)
        for r in rows:
            r["output"] = output
            r["archive_bytes"] = len(data)
    if remove_input:
        for p in inputs:
            if p != "-":
                os.unlink(p)
    if as_json:
        emit_json(rows)
    elif not quiet and output != "-":
        for r in rows:
            size = r.get("bytes", r.get("archive_bytes"))
            extra = f"  {r['seconds']}" if verbose else ""
            if verbose and "kept" in r:
                extra += f"  kept {r['kept']} (check renders, dB: {r['check_psnr']})"
            click.echo(f"{r['input']} -> {r['output']} ({r['entry']}, {size} bytes){extra}", err=True)


def _read(path: str) -> bytes:
    from ..errors import FormatError

    try:
        with open(path, "rb") as f:
            return f.read()
    except OSError as e:
        raise FormatError(f"cannot read: {e.strerror}", path) from None


@click.command()
@click.argument("archive_path", metavar="ARCHIVE")
@click.option("-o", "--output", default=None,
              help="Output file ('-' = stdout), or folder with --all.")
@click.option("-e", "--entry", "entry_names", multiple=True, help="Entry to decode (repeatable).")
@click.option("-a", "--all", "all_entries", is_flag=True, help="Decode every BRDF entry into a folder.")
@click.option("--format", "fmt", type=click.Choice(["binary", "npy", "exr"]), default="binary", show_default=True,
              help="binary: MERL table; npy: float32 (90, 90, 180, 3) f_r, NaN below the horizon; "
                   "exr: mosaic of theta_h x theta_d slices for viewing.")
@click.option("--model", "model_path", default=None, help="Model folder for latent entries.")
@force_option
@quiet_option
@json_option
def decode(archive_path, output, entry_names, all_entries, fmt, model_path, force, quiet, as_json):
    """Decode .brdfz entries into dense 90x90x180 MERL tables ('-' = stdin)."""
    import time

    from ..archive import LatentEntry, MainnetEntry, read_archive
    from ..codec import decode_entry
    from ..errors import BrdfzError
    from ..brdf import merl_geometric_mask
    from ..fileio import atomic_output
    from ..runtime.model import NPRuntime

    arch = read_archive(archive_path)
    brdfs = [e for e in arch.entries if isinstance(e, (LatentEntry, MainnetEntry))]
    if entry_names:
        chosen = []
        for n in entry_names:
            e = arch.get(n)
            if e is None:
                raise BrdfzError(f"entry {n!r} not found", archive_path)
            chosen.append(e)
    elif all_entries or len(brdfs) == 1:
        chosen = brdfs
    elif not brdfs:
        raise BrdfzError("archive holds no BRDF entries", archive_path)
    else:
        raise BrdfzError(f"archive holds {len(brdfs)} entries: name one with -e or use --all -o DIR",
                         archive_path)
    ext = {"binary": ".binary", "npy": ".npy", "exr": ".exr"}[fmt]
    if len(chosen) > 1 or all_entries:
        folder = output or _default_output(archive_path, "")
        if folder == "-":
            raise BrdfzError("several entries cannot go to stdout")
        os.makedirs(folder, exist_ok=True)
        targets = [os.path.join(folder, _safe_filename(e.name) + ext) for e in chosen]
    else:
        targets = [output or ("-" if archive_path == "-" else _default_output(archive_path, ext))]
    for t in targets:
        if t != "-" and os.path.exists(t) and not force:
            raise BrdfzError("already exists; use -f to overwrite", t)
    if "-" in targets and sys.stdout.isatty():
        raise BrdfzError("refusing to write binary data to a terminal (use -o FILE)")
    runtime = NPRuntime(model_path) if model_path else None
    rows = []
    for e, t in zip(chosen, targets):
        t0 = time.perf_counter()
        with Progress(int(merl_geometric_mask().sum()), f"decoding {e.name}", quiet or isinstance(e, MainnetEntry)) as bar:
            table = decode_entry(e, arch, runtime, progress=bar.update)
        dt = time.perf_counter() - t0
        with atomic_output(t, force=force) as f:
            f.write(_table_bytes(table, fmt))
        rows.append({"entry": e.name, "output": t, "format": fmt, "decode_seconds": round(dt, 4)})
    if as_json:
        emit_json(rows)
    elif not quiet and "-" not in targets:
        for r in rows:
            click.echo(f"{r['entry']} -> {r['output']} ({r['decode_seconds']:.2f} s)", err=True)


def _safe_filename(name: str) -> str:
    keep = "".join(c if (c.isalnum() or c in "-_.+") else "_" for c in name).lstrip(".")
    return keep or "entry"


def _table_bytes(table, fmt: str) -> bytes:
    import numpy as np

    if fmt == "binary":
        from ..formats.merl import merl_bytes

        return merl_bytes(table)
    if fmt == "npy":
        buf = io.BytesIO()
        np.save(buf, table.rgb.astype(np.float32))
        return buf.getvalue()
    from ..bench.exr import exr_bytes

    # 180 phi_d slices of (theta_h rows x theta_d columns), tiled 15 across and 12 down.
    rgb = np.nan_to_num(table.rgb, nan=0.0).astype(np.float32)
    tiles = rgb.transpose(2, 0, 1, 3).reshape(12, 15, 90, 90, 3)
    return exr_bytes(np.ascontiguousarray(tiles.transpose(0, 2, 1, 3, 4).reshape(12 * 90, 15 * 90, 3)))
