"""``diagnose`` tells friction that grows with the load from a constant one (issue 16,
item 5; the cases of ``validation/load_friction.py``): the paper's falls without and with
the 50 g load (stated in the loaded run's ``# payload:``), push and pull, with
``load_friction`` or ``coulomb_friction`` at the column pivot hidden. In both directions
the right one is named with its value, the data are explained, and the other scores worse
by more than the margin. The default suite runs each direction on the two frictions at
every joint they apply to; the whole catalogue is ``-m slow``.
"""

from __future__ import annotations

import importlib.util
import json
from functools import lru_cache
from pathlib import Path

import pytest

from platform_sim import simulation, stepping
from platform_sim.diagnose import report

ROOT = Path(__file__).resolve().parents[1]


def _module():
    spec = importlib.util.spec_from_file_location("load_friction_cases", ROOT / "validation" / "load_friction.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


LF = _module()


@lru_cache(maxsize=None)
def diagnosed(name: str, full: bool):
    return LF.diagnosed(name, full)


@pytest.mark.parametrize("name", list(LF.CASES))
def test_the_right_friction_is_named_in_both_directions(name):
    true, d, _ = diagnosed(name, False)
    out = LF.outcome(true, d)
    assert LF.check(name, out) == [], (out, d.verdict())


@pytest.mark.slow
@pytest.mark.parametrize("name", list(LF.CASES))
def test_the_right_friction_is_named_on_the_whole_catalogue(name):
    true, d, _ = diagnosed(name, True)
    out = LF.outcome(true, d)
    assert LF.check(name, out) == [], (out, d.verdict())


def test_the_report_writes_and_does_not_simulate(tmp_path, monkeypatch):
    """Issue 16 item 6: the report writes what the stages decided; platform_updated.xml's
    replay is diagnose's own check (in diagnosis.json), so no rollout runs while writing,
    and the file records the run's known load."""
    _, d, _ = diagnosed("load_friction", False)

    def no(*args, **kwargs):
        raise AssertionError("the report simulated")

    monkeypatch.setattr(simulation, "rollout_runs", no)
    monkeypatch.setattr(stepping, "rollout", no)
    j = report.write(d, tmp_path / "out", render=False)
    assert j["updated_model_replay"]["passed"] and j["updated_model_replay"] == d.replay.to_json()
    written = json.loads((tmp_path / "out" / "diagnosis.json").read_text())
    assert [r["payload"] for r in written["runs"]] == [[], [dict(LF.LOAD.values)], [], []]
    xml = (tmp_path / "out" / "platform_updated.xml").read_text()
    assert "fall_load_50g: payload:mass=0.05" in xml and "load_friction@column_pivot_0" in xml


# ---------------------------------------------------------------------------------------
# the figures docs/diagnose.md quotes (validation/quotes/load_friction.json)

_BLOCK = r"<!-- q:load_friction\.([\w.]+) -->(.*?)<!-- /q -->"


def _saved() -> dict:
    return json.loads(LF.SAVED.read_text())["figures"]


def _holds(rule: str, got, value) -> bool:
    """A regenerated figure against its quote (the rules of TEAM.md's quotes convention)."""
    kind, _, arg = rule.partition(":")
    if kind == "eq":
        return got == value
    if kind == "rel":
        return abs(got - value) <= float(arg) * abs(value)
    if kind == "abs":
        return abs(got - value) <= float(arg)
    if kind == "le":
        return got <= float(arg)
    if kind == "ge":
        return got >= float(arg)
    raise ValueError(rule)


def test_the_docs_quote_the_saved_figures():
    import re

    doc = (ROOT / "docs" / "diagnose.md").read_text(encoding="utf-8")
    blocks = re.findall(_BLOCK, doc, flags=re.S)
    figures = _saved()
    assert {k for k, _ in blocks} == set(figures)
    for key, text in blocks:
        assert text == figures[key]["text"], key


@pytest.mark.parametrize("name", list(LF.CASES))
def test_the_saved_figures_are_regenerated(name):
    """The default suite's runs give the saved figures (its first round's scores are the
    whole catalogue's), each within its check; the timings are not regenerated."""
    true, d, _ = diagnosed(name, False)
    got = LF.quotes(name, LF.outcome(true, d))
    for key, fig in _saved().items():
        if key.startswith(f"{name}.") and fig["check"] != "timing":
            assert _holds(fig["check"], got[key]["value"], fig["value"]), (key, got[key], fig)
