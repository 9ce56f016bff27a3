"""Shared fixtures: robots are loaded once per session from installed packages."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

import papc

PANDA_FINGERS = ("panda_finger_joint1", "panda_finger_joint2")


def shared_dir() -> Path:
    """The project's ../shared folder (reference vectors), wherever the clone is."""
    env = os.environ.get("PAPC_SHARED")
    if env:
        return Path(env)
    here = Path(__file__).resolve()
    for parent in here.parents:
        cand = parent / "shared"
        if (cand / "vectors").is_dir():
            return cand
    return here.parents[2] / "shared"


@pytest.fixture(scope="session")
def panda() -> papc.Robot:
    return papc.load_robot("panda", locked_joints=PANDA_FINGERS)


@pytest.fixture(scope="session")
def ur5() -> papc.Robot:
    return papc.load_robot("ur5")


@pytest.fixture(scope="session")
def baxter() -> papc.Robot:
    return papc.load_robot("baxter")


@pytest.fixture(scope="session")
def dual_xyz() -> papc.Robot:
    return papc.load_robot("dual_xyz")


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)
