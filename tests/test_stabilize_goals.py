"""The goals of the stabilization bench (issue 9, issue 19 items 4 and 5), on the goal runs
that docs/stabilize.md §4 quotes (``quote_sources.run_stabilize``, shared with
tests/test_quotes.py, which checks each quoted figure against them)."""

from __future__ import annotations

import pytest
import quote_sources

from platform_sim.stabilize import metrics, rejection


def test_goals_are_met(stabilize_goals):
    """On the steady window of the goal runs: attenuation ≤ 0.05 within the force limit
    under the 1° 2 Hz pitch, the gait blur ≥ 5× lower than hold's, and at 5 kHz a blur p95
    ≤ 1 px; the jitter goal of issue 19 (≤ 0.01° RMS under the pitch)."""
    st = {k: m["steady"] for k, m in stabilize_goals.items()}
    p = stabilize_goals["pitch"]
    assert st["pitch"]["attenuation_rate"] <= 0.05 and p["saturated_fraction"] == 0 and p["force_peak_n"] < 2
    assert st["hold"]["blur_px_p95_any_phase"] >= 5 * st["lqr"]["blur_px_p95_any_phase"]
    assert st["lqr5k"]["blur_px_p95_any_phase"] <= 1.0
    assert st["pitch"]["platform_angle_jitter_rms_deg"] <= 0.01
    # The 1 kHz floor: a frame whose exposure starts at a footfall blurs at least this.
    assert stabilize_goals["lqr"]["blur_px_max"] >= rejection.impact_blur_floor(1000.0)


@pytest.mark.slow
def test_doubling_the_goal_runs_moves_each_figure_by_less_than_2_percent(stabilize_goals, tmp_path):
    """Issue 19, item 4: the steady figures of the goal table converge with the run's length."""
    longer = quote_sources.run_stabilize(tmp_path, 2 * quote_sources.STABILIZE_T_END)
    keys = ("attenuation_rate", "platform_angle_jitter_rms_deg", "blur_px_p95_any_phase")
    for name in stabilize_goals:
        for key in keys:
            a, b = stabilize_goals[name]["steady"][key], longer[name]["steady"][key]
            if name.startswith("pitch") and key == "blur_px_p95_any_phase":
                continue  # 0.01 px of sensor noise: not a goal figure
            assert abs(b / a - 1) < 0.02, (name, key, a, b)


def test_the_steady_window_holds_whole_periods(stabilize_goals):
    st = stabilize_goals["lqr"]["steady"]
    assert st["from_s"] == metrics.SETTLE_S
    assert (st["to_s"] - st["from_s"]) / 0.5 == pytest.approx(round((st["to_s"] - st["from_s"]) / 0.5), abs=1e-9)
