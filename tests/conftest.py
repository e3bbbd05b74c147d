import os

import numpy as np
import pytest

from brdfz.corpus.analytic import analytic_table as _tabulate_analytic  # before any monkeypatching

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SHARED = os.environ.get("BRDFZ_SHARED") or os.path.join(REPO, "..", "shared")


def shared_path(*parts) -> str:
    return os.path.join(SHARED, *parts)


def need_shared(*parts) -> str:
    p = shared_path(*parts)
    if not os.path.exists(p):
        pytest.skip(f"needs ../shared/{'/'.join(parts)} (the project's shared data; CI has it)")
    return p


@pytest.fixture(scope="session")
def reference_npz():
    return need_shared("data", "npbrdf", "npbrdf_reference.npz")


@pytest.fixture(scope="session")
def analytic_tables():
    from brdfz.corpus.analytic import ANALYTIC_MATERIALS, analytic_table

    return {n: analytic_table(n) for n in ANALYTIC_MATERIALS}


@pytest.fixture
def rng():
    return np.random.default_rng(1234)


_ANALYTIC_MEMO: dict = {}


def cached_analytic_table(name):
    """An analytic table tabulated once per session (for tests that only read it)."""
    if name not in _ANALYTIC_MEMO:
        _ANALYTIC_MEMO[name] = _tabulate_analytic(name)
    return _ANALYTIC_MEMO[name]


@pytest.fixture
def memoized_analytic_tables(monkeypatch):
    """Code under test that calls analytic_table() gets the session's cached tables."""
    import brdfz.corpus.analytic as an

    monkeypatch.setattr(an, "analytic_table", cached_analytic_table)
