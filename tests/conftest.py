"""Shared fixtures: the reference rig, a seeded RNG, the repository root as cwd."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(autouse=True, scope="session")
def _repo_cwd():
    """Tests address scene files relative to the repository root."""
    old = os.getcwd()
    os.chdir(ROOT)
    yield
    os.chdir(old)


@pytest.fixture(scope="session")
def rig():
    from pwb.rig import load_rig

    return load_rig(ROOT / "scenes" / "rigs" / "reference.toml")


@pytest.fixture
def rng():
    return np.random.default_rng(1234)
