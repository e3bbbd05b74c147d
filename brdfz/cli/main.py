"""``brdfz`` entry point. Library errors (``BrdfzError``) become one line on stderr and exit 1."""

from __future__ import annotations

import importlib
import sys

import click

from .. import __version__
from ..errors import BrdfzError

# Modules that define ``register(group)``; each owns one part of the pipeline's commands.
COMMAND_MODULES = (
    "brdfz.cli.corpus_cmds",
    "brdfz.cli.archive_cmds",
    "brdfz.cli.codec_cmds",
    "brdfz.cli.train_cmd",
    "brdfz.cli.model_cmds",
    "brdfz.cli.hypernet_cmd",
    "brdfz.cli.bench_cmd",
    "brdfz.cli.render_cmd",
    "brdfz.cli.edit_cmds",
    "brdfz.cli.convert_cmd",
    "brdfz.cli.export_cmd",
    "brdfz.cli.native_cmd",
    "brdfz.cli.plan_cmd",
)


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, "-V", "--version", prog_name="brdfz")
def cli():
    """brdfz: compress measured BRDFs (MERL .binary, RGL .bsdf) into tiny .brdfz archives."""


for _mod in COMMAND_MODULES:
    importlib.import_module(_mod).register(cli)


def main(argv=None) -> None:
    try:
        cli.main(args=argv, prog_name="brdfz", standalone_mode=False)
    except BrdfzError as e:
        click.echo(f"brdfz: error: {e}", err=True)
        sys.exit(1)
    except click.exceptions.Abort:
        click.echo("brdfz: aborted", err=True)
        sys.exit(130)
    except click.ClickException as e:
        e.show()
        sys.exit(e.exit_code if e.exit_code != 0 else 1)
    except click.exceptions.Exit as e:
        sys.exit(e.exit_code)
    except KeyboardInterrupt:
        click.echo("brdfz: interrupted", err=True)
        sys.exit(130)
    except BrokenPipeError:
        sys.exit(1)
    sys.exit(0)


if __name__ == "__main__":
    main()
