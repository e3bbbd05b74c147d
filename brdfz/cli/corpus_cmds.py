"""``brdfz corpus``: reference and analytic tables as ordinary MERL files."""

from __future__ import annotations

import os
import time

import click

from .common import Progress, emit_json, force_option, json_option, quiet_option


def register(cli: click.Group) -> None:
    cli.add_command(corpus)


@click.group()
def corpus():
    """Materialize MERL tables: reference materials or embedded analytic ones."""


@corpus.command("list")
@click.option("--reference", "reference_path", type=click.Path(dir_okay=False), default=None,
              help="npbrdf_reference.npz (default: $BRDFZ_REFERENCE or ../shared/data/npbrdf).")
@json_option
def list_cmd(reference_path, as_json):
    """List the materials: analytic ones, and reference ones with their split."""
    from ..corpus.analytic import ANALYTIC_MATERIALS
    from ..corpus.reference import find_reference
    from ..corpus.split import HELD_OUT, RGL_MEASURED

    rows = [{"name": n, "source": "analytic", "split": "demo"} for n in ANALYTIC_MATERIALS]
    ref = find_reference(reference_path)
    if ref:
        from ..corpus.reference import ReferenceModel

        for n in ReferenceModel(ref).names:
            split = "held-out" if n in HELD_OUT else ("train (as RGL .bsdf)" if n in RGL_MEASURED else "train")
            rows.append({"name": n, "source": "reference", "split": split})
    if as_json:
        emit_json(rows)
        return
    for r in rows:
        click.echo(f"{r['name']:34s} {r['source']:10s} {r['split']}")
    if not ref:
        click.echo("(reference model not found: only analytic materials listed)", err=True)


@corpus.command("materialize")
@click.argument("names", nargs=-1)
@click.option("-o", "--out-dir", type=click.Path(file_okay=False), default=None,
              help="Output folder (default: the cache, .cache/brdfz/reference, .../analytic or .../nbrdf).")
@click.option("--all", "all_reference", is_flag=True, help="All 151 reference materials.")
@click.option("--held-out", is_flag=True, help="The held-out reference materials.")
@click.option("--analytic", is_flag=True, help="The embedded analytic materials.")
@click.option("--nbrdf", is_flag=True,
              help="The 40 NBRDF fits of real MERL materials (../shared/data/nbrdf): independent evaluation data.")
@click.option("--reference", "reference_path", type=click.Path(dir_okay=False), default=None)
@click.option("--fraction", type=click.FloatRange(0, 1, min_open=True), default=1.0, show_default=True,
              help="Measure only this random fraction of the bins (others missing): cheaper tables.")
@force_option
@quiet_option
@json_option
def materialize_cmd(names, out_dir, all_reference, held_out, analytic, nbrdf, reference_path, fraction, force, quiet,
                    as_json):
    """Write MERL .binary tables (existing ones are kept unless -f)."""
    from ..corpus.cache import cache_dir
    from ..errors import BrdfzError

    results = []
    if analytic:
        from ..corpus.analytic import materialize_analytic

        folder = out_dir or cache_dir("analytic")
        os.makedirs(folder, exist_ok=True)
        results += materialize_analytic(folder, force=force)
    if nbrdf:
        from ..corpus.nbrdf import NbrdfFits, materialize_nbrdf

        fits = NbrdfFits()
        folder = out_dir or cache_dir("nbrdf")
        os.makedirs(folder, exist_ok=True)
        with Progress(len(fits.names), "materializing NBRDF tables", quiet) as bar:
            for n in fits.names:
                results += materialize_nbrdf(folder, [n], fits, force=force)
                bar.update(1)
    if names or all_reference or held_out:
        from ..corpus.reference import ReferenceModel, materialize
        from ..corpus.split import HELD_OUT

        model = ReferenceModel(reference_path)
        chosen = list(names)
        if all_reference:
            chosen = model.names
        elif held_out:
            chosen += list(HELD_OUT)
        unknown = [n for n in chosen if n not in model.names]
        if unknown:
            raise BrdfzError(f"unknown reference material(s): {', '.join(unknown)}")
        folder = out_dir or cache_dir("reference")
        os.makedirs(folder, exist_ok=True)
        with Progress(len(chosen), "materializing", quiet) as bar:
            for n in chosen:
                results += materialize([n], folder, model, force=force, fraction=fraction)
                bar.update(1)
    if not results:
        raise BrdfzError("nothing to materialize: give NAMES, --all, --held-out, --analytic or --nbrdf")
    rows = [{"name": n, "path": p, "seconds": s} for n, p, s in results]
    if as_json:
        emit_json(rows)
    elif not quiet:
        for r in rows:
            took = "cached" if r["seconds"] is None else f"{r['seconds']:.1f} s"
            click.echo(f"{r['path']}  ({took})")
