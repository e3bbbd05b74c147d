"""The user docs stay readable and connected: README stays short, and every relative link resolves."""

import glob
import os
import re

from brdfz.cli.docs import readme_path

REPO = os.path.dirname(readme_path())
# [text](target) and ![alt](target); the target ends at whitespace or ')'.
LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)\)")


def doc_files() -> list[str]:
    return [readme_path()] + sorted(glob.glob(os.path.join(REPO, "docs", "*.md")))


def test_readme_is_short():
    with open(readme_path()) as f:
        n = len(f.read().splitlines())
    assert n <= 320, f"README.md has {n} lines: move detail into docs/ (see the README's Documentation list)"


def test_relative_links_point_to_existing_files():
    broken = []
    for path in doc_files():
        with open(path) as f:
            text = f.read()
        # Code spans and blocks show commands, not links.
        text = re.sub(r"```.*?```", "", text, flags=re.S)
        text = re.sub(r"`[^`\n]*`", "", text)
        for target in LINK.findall(text):
            if re.match(r"[a-z][a-z0-9+.-]*:", target) or target.startswith("#"):
                continue  # a URL or a link within the page
            file_part = target.split("#", 1)[0]
            if not os.path.exists(os.path.join(os.path.dirname(path), file_part)):
                broken.append(f"{os.path.relpath(path, REPO)}: {target}")
    assert not broken, "links to missing files:\n" + "\n".join(broken)
