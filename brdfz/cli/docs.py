"""The CLI reference section of README.md, generated from ``--help`` (a test keeps them in sync).

    python -m brdfz.cli.docs            # print the section
    python -m brdfz.cli.docs --write    # replace it in README.md
"""

from __future__ import annotations

import os
import sys

import click

BEGIN = "<!-- cli-reference: begin (python -m brdfz.cli.docs --write) -->"
END = "<!-- cli-reference: end -->"


def _help(cmd: click.Command, path: list[str]) -> str:
    from .main import cli

    # The root group's context settings (-h as well as --help), whatever contexts ran before.
    ctx = click.Context(cmd, info_name=" ".join(path), terminal_width=100, max_content_width=100,
                        **cli.context_settings)
    return cmd.get_help(ctx)


def cli_reference() -> str:
    from .main import cli

    parts = [BEGIN, ""]

    def walk(cmd, path):
        parts.append(f"### `{' '.join(path)}`\n\n```\n{_help(cmd, path)}\n```\n")
        if isinstance(cmd, click.Group):
            for name in sorted(cmd.commands):
                walk(cmd.commands[name], path + [name])

    walk(cli, ["brdfz"])
    parts.append(END)
    return "\n".join(parts)


def readme_path() -> str:
    return os.path.join(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))), "README.md")


def main() -> None:
    ref = cli_reference()
    if "--write" not in sys.argv:
        print(ref)
        return
    path = readme_path()
    with open(path) as f:
        text = f.read()
    if BEGIN in text and END in text:
        text = text[:text.index(BEGIN)] + ref + text[text.index(END) + len(END):]
    else:
        text = text.rstrip() + "\n\n## CLI reference\n\n" + ref + "\n"
    with open(path, "w") as f:
        f.write(text)


if __name__ == "__main__":
    main()
