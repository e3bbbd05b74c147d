"""``brdfz import-model``: the paper's released NP model as a brdfz model folder (needs ``onnx``)."""

from __future__ import annotations

import click

from .common import force_option, quiet_option


def register(cli: click.Group) -> None:
    cli.add_command(import_model)


@click.command("import-model")
@click.argument("npz", type=click.Path(dir_okay=False))
@click.option("-o", "--out-dir", required=True, type=click.Path(file_okay=False),
              help="Model folder to write (ONNX graphs, model.json).")
@click.option("--name", default="npbrdf-zheng2021", show_default=True, help="Model name/version.")
@click.option("--int8", is_flag=True, help="Also write decoder_int8.onnx (for measurements; table decodes stay fp32).")
@force_option
@quiet_option
def import_model(npz, out_dir, name, int8, force, quiet):
    """Convert the released NPs-BRDF weights (npbrdf_reference.npz) into a brdfz model folder.

    Writes encoder, aggregator and decoder ONNX graphs and model.json with the model's conventions
    (feature map, value mapping, encoder input, RGL convention), its trait directions and its
    provenance. The shipped brdfz/models/npbrdf is this command's output plus the model card and
    the MIT notice.
    """
    import os

    from ..errors import BrdfzError

    try:
        import onnx  # noqa: F401
    except ImportError:
        raise BrdfzError("import-model needs the onnx package: pip install 'brdfz[train]'") from None
    if not os.path.isfile(npz):
        raise BrdfzError("no such file", npz)
    from ..model.import_npbrdf import convert

    manifest = convert(npz, out_dir, name=name, force=force, int8=int8)
    if not quiet:
        click.echo(f"{npz} -> {out_dir} ({manifest['name']}, decoder {manifest['decoder_sha256'][:16]}..., "
                   f"{len(manifest.get('traits', {}).get('names', []))} traits)", err=True)
