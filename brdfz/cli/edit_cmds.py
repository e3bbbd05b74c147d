"""``brdfz mix|edit|near|explore``: new materials from latents, and a library's latent space as a map.

An input is an archive path, or ``ARCHIVE::ENTRY`` to pick one entry of a library (an archive with
a single latent entry needs no ``::ENTRY``). Library code: ``brdfz.edit``.
"""

from __future__ import annotations

import os
import time

import click

from .common import Progress, emit_json, force_option, json_option, quiet_option


def register(cli: click.Group) -> None:
    for cmd in (mix_cmd, edit_cmd, near_cmd, explore_cmd):
        cli.add_command(cmd)


def _pick(spec: str):
    """(archive, entry, path) for ``FILE`` or ``FILE::ENTRY``."""
    from ..archive import LatentEntry, MainnetEntry, read_archive
    from ..errors import BrdfzError

    path, name = spec, None
    if not os.path.exists(spec) and "::" in spec:
        path, name = spec.rsplit("::", 1)
    arc = read_archive(path)
    if name is not None:
        if name not in arc:
            raise BrdfzError(f"no entry {name!r}", path)
        return arc, arc[name], path
    brdfs = [e for e in arc.entries if isinstance(e, (LatentEntry, MainnetEntry))]
    if len(brdfs) != 1:
        what = "no BRDF entry" if not brdfs else f"{len(brdfs)} BRDF entries"
        raise BrdfzError(f"holds {what}; pick one as {path}::NAME", path)
    return arc, brdfs[0], path


def _output_archive(entry, sources):
    """The new entry, with the embedded decoder it needs if a source archive carried it."""
    from ..archive import Archive

    out = Archive([entry])
    for arc in sources:
        m = arc.model_for(entry)
        if m is not None:
            out.add(m)
            break
    return out


def _report(output, entry, archive, quiet, as_json, extra=None):
    """Energy check of the written entry: a warning when a(wo) > 1; a summary unless quiet."""
    from ..edit.albedo import energy_warning, entry_albedo

    alb = entry_albedo(entry, archive)
    warning = energy_warning(entry.name, alb)
    if warning:
        click.echo(f"brdfz: warning: {output}: {warning}", err=True)
    doc = {"output": output, "entry": entry.name, "model_name": entry.model_name,
           "z": [float(v) for v in entry.z], **alb.to_dict(), "plausible": alb.plausible, **(extra or {})}
    if as_json:
        emit_json(doc)
    elif not quiet:
        model = entry.model_name or f"model {bytes(entry.model_hash)[:8].hex()}"
        click.echo(f"{output}: {entry.name!r} ({model}), max directional albedo {alb.max:.3f}"
                   f" at theta_o {alb.argmax_theta_o:g} deg")


@click.command("mix")
@click.argument("inputs", nargs=-1, required=True)
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False), help="Output .brdfz archive.")
@click.option("-t", "t", type=float, default=None,
              help="Two inputs: the blend (1 - t) A + t B (default 0.5; outside [0, 1] extrapolates).")
@click.option("-w", "--weights", default=None,
              help="Comma-separated weights, one per input (normalized to sum 1; default: equal).")
@click.option("--path", "path", type=click.Choice(["line", "geodesic", "appearance"]), default="line",
              show_default=True,
              help="line: the paper's straight latent blend; geodesic (two inputs, t in [0, 1]): the latent at t "
                   "along the shortest path measured in the decoder's mapped output; appearance (two inputs, t in "
                   "[0, 1]): the shortest path measured in what a viewer sees (linear f_r cos theta_i and the "
                   "directional albedo), so brightness changes evenly (slower: about a minute).")
@click.option("--name", "entry_name", default="mix", show_default=True, help="Name of the new entry.")
@force_option
@quiet_option
@json_option
def mix_cmd(inputs, output, t, weights, path, entry_name, force, quiet, as_json):
    """Blend the latents of INPUTS (latent entries of one model) into a new material.

    INPUTS: archives, or ARCHIVE::ENTRY for one entry of a library. Mainnet entries are refused:
    they store fine-tuned network weights, not latents, and blending the weights of two networks
    does not blend the materials. Warns when the result reflects more energy than it receives.
    """
    from ..archive.storage import save_archive
    from ..errors import BrdfzError
    from ..edit.geodesic import ITERATIONS
    from ..edit.mix import mix_entries, mix_weights

    if os.path.exists(output) and not force:
        from ..errors import OutputExistsError

        raise OutputExistsError("already exists; use -f to overwrite", output)
    picked = [_pick(s) for s in inputs]
    w = None
    if weights is not None:
        try:
            w = [float(x) for x in weights.split(",")]
        except ValueError:
            raise BrdfzError(f"--weights {weights!r} is not a comma-separated list of numbers") from None
    w = mix_weights(len(picked), t, w)
    try:
        # A curved path takes tens of seconds: a bar over its solver's iterations (the line: none).
        with Progress(ITERATIONS, f"solving the {path} path", quiet or path == "line") as bar:
            entry = mix_entries([e for _, e, _ in picked], w, entry_name, path=path, archive=picked[0][0],
                                progress=bar.update)
    except BrdfzError as err:
        if err.path is None:
            err = BrdfzError(err.message, ", ".join(p for _, _, p in picked))
        raise err from None
    out = _output_archive(entry, [a for a, _, _ in picked])
    save_archive(out, output, force=force)  # locked when it replaces a library
    _report(output, entry, out, quiet, as_json, {"weights": [float(x) for x in w]})


@click.command("edit")
@click.argument("input", required=False)
@click.option("-o", "--output", type=click.Path(dir_okay=False), help="Output .brdfz archive.")
@click.option("--trait", "traits", multiple=True, metavar="NAME=AMOUNT",
              help="Move along a trait direction of the entry's model (repeatable), e.g. glossy=+0.5.")
@click.option("--list-traits", is_flag=True,
              help="List the trait directions of INPUT's model (or of the default model) and exit.")
@click.option("--name", "entry_name", default=None, help="Name of the new entry (default: the input's).")
@force_option
@quiet_option
@json_option
def edit_cmd(input, output, traits, list_traits, entry_name, force, quiet, as_json):
    """Edit a material along its model's trait directions: brighter, glossier, more metallic, ...

    Traits ship with the model they were made for (model.json, with their source); the latent
    moves by AMOUNT along the unit direction. Warns when the result reflects more energy than
    it receives (directional albedo > 1).
    """
    from ..archive.storage import save_archive
    from ..edit.mix import edit_entry, parse_trait
    from ..edit.space import space_for_entry, space_of_runtime
    from ..errors import BrdfzError

    if list_traits:
        if input:
            arc, entry, path = _pick(input)
            from ..edit.mix import require_latent

            require_latent(entry, "a trait edit")
            space = space_for_entry(entry, arc)
        else:
            from ..runtime.model import NPRuntime

            space = space_of_runtime(NPRuntime())
        if as_json:
            emit_json({"model": space.name, "source": space.trait_source, "traits": sorted(space.traits)})
            return
        if not space.traits:
            space.trait("")  # raises the one-line "has no trait directions" error
        click.echo(f"# {space.name}: {len(space.traits)} traits; {space.trait_source}")
        for n in space.traits:
            click.echo(n)
        return
    if not input:
        raise click.UsageError("INPUT is required (or --list-traits)")
    if not output:
        raise click.UsageError("-o/--output is required")
    if not traits:
        raise click.UsageError("give at least one --trait NAME=AMOUNT")
    if os.path.exists(output) and not force:
        from ..errors import OutputExistsError

        raise OutputExistsError("already exists; use -f to overwrite", output)
    arc, entry, path = _pick(input)
    edits = [parse_trait(s) for s in traits]
    from ..edit.mix import require_latent

    try:
        require_latent(entry, "a trait edit")  # before looking for its model
        new = edit_entry(entry, space_for_entry(entry, arc), edits, entry_name)
    except BrdfzError as err:
        raise BrdfzError(err.message, err.path or path) from None
    out = _output_archive(new, [arc])
    save_archive(out, output, force=force)  # locked when it replaces a library
    _report(output, new, out, quiet, as_json, {"edits": [[k, v] for k, v in edits]})


@click.command("near")
@click.argument("query")
@click.argument("library", type=click.Path(dir_okay=False))
@click.option("-k", "k", type=click.IntRange(1, 1000), default=5, show_default=True, help="Neighbours to list.")
@click.option("--no-psnr", is_flag=True, help="Skip the renderings (latent distances only).")
@json_option
def near_cmd(query, library, k, no_psnr, as_json):
    """The entries of LIBRARY nearest QUERY's latent, with the rendering PSNR between them.

    Distances are Euclidean in the query's model's latent space; PSNR compares spheres rendered
    under the same 16 lights (64 x 64 pixels, peak = the query's maximum). Entries of other models
    and mainnet entries are skipped.
    """
    from ..archive import read_archive
    from ..edit.neighbours import near
    from ..edit.space import space_for_entry
    from ..errors import BrdfzError

    qarc, qentry, qpath = _pick(query)
    lib = read_archive(library)
    try:
        space = space_for_entry(qentry, qarc) if not no_psnr else None
        res = near(qentry, lib.entries, space, k, psnr=not no_psnr)
    except BrdfzError as err:
        raise BrdfzError(err.message, err.path or library) from None
    if as_json:
        emit_json(res.to_dict())
        return
    click.echo(f"# {qentry.name}: nearest in {library} ({qentry.model_name or bytes(qentry.model_hash)[:8].hex()})")
    click.echo(f"{'rank':>4}  {'latent dist':>11}  {'render PSNR':>11}  name")
    for i, n in enumerate(res.neighbours, 1):
        p = "-" if n.psnr_db is None else f"{n.psnr_db:.2f} dB"
        click.echo(f"{i:>4}  {n.distance:>11.4f}  {p:>11}  {n.name}")
    if res.skipped:
        click.echo(f"# skipped {len(res.skipped)}: " + ", ".join(f"{a} ({b})" for a, b in res.skipped[:5])
                   + (" ..." if len(res.skipped) > 5 else ""))


@click.command("explore")
@click.argument("library", type=click.Path(dir_okay=False))
@click.option("-o", "--output", required=True, type=click.Path(file_okay=False),
              help="Output folder (index.html, thumbs/, steps/).")
@click.option("--neighbours", type=click.IntRange(1, 50), default=6, show_default=True,
              help="Nearest entries shown per entry.")
@click.option("--pairs", type=click.IntRange(0, 20), default=2, show_default=True,
              help="Blends precomputed from each entry to its nearest entries (the slider).")
@click.option("--steps", type=click.IntRange(0, 20), default=3, show_default=True,
              help="Intermediate blend steps per pair.")
@click.option("--resolution", type=click.IntRange(8, 256), default=48, show_default=True,
              help="Thumbnail size in pixels.")
@click.option("--step-resolution", type=click.IntRange(8, 256), default=32, show_default=True,
              help="Size in pixels of the blend steps' spheres.")
@click.option("--lights", type=int, default=8, show_default=True,
              help="Median-cut lights of the environment (a power of two).")
@click.option("--envmap", default="default", show_default=True,
              help="Equirectangular EXR environment, or 'default' (the embedded map).")
@click.option("--live-resolution", type=click.IntRange(16, 1024), default=256, show_default=True,
              help="Pixels per side of the page's live sphere (an even number).")
@click.option("--live-lights", type=int, default=32, show_default=True,
              help="Median-cut lights of the environment in the live view (a power of two, 4 to 256).")
@force_option
@quiet_option
@json_option
def explore_cmd(library, output, neighbours, pairs, steps, resolution, step_resolution, lights, envmap,
                live_resolution, live_lights, force, quiet, as_json):
    """Write a static explorer of LIBRARY (open index.html from disk; no server).

    The latent entries of one model are drawn as a 2-D map (first two principal components of
    the latents), mainnet entries in a strip below it, each a rendered sphere framed by the colour
    of its energy (max directional albedo). A click opens the entry live: a WebGL2 sphere rendered
    by the entry itself (a mainnet entry's own network; a latent entry's decoded values on a
    48x20x10 grid; environment or point light, drag to rotate), the incidence-plane polar plot
    and the (theta_h, theta_d) slice, alone or against another entry; its nearest entries and a
    slider that blends with one of them.
    """
    from ..archive import read_archive
    from ..bench.envmap import load_envmap
    from ..edit.explore import ExploreSettings, check_output_dir, explore, library_entries, n_work_items

    check_output_dir(output, force)
    t0 = time.perf_counter()
    arc = read_archive(library)
    env = load_envmap(envmap)
    if live_resolution % 2:
        raise click.BadParameter(f"{live_resolution} is odd", param_hint="--live-resolution")
    if not (4 <= live_lights <= 256 and live_lights & (live_lights - 1) == 0):
        raise click.BadParameter(f"{live_lights} is not a power of two from 4 to 256", param_hint="--live-lights")
    settings = ExploreSettings(neighbours=neighbours, pair_neighbours=pairs if steps else 0,
                               steps=steps if pairs else 0, resolution=resolution, lights=lights,
                               step_resolution=step_resolution, live_resolution=live_resolution,
                               live_lights=live_lights)
    entries, _ = library_entries(arc, library)
    n_latents = sum(e.kind == "latent" for e in entries)
    with Progress(n_work_items(len(entries), settings, n_latents), "rendering", quiet) as bar:
        data, size, skipped = explore(arc, output, settings, force=force, envmap=env, progress=bar.update,
                                      library=library)
    dt = time.perf_counter() - t0
    doc = {"output": output, "entries": data["count"], "interpolations": len(data["interpolations"]),
           "skipped": [n for n, _ in skipped], "bytes": size, "seconds": round(dt, 2)}
    if as_json:
        emit_json(doc)
    elif not quiet:
        click.echo(f"{output}/index.html: {data['count']} entries, {len(data['interpolations'])} blends, "
                   f"{size / 1e6:.2f} MB, {dt:.1f} s" + (f"; skipped {len(skipped)}" if skipped else ""))
