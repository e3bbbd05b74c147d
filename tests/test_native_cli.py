"""brdfzc's command line: help on stdout with exit 0 (per command too), --version, "-" for the
archive on stdin, non-finite directions refused with the line or argument named, a directory
named as one; a command line it cannot use gets the usage on stderr and exit status 2."""

from __future__ import annotations

import json
import os
import subprocess

import pytest

from native_support import VECTORS, build_native

LIBRARY = os.path.join(VECTORS, "golden", "v2-library.brdfz")
MAINNET = "blue-acrylic.mlp"  # the mainnet entry of v2-library.brdfz
PAIR = ["0.6", "0", "0.8", "-0.6", "0", "0.8"]


@pytest.fixture(scope="module")
def native(tmp_path_factory):
    return build_native(tmp_path_factory)


def _run(native, *args, stdin: bytes | str | None = None, cwd=None) -> subprocess.CompletedProcess:
    text = not isinstance(stdin, bytes)
    return subprocess.run([native.brdfzc, *args], input=stdin, capture_output=True, text=text, cwd=cwd,
                          timeout=60)


@pytest.mark.parametrize("flag", ["--help", "-h"])
def test_help_goes_to_stdout_with_exit_0(native, flag):
    r = _run(native, flag)
    assert (r.returncode, r.stderr) == (0, "")
    assert r.stdout.startswith("usage: brdfzc info [--json] FILE\n")
    for text in ("brdfzc eval FILE ENTRY", "--version", "COMMAND --help", '"-"'):
        assert text in r.stdout


@pytest.mark.parametrize("command", ["info", "eval"])
@pytest.mark.parametrize("flag", ["--help", "-h"])
def test_each_command_has_its_help(native, command, flag, tmp_path):
    for args in ([command, flag], [command, LIBRARY, flag]):
        r = _run(native, *args, cwd=tmp_path)
        assert (r.returncode, r.stderr) == (0, ""), r.stderr  # not taken as a file name
        assert r.stdout.startswith(f"usage: brdfzc {command} ")
        assert "cannot open" not in r.stdout
    # after "--" it is a file name
    r = _run(native, "info", "--", flag, cwd=tmp_path)
    assert r.returncode == 1 and r.stderr == f"brdfzc: {flag}: io: cannot open the file\n"


@pytest.mark.parametrize("args, message", [
    ([], None),
    (["bogus", LIBRARY], "unknown command 'bogus'"),
    (["--frob"], "unknown option '--frob'"),
    (["info"], "info needs a FILE"),
    (["info", LIBRARY, LIBRARY], "info takes one FILE"),
    (["info", "--frob", LIBRARY], "unknown option '--frob'"),
    (["eval", LIBRARY], "eval takes FILE ENTRY"),
    (["eval", LIBRARY, MAINNET, "0.6", "0"], "eval takes FILE ENTRY"),
    (["eval", LIBRARY, MAINNET, "--json"], "unknown option '--json'"),
])
def test_a_command_line_it_cannot_use_exits_2_with_the_usage(native, args, message):
    r = _run(native, *args)
    assert r.returncode == 2 and r.stdout == ""
    assert "usage: brdfzc info [--json] FILE\n" in r.stderr
    if message:
        assert r.stderr.startswith(f"brdfzc: {message}")


def test_version(native):
    r = _run(native, "--version")
    assert (r.returncode, r.stderr) == (0, "")
    assert r.stdout.startswith("brdfzc ") and "(libbrdfz " in r.stdout and r.stdout.count("\n") == 1


# ------------------------------------------------------------------------------ "-": stdin


def test_info_reads_the_archive_from_stdin(native):
    data = open(LIBRARY, "rb").read()
    by_path = _run(native, "info", LIBRARY)
    r = _run(native, "info", "-", stdin=data)
    assert (r.returncode, r.stderr) == (0, b"")
    assert r.stdout.decode() == by_path.stdout.replace(f"{LIBRARY}:", "(stdin):", 1)
    r = _run(native, "info", "--json", "-", stdin=data)
    assert r.returncode == 0
    assert json.loads(r.stdout) == json.loads(_run(native, "info", "--json", LIBRARY).stdout)


def test_a_malformed_archive_on_stdin_is_reported_as_from_stdin(native):
    path = os.path.join(VECTORS, "malformed", "entry-check-flipped.brdfz")
    r = _run(native, "info", "-", stdin=open(path, "rb").read())
    assert r.returncode == 1 and r.stdout == b""
    assert r.stderr.startswith(b"brdfzc: (stdin): checksum: ") and r.stderr.count(b"\n") == 1
    r = _run(native, "info", "-", stdin=b"")
    assert r.returncode == 1 and r.stderr.startswith(b"brdfzc: (stdin): truncated: ")


def test_a_pipe_opens_by_name(native):
    """brdfz_open_file reads what has no size to seek to (a pipe)."""
    if not os.path.exists("/dev/stdin"):
        pytest.skip("no /dev/stdin")
    r = subprocess.run(f"cat {LIBRARY} | {native.brdfzc} info /dev/stdin", shell=True, capture_output=True, text=True)
    assert (r.returncode, r.stderr) == (0, "")
    assert r.stdout.splitlines()[1:] == _run(native, "info", LIBRARY).stdout.splitlines()[1:]


def test_eval_takes_one_pair_as_arguments_and_the_archive_from_stdin(native):
    from_lines = _run(native, "eval", LIBRARY, MAINNET, stdin=" ".join(PAIR) + "\n")
    assert from_lines.returncode == 0 and len(from_lines.stdout.split()) == 3
    assert float(from_lines.stdout.split()[0]) > 0
    r = _run(native, "eval", LIBRARY, MAINNET, *PAIR)
    assert (r.returncode, r.stdout, r.stderr) == (0, from_lines.stdout, "")
    r = _run(native, "eval", "-", MAINNET, *PAIR, stdin=open(LIBRARY, "rb").read())
    assert (r.returncode, r.stdout.decode(), r.stderr) == (0, from_lines.stdout, b"")
    # the archive and the direction lines cannot both come from stdin
    r = _run(native, "eval", "-", MAINNET, stdin=open(LIBRARY, "rb").read())
    assert r.returncode == 2 and r.stdout == b"" and b"give the direction pair as six numbers" in r.stderr


# ------------------------------------------------------------------------------ non-finite input


@pytest.mark.parametrize("value", ["nan", "NaN", "-nan", "inf", "-inf", "Infinity", "1e39"])
def test_eval_refuses_a_non_finite_direction_on_stdin(native, value):
    lines = " ".join(PAIR) + "\n" + " ".join(PAIR[:2] + [value] + PAIR[3:]) + "\n"
    r = _run(native, "eval", LIBRARY, MAINNET, stdin=lines)
    assert r.returncode == 1 and r.stdout == ""
    assert r.stderr == f"brdfzc: {LIBRARY}: stdin line 2: wi.z: not a finite float32 value: '{value}'\n"


@pytest.mark.parametrize("value", ["nan", "-inf", "1e39"])
def test_eval_refuses_a_non_finite_direction_argument(native, value):
    r = _run(native, "eval", LIBRARY, MAINNET, *PAIR[:3], value, *PAIR[4:])
    assert r.returncode == 1 and r.stdout == ""
    assert r.stderr == f"brdfzc: {LIBRARY}: argument wo.x: not a finite float32 value: '{value}'\n"
    r = _run(native, "eval", LIBRARY, MAINNET, *PAIR[:3], "0.5x", *PAIR[4:])
    assert r.returncode == 1 and r.stderr == f"brdfzc: {LIBRARY}: argument wo.x: not a number: '0.5x'\n"


# ------------------------------------------------------------------------------ a directory


@pytest.mark.parametrize("args", [["info"], ["info", "--json"], ["eval", "DIR", MAINNET]])
def test_a_directory_is_named_as_one(native, tmp_path, args):
    folder = str(tmp_path)
    args = [folder if a == "DIR" else a for a in args] + ([] if "DIR" in args else [folder])
    r = _run(native, *args)
    assert r.returncode == 1 and r.stdout == ""
    assert r.stderr == f"brdfzc: {folder}: io: is a directory, not a file\n"
