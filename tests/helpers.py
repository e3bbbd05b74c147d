"""What the test modules share: paths, the brdfz CLI (in this process or as a real process), and
analytic materials written as MERL files.

- ``cli(...)``: the click group in this process (``CliRunner``): ``exit_code``, ``output``.
- ``run_main(...)``: ``brdfz.cli.main.main`` in this process, as the installed entry point runs it
  (library errors as one ``brdfz: error:`` line, the exit status ``main`` gives), captured like a
  process: ``returncode``, ``stdout``, ``stderr``. For tests of what users see, not of the process.
- ``brdfz(...)``: ``python -m brdfz.cli.main`` in a real process, for what only a process shows:
  the exit status of the interpreter, signals, stdin and stdout as pipes, worker processes, locks
  between processes.
- ``analytic_files(folder, names)``: the embedded analytic materials as NAME.binary in ``folder``,
  each tabulated and written once per test session and copied after that.

``FULL`` is True under ``--full`` (the whole suite, as CI runs it; conftest.py sets it).
"""

from __future__ import annotations

import atexit
import contextlib
import os
import shutil
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

import pytest

from brdfz.corpus.analytic import analytic_table as _tabulate_analytic  # before any monkeypatching

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SHARED = os.environ.get("BRDFZ_SHARED") or os.path.join(REPO, "..", "shared")
FULL = False  # --full: conftest.pytest_configure sets it before the test modules are imported


def shared_path(*parts) -> str:
    return os.path.join(SHARED, *parts)


def need_shared(*parts) -> str:
    p = shared_path(*parts)
    if not os.path.exists(p):
        pytest.skip(f"needs ../shared/{'/'.join(parts)} (the project's shared data; CI has it)")
    return p


# ------------------------------------------------------------------------------- analytic tables

_TABLES: dict = {}


def cached_analytic_table(name):
    """An analytic table tabulated once per session (for tests that only read it)."""
    if name not in _TABLES:
        _TABLES[name] = _tabulate_analytic(name)
    return _TABLES[name]


_MERL_DIR: list = []


def analytic_files(folder, names) -> list[Path]:
    """Write each analytic material as ``folder/NAME.binary`` (the bytes ``materialize_analytic``
    writes): tabulated once per session, copied (not linked: tests may damage their copy)."""
    from brdfz.formats.merl import write_merl

    if not _MERL_DIR:
        _MERL_DIR.append(tempfile.mkdtemp(prefix="brdfz-tests-merl-"))
        atexit.register(shutil.rmtree, _MERL_DIR[0], True)
    out = []
    for name in names:
        src = os.path.join(_MERL_DIR[0], f"{name}.binary")
        if not os.path.exists(src):
            write_merl(cached_analytic_table(name), src + ".part", force=True)
            os.replace(src + ".part", src)
        dst = Path(folder) / f"{name}.binary"
        shutil.copyfile(src, dst)
        out.append(dst)
    return out


# --------------------------------------------------------------------------------------- the CLI


def cli(*args, input=None, env=None, catch_exceptions=False):
    """The ``brdfz`` click group in this process; a click ``Result`` (``exit_code``, ``output``)."""
    from click.testing import CliRunner

    from brdfz.cli.main import cli as group

    return CliRunner().invoke(group, [str(a) for a in args], input=input, env=env, catch_exceptions=catch_exceptions)


@dataclass
class Completed:
    """What a process would give: exit status, stdout and stderr (text, or bytes with text=False)."""

    args: list
    returncode: int
    stdout: str | bytes
    stderr: str | bytes


@contextlib.contextmanager
def _cwd(path):
    if path is None:
        yield
        return
    old = os.getcwd()
    os.chdir(path)
    try:
        yield
    finally:
        os.chdir(old)


def reset_click_help_cache():
    """click >= 8.1.8 caches each command's help option with the names of the first context that
    built it (-h/--help when run through ``main``); reset it so that help rendered later in the
    same process (the README's CLI reference test) does not depend on what ran before."""
    from brdfz.cli.main import cli as group

    def walk(cmd):
        if hasattr(cmd, "_help_option"):
            cmd._help_option = None
        for sub in getattr(cmd, "commands", {}).values():
            walk(sub)

    walk(group)


def run_main(*args, input=None, cwd=None, env=None, text=True) -> Completed:
    """``brdfz ARGS`` through the entry point's ``main`` in this process (no interpreter start, the
    model sessions of earlier calls reused); stdout and stderr apart, as a process has them."""
    from click.testing import CliRunner

    from brdfz.cli.main import main

    argv = [str(a) for a in args]
    with _cwd(cwd), CliRunner().isolation(input=input, env=env) as streams:
        try:
            main(argv)
            code = 0
        except SystemExit as e:
            code = e.code if isinstance(e.code, int) else (0 if e.code is None else 1)
        finally:
            reset_click_help_cache()
        out, err = streams[0].getvalue(), streams[1].getvalue()
    if text:
        out, err = out.decode("utf-8", "replace"), err.decode("utf-8", "replace")
    return Completed(["brdfz", *argv], code, out, err)


def brdfz(*args, input=None, cwd=None, env=None, text=True, timeout=900) -> subprocess.CompletedProcess:
    """``python -m brdfz.cli.main ARGS`` in a real process; ``env``: variables added to this one's."""
    full_env = dict(os.environ, **env) if env else None
    return subprocess.run([sys.executable, "-m", "brdfz.cli.main", *map(str, args)], input=input, cwd=cwd,
                          env=full_env, capture_output=True, text=text, timeout=timeout)


def brdfz_process(*args, cwd=None, env=None, **kw) -> subprocess.Popen:
    """``python -m brdfz.cli.main ARGS`` started, not waited for (stdout and stderr piped)."""
    full_env = dict(os.environ, **env) if env else None
    kw.setdefault("stdout", subprocess.PIPE)
    kw.setdefault("stderr", subprocess.PIPE)
    return subprocess.Popen([sys.executable, "-m", "brdfz.cli.main", *map(str, args)], cwd=cwd, env=full_env, **kw)


def ok(r):
    """``r`` (a process or ``run_main`` result) after checking that it exited 0."""
    assert r.returncode == 0, r.stderr if isinstance(r.stderr, str) else r.stderr.decode()
    return r


def one_line_error(r, *parts):
    """Exit status 1 and one ``brdfz: error:`` line on stderr holding each of ``parts``."""
    assert r.returncode == 1, (r.stdout, r.stderr)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("brdfz: error: "), r.stderr
    for p in parts:
        assert p in lines[0], lines[0]
    assert "Traceback" not in r.stderr
