"""Fixtures of the diagnose unit tests (imported by tests/test_diagnose_*.py; kept out of
conftest.py, which belongs to the whole suite)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from platform_sim import PAPER, data
from platform_sim import diagnose as dg

START = math.radians(-13.0)


def series_of(theta: np.ndarray, rate: float = 1000.0, force: float = 0.0) -> list[dg.Series]:
    """One prepared run with these θ samples [rad] at ``rate`` [Hz]."""
    t = np.arange(len(theta)) / rate
    m = data.Measurement(t, np.asarray(theta, dtype=float), np.full(len(theta), force), metadata={"name": "run"})
    return dg.prepare([m], PAPER)


@pytest.fixture
def still_series():
    """A run of 10 samples that stays within 1 mrad of -13° (noise 0.3 mrad)."""
    rng = np.random.default_rng(0)
    return series_of(START + 3e-4 * rng.normal(size=10))


@pytest.fixture
def swing_series():
    """A run of 300 samples swinging from -13° to +13° (noise 0.3 mrad)."""
    rng = np.random.default_rng(1)
    theta = START * np.cos(np.linspace(0, math.pi, 300)) + 3e-4 * rng.normal(size=300)
    return series_of(theta)
