"""``brdfz export-shader``: one mainNet entry as a self-contained GLSL or C function."""

from __future__ import annotations

import click

from .common import force_option, quiet_option


def register(cli: click.Group) -> None:
    cli.add_command(export_shader)


@click.command("export-shader")
@click.argument("library", type=click.Path(dir_okay=False, allow_dash=True))
@click.option("--entry", "entry_name", required=True, metavar="NAME", help="The mainnet entry to export.")
@click.option("--lang", required=True, type=click.Choice(["glsl", "c"]),
              help="glsl: vec3 P_eval(vec3 wi, vec3 wo) (GLSL ES 3.00, desktop GLSL 3.30+); "
                   "c: void P_eval(const float wi[3], const float wo[3], float out[3]) (C99, libm).")
@click.option("-o", "--output", default="-", show_default=True, metavar="FILE",
              help="Output source file ('-' = stdout).")
@click.option("--prefix", default="brdfz", show_default=True, metavar="P",
              help="Prefix of every global symbol (P_eval, P_W1, ...): several materials in one shader.")
@force_option
@quiet_option
def export_shader(library, entry_name, lang, output, prefix, force, quiet):
    """Write the mainnet entry NAME of LIBRARY as source code that evaluates f_r(wi, wo).

    wi, wo are unit vectors in the local shading frame (normal +z); the result is f_r in 1/sr,
    linear RGB, 0 below the horizon. The weights are the stored ones, dequantized to float32.
    Latent entries must first become mainnet entries (brdfz convert LIB --to mainnet).
    """
    from ..archive import EntryNotFoundError, read_archive
    from ..errors import BrdfzError
    from ..export import ExportError, shader_source
    from ..fileio import atomic_output

    lib = read_archive(library)
    label = "<stdin>" if library == "-" else library
    if entry_name not in lib:
        raise EntryNotFoundError(f"entry {entry_name!r} not found", label)
    entry = lib.get(entry_name)
    if entry.kind == "latent":
        raise BrdfzError(f"entry {entry_name!r} is a latent entry; convert it to a mainnet entry first "
                         f"(brdfz convert {library} --to mainnet)", label)
    if entry.kind != "mainnet":
        raise BrdfzError(f"entry {entry_name!r} is a {entry.kind} entry, not a mainnet entry", label)
    try:
        text = shader_source(entry, lang, prefix)
    except ExportError as e:
        raise BrdfzError(e.message, label) from None
    data = text.encode("ascii")
    with atomic_output(output, force=force) as f:
        f.write(data)
    if output != "-" and not quiet:
        click.echo(f"{output}: {entry_name} as {lang}, {len(data):,} bytes", err=True)
