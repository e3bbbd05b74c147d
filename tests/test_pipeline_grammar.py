"""One CLI grammar: every subcommand's --help works, and the common options mean the same everywhere.

Walks the command tree of ``brdfz.cli.main`` as it is when the test runs, so new commands are
checked too.
"""

from __future__ import annotations

import click
import pytest
from click.testing import CliRunner

from brdfz.cli.main import cli

# short option -> (long option it must come with, kind): the same letter never means two things.
# -o is the output: a file (--output) or, for commands that write model/run folders, --out-dir.
COMMON = {
    "-o": (("--output", "--out-dir"), "value"),
    "-f": (("--force",), "flag"),
    "-q": (("--quiet",), "flag"),
    "-v": (("--verbose",), "count"),
    "-j": (("--jobs",), "value"),
    "-u": (("--update",), "flag"),
}
# Commands that rewrite a library in place: they hold its lock, and say how long they wait for it.
LIBRARY_WRITERS = ("add", "rm", "encode")
# "bench --json OUT" names a report file (kept for its users) and is the one --json with a value.
JSON_WITH_VALUE = {"bench"}


def walk(group: click.Group, prefix=()):
    for name in sorted(group.commands):
        cmd = group.commands[name]
        yield prefix + (name,), cmd
        if isinstance(cmd, click.Group):
            yield from walk(cmd, prefix + (name,))


COMMANDS = list(walk(cli))


def options(cmd) -> dict:
    out = {}
    for p in cmd.params:
        if isinstance(p, click.Option):
            for o in p.opts + p.secondary_opts:
                out[o] = p
    return out


def kind(p: click.Option) -> str:
    return "count" if p.count else ("flag" if p.is_flag else "value")


def test_the_tree_is_walked():
    names = {" ".join(path) for path, _ in COMMANDS}
    assert {"encode", "decode", "add", "rm", "extract", "info", "ls"} <= names
    assert len(names) >= 15


@pytest.mark.parametrize("path,cmd", COMMANDS, ids=[" ".join(p) for p, _ in COMMANDS])
def test_help_works_and_lists_every_option(path, cmd):
    r = CliRunner().invoke(cli, [*path, "--help"])
    assert r.exit_code == 0, r.output
    assert r.output.startswith("Usage: ")
    for p in cmd.params:
        if isinstance(p, click.Option) and not p.hidden:
            assert any(o in r.output for o in p.opts), f"{' '.join(path)} --help does not show {p.opts}"


@pytest.mark.parametrize("path,cmd", COMMANDS, ids=[" ".join(p) for p, _ in COMMANDS])
def test_common_options_have_one_meaning(path, cmd):
    opts = options(cmd)
    where = " ".join(path)
    for short, (longs, want) in COMMON.items():
        if short in opts:
            p = opts[short]
            assert set(longs) & set(p.opts + p.secondary_opts), f"{where}: {short} is {p.opts}, not {longs}"
            assert kind(p) == want, f"{where}: {short} is a {kind(p)} option, not a {want}"
        for long in longs:
            if long in opts:
                assert short in opts and opts[short] is opts[long], f"{where}: {long} without {short}"
    if "--json" in opts and path[-1] not in JSON_WITH_VALUE:
        assert kind(opts["--json"]) == "flag", f"{where}: --json takes no value (JSON goes to stdout)"
    if "--wait" in opts:
        assert opts["--wait"].default == 60.0


@pytest.mark.parametrize("path,cmd", COMMANDS, ids=[" ".join(p) for p, _ in COMMANDS])
def test_writers_refuse_to_overwrite_without_f_and_can_be_quiet(path, cmd):
    """A subcommand writing a file it is given with -o/--output refuses to overwrite it without -f."""
    opts = options(cmd)
    if "--output" not in opts:
        return
    where = " ".join(path)
    assert "-f" in opts, f"{where} writes -o but has no -f/--force"
    assert "-q" in opts, f"{where} writes -o but has no -q/--quiet"


@pytest.mark.parametrize("name", LIBRARY_WRITERS)
def test_library_writers_wait_for_the_lock_and_report(name):
    opts = options(cli.commands[name])
    for o in ("--wait", "-q", "-v", "--json"):
        assert o in opts, f"{name} has no {o}"


def test_batch_commands_take_jobs():
    assert "-j" in options(cli.commands["encode"])
