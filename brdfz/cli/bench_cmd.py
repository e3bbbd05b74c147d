"""``brdfz bench``: rendering PSNR, storage and speed of every method, one protocol for all."""

from __future__ import annotations

import os
import sys

import click

from .common import Progress, force_option, make_jobs_option, quiet_option, verbose_option


def register(cli: click.Group) -> None:
    cli.add_command(bench)


# The no-argument run (the materials, methods and note): brdfz/bench/demo.py.


def _split_list(values) -> list[str]:
    out = []
    for v in values or ():
        out += [t.strip() for t in str(v).split(",") if t.strip()]
    return out


@click.command("bench")
@click.argument("inputs", nargs=-1, type=click.Path())
@click.option("--envmap", "envmaps", multiple=True, metavar="FILE",
              help="Equirectangular EXR environment (repeatable); 'default' = the embedded map "
                   "(used when no --envmap is given).")
@click.option("--methods", "methods", multiple=True, metavar="LIST",
              help="Comma-separated method names, 'pca' (= pca-k for each --pca-k), 'brdfz-level' (= "
                   "brdfz-level-tiny .. -max, what brdfz encode --level makes; a mainNet level is a 10-30 s "
                   "fit per material, so not in all) or 'all' (default; --list-methods says which are in it).")
@click.option("--pca-k", "pca_k", default="1,2,3,4,5", show_default=True, metavar="K,..",
              help="PCA components per channel for the 'pca' family.")
@click.option("--pca-train", type=click.Choice(["auto", "reference", "analytic"]), default="auto",
              show_default=True, help="PCA training set: cached reference training split, or the analytic "
                                      "materials (leave-one-out); auto = reference when cached.")
@click.option("--analytic", "analytic_names", multiple=True, metavar="NAMES",
              help="With no FILES: only these embedded analytic materials (comma-separated).")
@click.option("--resolution", type=click.IntRange(8, 2048), default=128, show_default=True,
              help="Sphere image size in pixels.")
@click.option("--lights", "n_lights", type=int, default=512, show_default=True,
              help="Median-cut lights per environment (a power of two).")
@click.option("--reference", "reference_path", type=click.Path(dir_okay=False), default=None,
              help="npbrdf_reference.npz for the paper-np peer (default: $BRDFZ_REFERENCE or ../shared).")
@click.option("--json", "json_out", type=click.Path(dir_okay=False), default=None, metavar="OUT",
              help="Write the full results as JSON.")
@click.option("--markdown", "md_out", type=click.Path(dir_okay=False), default=None, metavar="OUT",
              help="Write the results as a markdown report.")
@click.option("--images", "images_dir", type=click.Path(file_okay=False), default=None, metavar="DIR",
              help="Write EXR renders and PNG previews (reference | reconstruction | error map).")
@click.option("--plot", "plot_out", type=click.Path(dir_okay=False), default=None, metavar="OUT.png",
              help="Per-material PSNR bars and PSNR vs bytes (needs matplotlib).")
@click.option("--curves", "curves_out", type=click.Path(dir_okay=False), default=None, metavar="OUT.svg",
              help="PSNR against bytes per entry (log x): one line per method family (pca over its k, "
                   "brdfz-level over its levels; one point for npf, paper-np, brdfz-latent, ...), one panel per "
                   "environment and split; shared data (a decoder, a basis) in the legend, not in the bytes. "
                   "An SVG, and the same name with .png when matplotlib is installed; the points are in "
                   "--json's 'curves' (always) and --markdown's tables.")
@click.option("--renderer", type=click.Choice(["project", "mitsuba"]), default="project", show_default=True,
              help="project: the sphere renderer of benchmarks/PROTOCOL.md (point lights: the fast proxy); mitsuba: "
                   "Mitsuba 3 path-traced, silhouettes included, brdfz entries through the brdfz plugin (RGL "
                   "references through Mitsuba's measured plugin on the original file; a noise-floor row).")
@click.option("--spp", type=click.IntRange(1, 1 << 16), default=128, show_default=True,
              help="Samples per pixel of each of the two seeds' renders with --renderer mitsuba.")
@click.option("--model", "model_path", default=None,
              help="Model folder or shipped model name for brdfz-latent/brdfz-mainnet (default: each mode's own).")
@click.option("--no-per-material", is_flag=True, help="Only the mean rows on stdout.")
@click.option("--list-methods", is_flag=True, help="List the registered methods and exit.")
@make_jobs_option("one material", "Each worker builds its own methods and lights and has cores / N threads. "
                                  "The no-argument demo uses one worker per core unless -j is given (its "
                                  "methods keep less than two cores busy in one process).")
@force_option
@quiet_option
@verbose_option
def bench(inputs, envmaps, methods, pca_k, pca_train, analytic_names, resolution, n_lights, reference_path,
          json_out, md_out, images_dir, plot_out, curves_out, renderer, spp, model_path, no_per_material, list_methods, jobs, force, quiet,
          verbose):
    """Compare representations of measured BRDFs by size and by their look under light.

    FILES or DIRS: MERL .binary and RGL .bsdf (folders: their .binary/.bsdf files). With none, a
    demo: three RGL measurements shipped with brdfz and an analytic material. Each method encodes and decodes every table; the decoded tables and
    the reference are rendered as spheres under each environment with the same fixed lights and
    compared by PSNR (linear HDR, peak = reference maximum) and by a table-space RMSE.
    Protocol: benchmarks/PROTOCOL.md. With -j N the materials are benched in N worker
    processes; the report is the same for every N but for its timing columns.
    """
    from ..bench.curves import write_png, write_svg
    from ..bench.envmap import load_envmap
    from ..bench.material import image_paths
    from ..bench.methods import METHODS, BenchContext, load_methods
    from ..bench.report import markdown, plot_available, text_table, to_json, write_plot, write_text
    from ..bench.runner import BenchOptions, collect_materials, run_bench
    from ..errors import BrdfzError, OutputExistsError

    bar = None

    def log(msg: str) -> None:
        if not quiet:
            if bar is not None:
                bar.clear_line()
            click.echo(msg, err=True)

    if list_methods:
        load_methods()
        for name, info in METHODS.items():
            fam = f" (family: {info.pattern})" if info.pattern else ""
            click.echo(f"{name:16s} {info.description}{fam}{'' if info.default else ' [not in all]'}")
        return
    try:
        ks = tuple(int(k) for k in _split_list([pca_k]))
    except ValueError:
        raise BrdfzError(f"--pca-k takes comma-separated integers, got {pca_k!r}") from None
    if not ks or min(ks) < 1:
        raise BrdfzError("--pca-k values must be >= 1")
    if n_lights < 1 or n_lights & (n_lights - 1):
        raise BrdfzError(f"--lights must be a power of two, got {n_lights}")
    curves_png = None
    if curves_out:
        stem, ext = os.path.splitext(curves_out)
        if curves_out == "-" or ext.lower() == ".png":
            raise BrdfzError("--curves takes the SVG's path (the PNG is written next to it)", curves_out)
        curves_png = stem + ".png" if plot_available() else None
    for out in (json_out, md_out, plot_out, curves_out, curves_png):
        if out and out != "-" and os.path.exists(out) and not force:
            raise OutputExistsError("already exists; use -f to overwrite", out)
    demo = not inputs and not analytic_names
    if demo:  # the no-argument run: a quick, labelled demo on shipped data (README's first command)
        from ..bench.demo import DEMO_METHODS, demo_materials, demo_note

        methods = methods or DEMO_METHODS
        materials = demo_materials()
    else:  # inputs and environments first: bad files fail before any work
        materials = collect_materials(list(inputs), _split_list(analytic_names) or None, log=log, verbose=verbose)
    envs = [load_envmap(e) for e in (envmaps or ("default",))]
    names = [e.name for e in envs]
    if len(set(names)) != len(names):
        raise BrdfzError(f"two environments share a name: {', '.join(names)} (rename one file)")
    ctx = BenchContext(pca_k=ks, reference_path=reference_path, log=log if verbose else (lambda m: None),
                       verbose=verbose, options={"pca_train": pca_train, "model": model_path})
    if images_dir:
        os.makedirs(images_dir, exist_ok=True)
        if not force:
            from ..bench.methods import expand_method_names

            for m in materials:
                for e in envs:
                    for meth in [None] + expand_method_names(list(methods) or ["all"], ctx):
                        for p in image_paths(images_dir, m.name, e.name, meth):
                            if os.path.exists(p):
                                raise OutputExistsError("already exists; use -f to overwrite", p)
    if demo:
        log(demo_note(materials))
    elif not inputs:
        log(f"no FILES given: benchmarking the embedded analytic corpus ({len(materials)} materials)")
    argv = sys.argv[2:] if sys.argv[1:2] == ["bench"] else None  # None: called through the API
    command = ("brdfz bench " + " ".join(_quote(a) for a in argv)).strip() if argv is not None else "brdfz bench"
    from ..batch.workers import resolve_jobs

    if demo and click.get_current_context().get_parameter_source("jobs") == click.core.ParameterSource.DEFAULT:
        jobs = 0  # the demo is the first run a newcomer sees: measured 1.27x faster on 2 cores, same report

    with Progress(len(materials), "benchmarking", quiet) as bar:
        report = run_bench(materials, envs, list(methods) or ["all"], ctx,
                           BenchOptions(resolution, n_lights, images_dir, force, renderer, spp), progress=log,
                           command=command, jobs=resolve_jobs(jobs, len(materials)),
                           on_material=lambda: bar.update(1))
    bar = None
    if not report["summary"]:
        raise BrdfzError("no method could run: " + "; ".join(f"{s['name']}: {s['reason']}"
                                                           for s in report["skipped"]))
    if json_out:
        write_text(json_out, to_json(report), force)
    if md_out:
        image = None
        if curves_out:  # linked from the markdown file's folder
            image = (curves_out if md_out == "-" else
                     os.path.relpath(os.path.abspath(curves_out), os.path.dirname(os.path.abspath(md_out))))
        write_text(md_out, markdown(report, image), force)
    if curves_out:
        write_svg(report["curves"], curves_out, force, title=command)
        if curves_png:
            write_png(report["curves"], curves_png, force, title=command)
        else:
            log(f"note: matplotlib is not installed: {curves_out} only, no PNG (pip install 'brdfz[plot]')")
    if plot_out:
        if plot_available():
            write_plot(report, plot_out, force)
        else:
            log(f"note: matplotlib is not installed: no plot written to {plot_out} "
                f"(pip install 'brdfz[plot]')")
    if not quiet and json_out != "-" and md_out != "-":
        click.echo(text_table(report, per_material=not no_per_material), nl=False)


def _quote(a: str) -> str:
    import shlex

    return shlex.quote(a)
