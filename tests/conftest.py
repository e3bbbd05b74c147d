"""Two tiers: ``python -m pytest -q`` runs the fast tier (every area through the real CLI, real
ONNX Runtime sessions and real files, in a few minutes); ``--full`` adds the tests marked
``@pytest.mark.slow`` (encodes at full settings, browsers, Mitsuba renders, training, fuzzing at
scale), which is what CI runs (.ci/run, the README's test command). What the modules share is in
helpers.py; the names below stay importable from conftest for the modules that import them here.
"""

import os
from collections.abc import Mapping

import numpy as np
import pytest

import helpers
from helpers import REPO, SHARED, cached_analytic_table, need_shared, shared_path  # noqa: F401


def pytest_addoption(parser):
    parser.addoption("--full", action="store_true", default=False,
                     help="brdfz: run the whole suite, the tests marked slow too (what CI runs)")


def pytest_configure(config):
    helpers.FULL = bool(config.getoption("--full"))


def pytest_report_header(config):
    if config.getoption("--full"):
        return "brdfz: the full suite (--full)"
    return "brdfz: the fast tier; tests marked slow are deselected (--full runs everything, as CI does)"


def _named_tests(config) -> set:
    """Node ids named on the command line (``path::test``): they run in either tier."""
    named = set()
    for arg in config.args:
        if "::" in arg:
            path, rest = arg.split("::", 1)
            rel = os.path.relpath(os.path.abspath(path), str(config.rootpath)).replace(os.sep, "/")
            named.add(f"{rel}::{rest}")
    return named


def pytest_collection_modifyitems(config, items):
    if config.getoption("--full"):
        return
    named = _named_tests(config)

    def deselect(item):
        return item.get_closest_marker("slow") and not any(
            item.nodeid == n or item.nodeid.startswith((n + "[", n + "::")) for n in named)

    slow = [item for item in items if deselect(item)]
    if slow:
        config.hook.pytest_deselected(items=slow)
        items[:] = [item for item in items if not deselect(item)]


@pytest.fixture(scope="session")
def reference_npz():
    return need_shared("data", "npbrdf", "npbrdf_reference.npz")


class _AnalyticTables(Mapping):
    """Every analytic material's table by name, each tabulated on first use (once per session)."""

    def __init__(self):
        from brdfz.corpus.analytic import ANALYTIC_MATERIALS

        self._names = list(ANALYTIC_MATERIALS)

    def __getitem__(self, name):
        if name not in self._names:
            raise KeyError(name)
        return cached_analytic_table(name)

    def __iter__(self):
        return iter(self._names)

    def __len__(self):
        return len(self._names)


@pytest.fixture(scope="session")
def analytic_tables():
    return _AnalyticTables()


@pytest.fixture
def rng():
    return np.random.default_rng(1234)


@pytest.fixture
def memoized_analytic_tables(monkeypatch):
    """Code under test that calls analytic_table() gets the session's cached tables."""
    import brdfz.corpus.analytic as an

    monkeypatch.setattr(an, "analytic_table", cached_analytic_table)

