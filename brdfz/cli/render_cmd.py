"""``brdfz render``: material previews rendered by Mitsuba 3 (needs the ``render`` extra)."""

from __future__ import annotations

import os

import click

from .common import force_option, quiet_option


def register(cli: click.Group) -> None:
    cli.add_command(render)


@click.command("render")
@click.argument("input_path", metavar="IN", type=click.Path(dir_okay=False))
@click.option("--entry", "entries", multiple=True, metavar="NAME",
              help="Entry to render (repeatable; default: every BRDF entry of IN).")
@click.option("-o", "--output", default=None, metavar="OUT",
              help="Image (.png tone-mapped, .exr linear HDR); for several entries without --sheet, a "
                   "folder (one <entry>.png each). Default: IN's name with .png, beside IN.")
@click.option("--sheet", is_flag=True, help="Several entries: one contact sheet instead of one image each.")
@click.option("--envmap", default="default", show_default=True, metavar="FILE",
              help="Equirectangular EXR light probe; 'default' = the embedded environment.")
@click.option("--spp", type=click.IntRange(1, 1 << 16), default=64, show_default=True, help="Samples per pixel.")
@click.option("--resolution", type=click.IntRange(8, 4096), default=256, show_default=True,
              help="Image size in pixels (square).")
@click.option("--sampling", type=click.Choice(["tabulated", "cosine"]), default="tabulated", show_default=True,
              help="BSDF sampling: the material's tabulated warp, or cosine-weighted.")
@click.option("--variant", default="auto", show_default=True,
              help="Mitsuba variant: auto (cuda_ad_rgb with a GPU, llvm_ad_rgb with LLVM >= 16, "
                   "else scalar_rgb), or a name such as llvm_ad_rgb or scalar_rgb.")
@click.option("--seed", type=int, default=0, show_default=True)
@force_option
@quiet_option
def render(input_path, entries, output, sheet, envmap, spp, resolution, sampling, variant, seed, force, quiet):
    """Render IN's materials (.brdfz entries or a MERL .binary) as spheres under an environment map.

    Mitsuba 3 renders with the brdfz BSDF plugin (brdfz.mitsuba): mainnet entries evaluate their
    network per sample, latent entries their decoded table. Progress goes to stderr.
    """
    from ..errors import BrdfzError, FormatError, OutputExistsError
    from ..mitsuba.preview import contact_sheet, entry_names, render_previews, write_image

    def log(msg: str) -> None:
        if not quiet:
            click.echo(msg, err=True)

    if not os.path.isfile(input_path):
        raise FormatError("no such file", input_path)
    names = list(entries) or entry_names(input_path)
    stem = os.path.splitext(input_path)[0]
    several = len(names) > 1 and not sheet
    if several:
        out_dir = output or stem + "-previews"
        if os.path.exists(out_dir) and not os.path.isdir(out_dir):
            raise BrdfzError("several entries: -o must be a folder (or use --sheet)", out_dir)
        targets = [os.path.join(out_dir, f"{n}.png") for n in names]
    else:
        out = output or stem + ".png"
        if not out.lower().endswith((".png", ".exr")):
            raise BrdfzError("output must end in .png or .exr", out)
        targets = [out]
    for t in targets:
        if os.path.exists(t) and not force:
            raise OutputExistsError("already exists; use -f to overwrite", t)
    used, previews = render_previews(input_path, [n for n in names if n] or None, envmap, resolution, spp,
                                     seed, sampling, None if variant == "auto" else variant, log)
    if several:
        os.makedirs(out_dir, exist_ok=True)
        for p, t in zip(previews, targets):
            write_image(t, p.image, force)
    else:
        img = contact_sheet(previews) if len(previews) > 1 else previews[0].image
        write_image(targets[0], img, force)
    for t in targets:
        log(f"wrote {t}")
