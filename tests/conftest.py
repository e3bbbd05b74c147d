import os

import numpy as np
import pytest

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
