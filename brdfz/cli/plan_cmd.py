"""``brdfz plan``: where to measure a BRDF that will be encoded from few samples."""

from __future__ import annotations

import click

from .common import force_option, quiet_option


def register(cli: click.Group) -> None:
    cli.add_command(plan)


@click.command()
@click.argument("n", type=int)
@click.option("-o", "--output", default="-", show_default=True, help="CSV file to write ('-' = stdout).")
@click.option("--vectors", is_flag=True,
              help="Directions as unit vectors wi_x,wi_y,wi_z,wo_x,wo_y,wo_z instead of the angles "
                   "theta_i,phi_i,theta_o,phi_o in degrees.")
@click.option("--model", "model_path", default=None, help="Model folder or shipped model name (default: npbrdf).")
@force_option
@quiet_option
def plan(n, output, vectors, model_path, force, quiet):
    """Write N measurement directions (a CSV, one direction pair per row) chosen so that
    `brdfz encode` reconstructs a whole BRDF best from them.

    Measure f_r (linear RGB, 1/sr) at each row, add the columns r,g,b and encode the file as it is:
    `brdfz encode measured.csv`. The plan is learned from the model's training materials and is
    the same on every run; the first N rows of a longer plan are the N-row plan
    (docs/samples.md).
    """
    from ..api import load_model
    from ..fileio import atomic_output
    from ..formats.samples import format_rows
    from ..plan import plan_rows

    runtime = load_model(model_path)
    columns, rows = plan_rows(n, runtime, vectors=vectors)
    text = format_rows(columns, rows).encode()
    with atomic_output(output, force=force) as f:
        f.write(text)
    if not quiet and output != "-":
        click.echo(f"{output}: {n} direction pairs ({', '.join(columns)})", err=True)
