"""Where the shared development data lives: ``$BRDFZ_SHARED`` or ``../shared`` next to the repo.

Nothing from there is ever copied into the project; it is read at run time and everything that
needs it skips cleanly when it is absent.
"""

from __future__ import annotations

import os

SHARED_ENV = "BRDFZ_SHARED"


def repo_root() -> str:
    return os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def shared_dir() -> str | None:
    """The shared data folder, or None when it is not there."""
    env = os.environ.get(SHARED_ENV)
    candidates = [env] if env else []
    candidates.append(os.path.join(repo_root(), "..", "shared"))
    for c in candidates:
        if c and os.path.isdir(c):
            return os.path.abspath(c)
    return None


def shared_path(*parts: str) -> str | None:
    """A path under the shared folder if it exists, else None."""
    root = shared_dir()
    if root is None:
        return None
    p = os.path.join(root, *parts)
    return p if os.path.exists(p) else None
