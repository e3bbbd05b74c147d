"""Where generated tables live: a git-ignored cache folder ($BRDFZ_CACHE or ./.cache/brdfz)."""

import os


def cache_dir(*parts: str) -> str:
    root = os.environ.get("BRDFZ_CACHE") or os.path.join(os.getcwd(), ".cache", "brdfz")
    path = os.path.join(root, *parts)
    os.makedirs(path, exist_ok=True)
    return path
