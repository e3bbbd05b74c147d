"""``brdfz render``: material previews rendered by Mitsuba 3 (needs the ``render`` extra)."""

from __future__ import annotations

import os

import click

from .common import Progress, emit_json, force_option, json_option, make_jobs_option, quiet_option, verbose_option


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
@make_jobs_option("one entry", "Each worker renders with cores / N threads.")
@force_option
@quiet_option
@verbose_option
@json_option
def render(input_path, entries, output, sheet, envmap, spp, resolution, sampling, variant, seed, jobs, force, quiet,
           verbose, as_json):
    """Render IN's materials (.brdfz entries or a MERL .binary) as spheres under an environment map.

    Mitsuba 3 renders with the brdfz BSDF plugin (brdfz.mitsuba): mainnet entries evaluate their
    network per sample, latent entries their decoded table. Progress goes to stderr. With -j N the
    entries are rendered in N worker processes; the images are the same for every N. An entry that
    fails is reported on one line, the others are still written, and the exit status is 1.
    """
    from ..batch.render_job import RenderJob, render_job
    from ..batch.workers import resolve_jobs, run_tasks, threads_per_worker
    from ..bench.envmap import load_envmap
    from ..errors import BrdfzError, FormatError, OutputExistsError
    from ..mitsuba import set_variant
    from ..mitsuba.preview import Preview, contact_sheet, entry_names, preview_line, write_image

    bar = None

    def log(msg: str) -> None:
        if not quiet:
            if bar is not None:
                bar.clear_line()
            click.echo(msg, err=True)

    if not os.path.isfile(input_path):
        raise FormatError("no such file", input_path)
    known = entry_names(input_path)
    names = list(entries) or known
    if entries and known == [None]:
        raise BrdfzError("entry names apply to .brdfz archives only", input_path)
    if entries:
        missing = [n for n in names if n not in known]
        if missing:  # a mistyped name is the command's error: nothing is rendered
            raise BrdfzError(f"no BRDF entry named {', '.join(map(repr, missing))} "
                             f"(entries: {', '.join(known)})", input_path)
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
    load_envmap(envmap)  # a bad light probe fails here, before any work
    used = set_variant(None if variant == "auto" else variant, log)
    if several:
        os.makedirs(out_dir, exist_ok=True)
    tasks = [RenderJob(input_path, n or None, envmap, resolution, spp, seed, sampling, used,
                       targets[i] if several else None, force) for i, n in enumerate(names)]
    n_jobs = resolve_jobs(jobs, len(tasks))
    rows, images, failures = [None] * len(tasks), [None] * len(tasks), []
    with Progress(len(tasks), "rendering", quiet) as bar:
        if verbose and not quiet:
            log(f"rendering {len(tasks)} entr{'y' if len(tasks) == 1 else 'ies'} of {input_path} with {used}"
                + (f" in {n_jobs} workers, {threads_per_worker(n_jobs)} thread(s) each" if n_jobs > 1 else ""))
        for out in run_tasks(render_job, tasks, n_jobs):
            i = out.index
            if out.ok:
                row = out.value
                images[i] = row.pop("image", None)
                rows[i] = dict(row, status="rendered", variant=used, resolution=resolution, spp=spp)
                log(preview_line(i, len(tasks), Preview(row["entry"], None, row["seconds"], row["kind"]),
                                 resolution, spp, used))
            else:
                failures.append(i)
                rows[i] = {"entry": names[i], "status": "failed", "error": out.error}
                if len(tasks) > 1:
                    bar.clear_line()
                    what = "" if out.error.startswith(f"entry {names[i]!r}") else f"entry {names[i]!r}: "
                    click.echo(f"brdfz: error: {input_path}: {what}{out.error}", err=True)
            bar.update(1)
    bar = None
    done = [i for i in range(len(tasks)) if i not in failures]
    if not several and done:
        previews = [Preview(rows[i]["entry"], images[i], rows[i]["seconds"], rows[i]["kind"]) for i in done]
        img = contact_sheet(previews) if len(previews) > 1 else previews[0].image
        write_image(targets[0], img, force)
        for i in done:
            rows[i]["output"] = targets[0]
    if as_json:
        emit_json(rows)
    for t in dict.fromkeys(rows[i]["output"] for i in done):
        log(f"wrote {t}")
    if failures and len(tasks) == 1:
        raise BrdfzError(rows[0]["error"])
    if failures:
        raise BrdfzError(f"{len(failures)} of {len(tasks)} entries failed ({len(done)} rendered)", input_path)
