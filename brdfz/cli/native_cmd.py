"""``brdfz native``: where the shipped C library's sources are, for a build system.

    make -C "$(brdfz native --path)" BUILD=/tmp/brdfz-native     # libbrdfz.a, brdfzc
    cc $(brdfz native --cflags) app.c /tmp/brdfz-native/libbrdfz.a -lzstd -lm
"""

from __future__ import annotations

import os

import click

NATIVE_DIR = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "native")


def register(cli: click.Group) -> None:
    cli.add_command(native)


@click.command("native")
@click.option("--path", "what", flag_value="path", default=True,
              help="Print the folder of the C library (brdfz/native: Makefile, include/, src/).")
@click.option("--cflags", "what", flag_value="cflags", help="Print the compiler flag that finds brdfz.h.")
def native(what: str) -> None:
    """The C library that reads .brdfz archives (docs/native.md): where its sources are."""
    if what == "cflags":
        click.echo(f"-I{os.path.join(NATIVE_DIR, 'include')}")
    else:
        click.echo(NATIVE_DIR)
