"""README's "Speed" section quotes bench_baseline.py's output as the script prints it.

No timing is asserted here: the test checks that the quoted block has the script's lines
in order (from the script's own templates), that its figures agree with each other, and
that the quoted measurement meets the goals the script states.
"""

from __future__ import annotations

import importlib.util
import re
import string
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def bench():
    spec = importlib.util.spec_from_file_location(
        "bench_baseline", ROOT / "validation" / "benchmarks" / "bench_baseline.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _pattern(template: str) -> str:
    """A regex matching what ``template.format(...)`` prints, one named group per field."""
    parts = []
    for literal, name, _spec, _conv in string.Formatter().parse(template):
        parts.append(re.escape(literal))
        if name is not None:
            parts.append(f"(?P<{name}>.+?)")
    return "".join(parts)


def _number(text: str) -> float:
    return float(text.replace(",", ""))


@pytest.fixture(scope="module")
def quoted(bench) -> dict[str, str]:
    """The fields of README's quoted block, parsed with the script's templates."""
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    section = readme.split("\n## Speed", 1)[1].split("\n## ", 1)[0]
    block = re.search(r"bench_baseline\.py`.*?```text\n(.*?)```", section, flags=re.S).group(1)
    lines = block.splitlines()
    assert len(lines) == len(bench.LINES), lines
    fields = {}
    for line, template in zip(lines, bench.LINES):
        m = re.fullmatch(_pattern(template), line)
        assert m, f"README line {line!r} is not what the script prints: {template!r}"
        fields.update(m.groupdict())
    return fields


def test_quoted_figures_agree_with_each_other(quoted):
    work = _number(quoted["nstep"]) * _number(quoted["batch"])
    for who in ("runner", "bare"):
        t_min, t_median = _number(quoted[f"{who}_min"]), _number(quoted[f"{who}_median"])
        assert t_min <= t_median
        assert _number(quoted[f"{who}_sps"]) == pytest.approx(work / t_min, rel=1e-3)  # min to 3 decimals
    ratio = _number(quoted["bare_min"]) / _number(quoted["runner_min"])
    assert _number(quoted["ratio"]) == pytest.approx(ratio, abs=2e-3)
    assert _number(quoted["validate_min"]) <= _number(quoted["validate_median"])
    assert _number(quoted["repeat"]) >= 5 and _number(quoted["bare_min"]) >= 0.9  # long enough samples


def test_quoted_measurement_meets_the_goals(bench, quoted):
    assert _number(quoted["ratio_goal"]) == bench.RATIO_GOAL
    assert _number(quoted["validate_goal"]) == bench.VALIDATE_GOAL_S
    assert _number(quoted["ratio"]) >= bench.RATIO_GOAL
    assert _number(quoted["validate_min"]) <= bench.VALIDATE_GOAL_S
