"""``brdfz encode`` and ``brdfz decode``."""

from __future__ import annotations

import os
import sys

import click

from ..archive.storage import DEFAULT_LATENT_DTYPE, DEFAULT_MAINNET_DTYPE, DEFAULT_METADATA, MAINNET_DTYPES
from ..formats.table_output import OUTPUT_FORMATS, entry_bytes, output_extension
from ..levels import LEVEL_NAMES
from .common import (Progress, emit_json, force_option, jobs_option, json_option, quiet_option, verbose_option,
                     wait_option)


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
@click.option("--dtype", "mainnet_dtype", type=click.Choice(MAINNET_DTYPES), default=DEFAULT_MAINNET_DTYPE,
              show_default=True, help="mainnet weight storage.")
@click.option("--finetune-steps", type=click.IntRange(0, 100000), default=1500, show_default=True,
              help="mainnet and the levels small to max: Adam steps of each candidate fit (the highlight fit to "
                   "the input's table; for an RGL file also the fit to its samples; the one whose CHECK "
                   "renders are best is stored). 0: the hyperNet's network (small: the latent alone).")
@click.option("--level", type=click.Choice(LEVEL_NAMES), default=None,
              help="Size knob (docs/size-knob.md): tiny = the latent entry (~80 B + shared decoder), small = "
                   "that entry plus a residual network on its decoder's output (~380 B), default / large / max = "
                   "standalone mainNets of about 2.5 / 8.5 / 16 KB fitted with a highlight-keeping objective. "
                   "Without --level, --max-bytes or --target-psnr: --mode decides (latent by default).")
@click.option("--max-bytes", type=click.IntRange(1), default=None,
              help="The best (largest) level whose one-entry file fits N bytes.")
@click.option("--target-psnr", type=float, default=None, metavar="DB",
              help="The smallest level whose CHECK renders (the encoder's own estimate, small spheres under "
                   "generated environments) reach DB; the best one when none does. With --max-bytes: "
                   "among the levels that fit.")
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
              help="Model folder or shipped model name (default: npbrdf, the released model, in both modes).")
@click.option("--seed", type=int, default=0, show_default=True)
@click.option("-k", "--keep", is_flag=True, help="Keep input files (the default).")
@click.option("--rm", "remove_input", is_flag=True, help="Remove input files after a successful encode.")
@click.option("-u", "--update", is_flag=True,
              help="Add to the existing output (a library with -o, else each input's .brdfz) instead of "
                   "refusing it: inputs whose entry is there with the same source digest (input bytes and "
                   "settings) are skipped, changed ones re-encoded in place, finished entries saved as they "
                   "come; a re-run after an interruption does only what is left.")
@jobs_option
@wait_option
@force_option
@quiet_option
@verbose_option
@json_option
def encode(inputs, output, mode, refine, iterations, refine_objective, correction, mainnet_dtype, finetune_steps, fraction, entry_name,
           embed_model, model_path, seed, keep, remove_input, update, jobs, wait, force, quiet, verbose, as_json,
           latent_dtype, metadata_mode, level, max_bytes, target_psnr):
    """Encode MERL .binary / RGL .bsdf / MDL .mbsdf files ('-' = stdin) into .brdfz archives.

    Also sample lists (.csv / .npz / .json: f_r measured at a list of directions, e.g. at the
    directions `brdfz plan N` gives): encoded by a fit of the latent under the model's prior
    (docs/samples.md).

    A failing input is reported (its name and the reason) and the others are still encoded and
    written; the exit status is then 1. Entries keep the order of INPUTS for any -j.
    """
    from ..api import encode_settings, load_model
    from ..archive import Archive, ModelEntry, read_archive
    from ..batch.digest import entry_digest, source_digest
    from ..batch.encode_job import EncodeJob, encode_job
    from ..batch.library_batch import LibraryBatch
    from ..batch.workers import resolve_jobs, run_tasks
    from ..codec import LEVEL_FIELDS
    from ..errors import BrdfzError
    from ..fileio import read_input
    from ..runtime.embedded import embedded_metadata
    from ..runtime.model import default_model

    if keep and remove_input:
        raise click.UsageError("-k/--keep and --rm contradict each other")
    if entry_name and len(inputs) > 1:
        raise click.UsageError("--name needs a single input")
    if update and force:
        raise click.UsageError("-u/--update keeps what is up to date; -f replaces the output whole: pick one")
    if "-" in inputs and output is None:
        output = "-"
    if output == "-" and update:
        raise click.UsageError("--update needs an output file, not stdout")
    if output == "-" and sys.stdout.isatty():
        raise BrdfzError("refusing to write binary data to a terminal (use -o FILE)")
    if inputs.count("-") > 1:
        raise click.UsageError("standard input can be read only once")
    if correction and mode != "latent":
        raise click.UsageError("--correction is for latent entries (--mode latent)")
    knob = level is not None or max_bytes is not None or target_psnr is not None
    if knob and mode != "latent":
        raise click.UsageError("--level/--max-bytes/--target-psnr choose the representation: drop --mode")
    if level is not None and (max_bytes is not None or target_psnr is not None):
        raise click.UsageError("--level names one level; --max-bytes/--target-psnr choose one: pick either")
    steps_given = (click.get_current_context().get_parameter_source("finetune_steps")
                   != click.core.ParameterSource.DEFAULT)
    names = [entry_name or ("stdin" if p == "-" else os.path.splitext(os.path.basename(p))[0]) for p in inputs]
    if output is not None:
        twice = next((n for i, n in enumerate(names) if n in names[:i]), None)
        if twice is not None:
            raise click.UsageError(f"two inputs would make entries named {twice!r} in one archive")
    model = model_path or (None if mode == "latent" else default_model(mode))
    runtime = load_model(model_path, mode)  # a missing or broken model is one error before any work
    # the options of brdfz.api.encode: this command is that call per input, in workers with -j
    options = dict(mode=mode, level=level, max_bytes=max_bytes, target_psnr=target_psnr, refine=refine,
                   iterations=iterations, refine_objective=refine_objective, correction=correction,
                   mainnet_dtype=mainnet_dtype, finetune_steps=finetune_steps if steps_given else None,
                   fraction=fraction, seed=seed)
    settings = encode_settings(**options)
    # unset size-knob fields stay out, so that entries encoded without them keep their digests
    fields = {k: v for k, v in settings.__dict__.items() if not (k in LEVEL_FIELDS and v is None)}
    per_input = output is None
    outputs = [_default_output(p, ".brdfz") for p in inputs] if per_input else [output] * len(inputs)
    if not update and not force:
        for out in dict.fromkeys(outputs):
            if out != "-" and os.path.exists(out):
                raise BrdfzError("already exists; use -f to overwrite or -u to add to it", out)
    # What identifies an entry's making, for --update (the digest is stored only when asked for).
    shaping = {"settings": fields, "name": entry_name, "metadata": metadata_mode, "latent_dtype": latent_dtype,
               "model_sha256": runtime.sha256.hex()}
    tasks, rows, skipped = [], [None] * len(inputs), set()
    stdin_data = read_input("-") if "-" in inputs else None
    known = {}
    if update and not per_input and os.path.exists(output):
        known = {entry_digest(e): e.name for e in read_archive(output).entries}
    for i, p in enumerate(inputs):
        digest = None
        if update:
            data = stdin_data if p == "-" else _read(p)
            digest = source_digest(data, p, shaping)
            have = known.get(digest)
            if per_input and os.path.exists(outputs[i]):
                try:
                    have = next((e.name for e in read_archive(outputs[i]).entries if entry_digest(e) == digest), None)
                except BrdfzError:
                    have = None  # not an archive we can read: encode it again
            if have is not None:
                skipped.add(i)
                rows[i] = {"input": p, "entry": have, "output": outputs[i], "status": "up to date"}
        tasks.append(EncodeJob(p, options, model, metadata_mode, latent_dtype, entry_name, digest,
                               stdin_data if p == "-" else None))
    todo = [i for i in range(len(inputs)) if i not in skipped]
    model_entry = None
    if embed_model and mode == "latent":
        model_entry = ModelEntry(runtime.name, runtime.decoder_bytes, embedded_metadata(runtime))
    library = None if per_input else LibraryBatch(output, len(inputs), model_entry, checkpoint=update,
                                                  force=force, wait=wait)
    for i in skipped:
        if library is not None:
            library.settle(i, None)
    failures = []
    n_jobs = resolve_jobs(jobs, len(todo))
    with Progress(len(todo), "encoding", quiet) as bar:
        for k, outcome in enumerate(run_tasks(encode_job, [tasks[i] for i in todo], n_jobs), 1):
            i = todo[outcome.index]
            if outcome.ok:
                entry, row = outcome.value["entry"], outcome.value["row"]
                row.update(status="encoded", output=outputs[i])
                rows[i] = row
                try:
                    if library is not None:
                        library.settle(i, entry)
                    else:
                        arch = Archive([entry])
                        if model_entry is not None:
                            arch.add(model_entry)
                        _save(arch, outputs[i], force or update, wait)
                        row["bytes"] = os.path.getsize(outputs[i])
                except BrdfzError as e:
                    if library is not None:
                        raise  # the library itself cannot be written: stop, what was saved stays
                    outcome.error = " ".join(str(e).split())
            if not outcome.ok:
                failures.append(i)
                rows[i] = {"input": inputs[i], "status": "failed", "error": outcome.error}
                if library is not None:
                    library.settle(i, None)
                bar.clear_line()
                click.echo(f"brdfz: error: {outcome.error}", err=True)
            elif verbose and not quiet:
                bar.clear_line()
                click.echo(f"[{k}/{len(todo)}] {inputs[i]} -> {rows[i]['entry']} "
                           f"({rows[i]['worker_seconds']:.1f} s)", err=True)
            bar.update(1)
    if library is not None:
        library.finish()
        if library.written and output != "-":
            size = os.path.getsize(output)
            for r in rows:
                if r.get("status") == "encoded":
                    r["archive_bytes"] = size
    if remove_input:
        for i, p in enumerate(inputs):
            if p != "-" and i not in failures:
                os.unlink(p)
    if as_json:
        emit_json(rows)
    elif not quiet and output != "-":
        for r in rows:
            if r["status"] == "failed":
                continue
            if r["status"] == "up to date":
                if verbose:
                    click.echo(f"{r['input']}: {r['entry']!r} in {r['output']} is up to date", err=True)
                continue
            size = r.get("bytes", r.get("archive_bytes"))
            extra = f"  {r['seconds']}" if verbose else ""
            if verbose and "kept" in r:
                extra += f"  kept {r['kept']} (check renders, dB: {r['check_psnr']})"
            if "level" in r:
                extra = f", level {r['level']}, check {r['level_check_psnr'][r['level']]} dB" + extra
                if verbose:
                    extra += f"  (levels tried, check dB: {r['level_check_psnr']})"
                for lv, why in r.get("fallbacks", {}).items():
                    click.echo(f"{r['input']}: level {lv} not stored: {why}", err=True)
            click.echo(f"{r['input']} -> {r['output']} ({r['entry']}, {size} bytes{extra})" if "level" in r
                       else f"{r['input']} -> {r['output']} ({r['entry']}, {size} bytes){extra}", err=True)
    if failures and len(inputs) > 1:
        written = len(inputs) - len(failures) - len(skipped)
        raise BrdfzError(f"{len(failures)} of {len(inputs)} inputs failed ({written} encoded"
                         + (f", {len(skipped)} up to date" if skipped else "") + ")")
    if failures:
        sys.exit(1)  # the one input's error is already printed


def _save(arch, path: str, force: bool, wait: float) -> None:
    from ..archive.storage import save_archive

    save_archive(arch, path, force=force, wait=wait)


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
@click.option("--format", "fmt", default="binary", show_default=True, metavar="|".join(OUTPUT_FORMATS),
              help="binary: MERL table; npy: float32 (90, 90, 180, 3) f_r, NaN below the horizon; "
                   "exr: mosaic of theta_h x theta_d slices for viewing; mbsdf: NVIDIA MDL measured BSDF, "
                   "RGB reflection, 90 theta x 180 phi (docs/mdl.md); bsdf: RGL adaptive-parameterization "
                   ".bsdf for the measured material of Mitsuba 3 and pbrt-v4 (docs/rgl-bsdf.md).")
@click.option("--spectral", is_flag=True,
              help="bsdf: the spectral variant (NAME_spec.bsdf: spectra upsampled from RGB, 360-830 nm) for "
                   "pbrt-v4 and Mitsuba's spectral variants; needs Mitsuba 3.")
@click.option("--bsdf-resolution", default=None, metavar="TxNxVxS",
              help="bsdf: theta_i elevations x ndf nodes x vndf grid x values per elevation (default "
                   "8x128x128x32, the RGL database's; T or TxS set only those).")
@click.option("--model", "model_path", default=None, help="Model folder for latent entries.")
@jobs_option
@force_option
@quiet_option
@verbose_option
@json_option
def decode(archive_path, output, entry_names, all_entries, fmt, spectral, bsdf_resolution, model_path, jobs, force,
           quiet, verbose, as_json):
    """Decode .brdfz entries into dense 90x90x180 MERL tables ('-' = stdin), or renderer files (--format)."""
    import time

    from ..api import open as open_archive
    from ..errors import BrdfzError
    from ..brdf import merl_geometric_mask
    from ..fileio import atomic_output

    ext = output_extension(fmt, spectral, archive_path)
    options = {}
    if fmt == "bsdf":
        from ..formats.rgl_write import parse_resolution

        try:
            parse_resolution(bsdf_resolution)
        except ValueError as e:
            raise click.BadParameter(str(e), param_hint="--bsdf-resolution") from None
        options = {"spectral": spectral, "resolution": bsdf_resolution}
    elif spectral or bsdf_resolution is not None:
        raise click.UsageError("--spectral and --bsdf-resolution are for --format bsdf")
    arch = open_archive(archive_path)
    brdfs = arch.brdfs()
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
    if len(chosen) > 1 and archive_path != "-":
        rows = _decode_many(archive_path, chosen, targets, fmt, model_path, jobs, force, quiet, verbose, options)
        if as_json:
            emit_json(rows)
        elif not quiet:
            for r in rows:
                click.echo(f"{r['entry']} -> {r['output']} ({r['decode_seconds']:.2f} s)", err=True)
        return
    rows = []
    for e, t in zip(chosen, targets):
        t0 = time.perf_counter()
        with Progress(int(merl_geometric_mask().sum()), f"decoding {e.name}", quiet or e.kind != "latent") as bar:
            # a fresh handle: the table is not kept once written (a library's tables add up)
            data = entry_bytes(arch[e.name], fmt, model=model_path, progress=bar.update, options=options)
        dt = time.perf_counter() - t0
        with atomic_output(t, force=force) as f:
            f.write(data)
        rows.append({"entry": e.name, "output": t, "format": fmt, "decode_seconds": round(dt, 4)})
    if as_json:
        emit_json(rows)
    elif not quiet and "-" not in targets:
        for r in rows:
            click.echo(f"{r['entry']} -> {r['output']} ({r['decode_seconds']:.2f} s)", err=True)


def _safe_filename(name: str) -> str:
    keep = "".join(c if (c.isalnum() or c in "-_.+") else "_" for c in name).lstrip(".")
    return keep or "entry"


def _decode_many(archive_path, chosen, targets, fmt, model_path, jobs, force, quiet, verbose, options=None) -> list:
    """Entries decoded in worker processes, each written as it is done (all others still written
    when one fails: the exit status is then 1)."""
    from ..batch.decode_job import DecodeJob, decode_job
    from ..batch.workers import resolve_jobs, run_tasks
    from ..errors import BrdfzError

    tasks = [DecodeJob(archive_path, e.name, t, fmt, model_path, force, options or {}) for e, t in zip(chosen, targets)]
    rows, failures = [None] * len(tasks), 0
    with Progress(len(tasks), "decoding", quiet) as bar:
        for k, out in enumerate(run_tasks(decode_job, tasks, resolve_jobs(jobs, len(tasks))), 1):
            if out.ok:
                rows[out.index] = out.value
                if verbose and not quiet:
                    bar.clear_line()
                    click.echo(f"[{k}/{len(tasks)}] {out.value['entry']} -> {out.value['output']}", err=True)
            else:
                failures += 1
                rows[out.index] = {"entry": tasks[out.index].entry, "status": "failed", "error": out.error}
                bar.clear_line()
                click.echo(f"brdfz: error: {archive_path}: entry {tasks[out.index].entry!r}: {out.error}", err=True)
            bar.update(1)
    if failures:
        raise BrdfzError(f"{failures} of {len(tasks)} entries failed", archive_path)
    return rows
