"""The docs stay true: docs/cli.md is the real --help, and CI runs README's test command."""

import os
import re

from brdfz.cli.docs import cli_doc_path, cli_reference, readme_path

REPO = os.path.dirname(readme_path())


def read(path: str) -> str:
    with open(path) as f:
        return f.read()


def test_cli_reference_matches_help():
    assert cli_reference() in read(cli_doc_path()), \
        "docs/cli.md is stale: run python -m brdfz.cli.docs --write"


def test_ci_runs_the_readme_test_command():
    m = re.search(r"<!-- test-command -->\s*```(?:sh|bash)?\n(.+?)\n```", read(readme_path()), re.S)
    assert m, "README has no marked test command"
    with open(os.path.join(REPO, ".ci", "run")) as f:
        assert m.group(1).strip() in f.read()
