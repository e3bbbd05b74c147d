"""The CLI reference in docs/cli.md, generated from ``--help`` (a test keeps them in sync).

    python -m brdfz.cli.docs            # print the reference
    python -m brdfz.cli.docs --write    # replace it in docs/cli.md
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


INTRO = """# CLI reference

Every `brdfz` command with its options, exactly as `--help` prints them. Each command also answers
`-h`/`--help`; this page is generated from that text, so it cannot drift from the installed tool.
To regenerate it after adding or changing a command:

```sh
python -m brdfz.cli.docs --write
```

For what the commands are for, start with the [README](../README.md); for the archive they read and
write, see [spec/FORMAT.md](../spec/FORMAT.md).
"""


def repo_root() -> str:
    return os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def readme_path() -> str:
    return os.path.join(repo_root(), "README.md")


def cli_doc_path() -> str:
    return os.path.join(repo_root(), "docs", "cli.md")


def main() -> None:
    ref = cli_reference()
    if "--write" not in sys.argv:
        print(ref)
        return
    path = cli_doc_path()
    text = ""
    if os.path.exists(path):
        with open(path) as f:
            text = f.read()
    if BEGIN in text and END in text:
        # Keep whatever prose surrounds the generated part.
        text = text[:text.index(BEGIN)] + ref + text[text.index(END) + len(END):]
    else:
        text = INTRO + "\n" + ref + "\n"
    with open(path, "w") as f:
        f.write(text)


if __name__ == "__main__":
    main()
