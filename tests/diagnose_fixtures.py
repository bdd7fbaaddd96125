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


TIMED_KEYS = ("seconds", "elapsed_s")
"""diagnosis.json's wall times: reported, read by nothing (docs/diagnose.md)."""


def untimed(x):
    """A diagnosis.json (or part of one) without its wall times."""
    if isinstance(x, dict):
        return {k: untimed(v) for k, v in x.items() if k not in TIMED_KEYS}
    if isinstance(x, list):
        return [untimed(v) for v in x]
    return x


def assert_same_diagnosis(got: dict, ref: dict, rel: float = 1e-9, where: str = "") -> None:
    """Every key of ``got`` (a diagnosis.json, wall times aside) is in ``ref`` with the same
    value: numbers to ``rel`` relative, everything else exactly (JSON's null for a value
    that is not finite)."""
    if isinstance(got, dict):
        assert isinstance(ref, dict), where
        for k, v in got.items():
            if k in TIMED_KEYS:
                continue
            assert k in ref, f"{where}.{k}"
            assert_same_diagnosis(v, ref[k], rel, f"{where}.{k}")
    elif isinstance(got, (list, tuple)):
        assert isinstance(ref, list) and len(got) == len(ref), where
        for i, (a, b) in enumerate(zip(got, ref)):
            assert_same_diagnosis(a, b, rel, f"{where}[{i}]")
    elif isinstance(got, float) and not isinstance(got, bool):
        if not math.isfinite(got):
            assert ref is None, where
        else:
            assert isinstance(ref, (int, float)) and abs(got - ref) <= rel * max(abs(got), abs(ref), 1e-300), \
                (where, got, ref)
    else:
        assert got == ref, (where, got, ref)
