"""Options and helpers shared by commands, following zstd/xz conventions."""

from __future__ import annotations

import json
import sys

import click

force_option = click.option("-f", "--force", is_flag=True, help="Overwrite existing outputs.")
quiet_option = click.option("-q", "--quiet", is_flag=True, help="Print nothing but errors.")
verbose_option = click.option("-v", "--verbose", count=True, help="More detail on stderr.")
json_option = click.option("--json", "as_json", is_flag=True, help="Machine-readable JSON on stdout.")
# Library writers hold LIB.lock while they read, change and rewrite LIB (brdfz.archive.lock).
wait_option = click.option("--wait", "wait", type=click.FloatRange(0), default=60.0, show_default=True,
                           metavar="SECONDS",
                           help="How long to wait for another writer's lock on the library, then fail.")


def make_jobs_option(work: str, note: str = ""):
    """``-j/--jobs N`` for a command whose ``work`` (e.g. "one input") runs in worker processes."""
    return click.option("-j", "--jobs", type=click.IntRange(0), default=1, show_default=True, metavar="N",
                        help=f"Worker processes, {work} each at a time (0 = one per core; at most one per "
                             f"{work.split()[-1]}).{' ' + note if note else ''} Output is the same for every N.")


jobs_option = make_jobs_option("one input", "One encode already keeps about two cores busy.")


def emit_json(obj) -> None:
    click.echo(json.dumps(obj, indent=2, sort_keys=True))


class Progress:
    """A progress bar on stderr when it is a terminal and not quiet; silent otherwise."""

    def __init__(self, total: int, label: str, quiet: bool = False):
        self.enabled = (not quiet) and sys.stderr.isatty()
        self._bar = click.progressbar(length=total, label=label, file=sys.stderr) if self.enabled else None
        if self._bar is not None:
            self._bar.__enter__()

    def clear_line(self) -> None:
        """Make room for a message line: the bar redraws itself on its next update."""
        if self._bar is not None:
            sys.stderr.write("\r\033[K")
            sys.stderr.flush()

    def update(self, n: int) -> None:
        if self._bar is not None:
            self._bar.update(n)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.__exit__(None, None, None)
            self._bar = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
