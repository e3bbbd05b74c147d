"""``brdfz convert``: turn a library's latent entries into standalone mainnet entries."""

from __future__ import annotations

import click

from ..archive.storage import DEFAULT_MAINNET_DTYPE, MAINNET_DTYPES
from .common import Progress, emit_json, force_option, json_option, quiet_option, verbose_option


def register(cli: click.Group) -> None:
    cli.add_command(convert)


@click.command()
@click.argument("library", metavar="LIB")
@click.option("--to", "target", type=click.Choice(["mainnet"]), required=True,
              help="Entry kind to convert to (mainnet: a standalone network no decoder is needed for).")
@click.option("-o", "--output", default=None,
              help="Output library ('-' = stdout). Default: LIB itself, rewritten in place (needs -f).")
@click.option("-e", "--entry", "entry_names", multiple=True,
              help="Convert only this latent entry (repeatable); the others are kept as they are.")
@click.option("--dtype", type=click.Choice(MAINNET_DTYPES),
              default=DEFAULT_MAINNET_DTYPE, show_default=True, help="mainnet weight storage.")
@click.option("--finetune-steps", type=click.IntRange(0, 100000), default=None,
              help="Fine-tuning steps on the latent's table (default 1000).")
@click.option("--objective", type=click.Choice(["highlight", "mapped"]), default="highlight", show_default=True,
              help="highlight: 80% of the fitted bins drawn by their linear render error (keeps sharp peaks); "
                   "mapped: uniform bins, the plain mapped-domain error.")
@click.option("--seed", type=int, default=0, show_default=True)
@force_option
@quiet_option
@verbose_option
@json_option
def convert(library, target, output, entry_names, dtype, finetune_steps, objective, seed, force, quiet,
            verbose, as_json):
    """Convert LIB's latent entries into mainnet entries fitted to each latent's decoded table.

    Names and metadata are kept (extra.converted_from records the latent); mainnet and other
    entries pass through unchanged. The same LIB and options give the same bytes."""
    import os
    import sys
    import time

    from ..archive import LatentEntry, read_archive
    from ..errors import BrdfzError, OutputExistsError
    from ..runtime.mainnet.convert import ConvertSettings, convert_entry

    if output is None:
        if library == "-":
            raise click.UsageError("reading LIB from stdin needs -o OUT")
        if not force:
            raise OutputExistsError("converting in place replaces its latent entries; use -f, or -o OUT",
                                    library)
        output = library
    elif output != "-" and os.path.exists(output) and not force:
        raise OutputExistsError("already exists; use -f to overwrite", output)
    if output == "-" and sys.stdout.isatty():
        raise BrdfzError("refusing to write binary data to a terminal (use -o FILE)")
    arch = read_archive(library)
    if entry_names:
        chosen = []
        for n in entry_names:
            e = arch.get(n)
            if e is None:
                raise BrdfzError(f"entry {n!r} not found", library)
            if isinstance(e, LatentEntry) and e not in chosen:
                chosen.append(e)
    else:
        chosen = [e for e in arch.entries if isinstance(e, LatentEntry)]
    if not chosen:
        raise BrdfzError("no latent entries to convert" + (" among those named" if entry_names else ""), library)
    settings = ConvertSettings(dtype=dtype, seed=seed, objective=objective)
    if finetune_steps is not None:
        settings.steps = finetune_steps
    rows, converted = [], []
    with Progress(len(chosen), "converting", quiet) as bar:
        for e in chosen:
            t = time.perf_counter()
            mainnet, info = convert_entry(e, arch, settings)
            converted.append((e, mainnet))
            rows.append({"entry": e.name, "from": "latent", "to": "mainnet", "dtype": dtype,
                         "mapped_rmse": info.get("mainnet_mapped_rmse"),
                         "seconds": round(time.perf_counter() - t, 2)})
            bar.update(1)
    data = _write(arch, converted, library, output, force)
    for r in rows:
        r["output"] = output
        r["archive_bytes"] = len(data)
    if as_json:
        emit_json(rows)
    elif not quiet:
        for r in rows:
            extra = f"  mapped RMSE {r['mapped_rmse']}, {r['seconds']} s" if verbose else ""
            click.echo(f"{r['entry']}: latent -> mainnet ({dtype}){extra}", err=True)
        if output != "-":
            click.echo(f"{library} -> {output} ({len(rows)} converted, {len(data)} bytes)", err=True)


def _write(arch, converted, library: str, output: str, force: bool) -> bytes:
    """The one place this command writes; returns the bytes written.

    In place: under the library's lock (``update_library``), each converted entry replaces its
    latent only if that latent is still there unchanged, so entries another writer added or changed
    during the (slow) conversion are kept. Elsewhere: one atomic write of the whole result
    (``save_archive``, which waits for a writer of an existing OUT)."""
    from ..archive.storage import save_archive, update_library

    def apply(lib):
        for latent, mainnet in converted:
            if lib.get(latent.name) == latent:
                lib.add(mainnet, replace=True)  # replaced in place: the library keeps its order

    if output == library:
        return update_library(library, apply, create=False).to_bytes()
    apply(arch)
    save_archive(arch, output, force=force)
    return arch.to_bytes()
