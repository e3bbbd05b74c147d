"""README stays true: its CLI reference is the real --help, and CI runs its test command."""

import os
import re

from brdfz.cli.docs import cli_reference, readme_path

REPO = os.path.dirname(readme_path())


def readme() -> str:
    with open(readme_path()) as f:
        return f.read()


def test_cli_reference_matches_help():
    assert cli_reference() in readme(), "README's CLI reference is stale: run python -m brdfz.cli.docs --write"


def test_ci_runs_the_readme_test_command():
    m = re.search(r"<!-- test-command -->\s*```(?:sh|bash)?\n(.+?)\n```", readme(), re.S)
    assert m, "README has no marked test command"
    with open(os.path.join(REPO, ".ci", "run")) as f:
        assert m.group(1).strip() in f.read()
