"""``diagnose`` tells friction that grows with the load from a constant one (issue 16,
item 5; the cases of ``validation/load_friction.py``): the paper's falls without and with
the 50 g load (stated in the loaded run's ``# payload:``), push and pull, with
``load_friction`` or ``coulomb_friction`` at the column pivot hidden. In both directions
the right one is named with its value, the data are explained, and the other scores worse
by more than the margin and leaves the RMSE above what explained allows. The default suite
runs each direction on the two frictions at every joint (the session's
``load_friction_runs``, whose figures tests/test_quotes.py checks against
docs/diagnose.md's quotes); the whole catalogue is ``-m slow``.
"""

from __future__ import annotations

import json

import pytest
import quote_sources

from platform_sim import simulation, stepping
from platform_sim.diagnose import report

LF = quote_sources.load_friction_cases()


@pytest.mark.parametrize("name", list(LF.CASES))
def test_the_right_friction_is_named_in_both_directions(name, load_friction_runs):
    true, d, _ = load_friction_runs[name]
    out = LF.outcome(true, d)
    assert LF.check(name, out) == [], (out, d.verdict())


@pytest.mark.slow
@pytest.mark.parametrize("name", list(LF.CASES))
def test_the_right_friction_is_named_on_the_whole_catalogue(name):
    true, d, _ = LF.diagnosed(name, True)
    out = LF.outcome(true, d)
    assert LF.check(name, out) == [], (out, d.verdict())


def test_the_report_writes_and_does_not_simulate(tmp_path, monkeypatch, load_friction_runs):
    """Issue 16 item 6: the report writes what the stages decided; platform_updated.xml's
    replay is diagnose's own check (in diagnosis.json), so no rollout runs while writing,
    and the file records the run's known load."""
    _, d, _ = load_friction_runs["load_friction"]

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
