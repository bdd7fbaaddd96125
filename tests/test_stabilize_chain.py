"""The chain a controls engineer runs (issue 19, item 1): ``diagnose`` on the demo data
finds dry friction at the column pivot; ``stabilize --model platform_updated.xml`` designs
on the identified model with that friction left out of the linear design and compensated,
on a plant that carries the same friction (``--effect``)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import quote_sources

from platform_sim import kinematics, PAPER
from platform_sim.stabilize import controllers


@pytest.fixture(scope="module")
def chain(demo_out, stabilize_chain):
    """The demo's diagnosis, and stabilize on its model with and without the compensation,
    and on the nominal model (8 s runs, the goal runs' length: docs/stabilize.md §4), as
    quote_sources.run_stabilize_chain ran them for the session."""
    (found,) = json.loads((demo_out / "diagnosis.json").read_text())["effects"]
    out = {}
    for name in quote_sources.CHAIN_RUNS:
        out[name] = json.loads((stabilize_chain / name / "metrics.json").read_text())
        out[name + "_report"] = (stabilize_chain / name / "report.md").read_text()
    return found, out


def test_the_identified_model_designs_with_its_dry_friction_left_out(chain):
    found, runs = chain
    assert (found["name"], found["where"]) == ("coulomb_friction", "column_pivot")
    d = runs["compensated"]["design"]
    (left,) = d["left_out"]
    assert left["where"] == "column_pivot" and left["what"] == found["spec"]
    assert left["level"] == pytest.approx(found["params"]["level"], rel=1e-9)
    # The motor force that balances it: level / S'(θ_ref) (the column pivot turns at θ̇).
    assert left["force"] == pytest.approx(left["level"] / float(kinematics.evaluate(0.0, PAPER).dS), rel=1e-9)
    assert d["friction_feedforward"] == {"force": left["force"], "source": "encoder"}
    # The linear design is that of the model less the friction: the nominal one here.
    K = runs["compensated"]["controller"]["K"]
    np.testing.assert_allclose(K, controllers.make("lqr", 0.0, 1000.0).gains["K"], rtol=1e-3)
    assert runs["compensated"]["pass"] and runs["plain"]["pass"]
    report = runs["compensated_report"]
    assert "Left out of the linear design: `coulomb_friction@column_pivot" in report
    assert "how the plant with it performs" in report and "Compensated by a feedforward" in report


def test_the_compensation_helps_under_the_2_hz_pitch(chain):
    """The friction doubles the camera's jitter and rate under the 1° 2 Hz pitch; the
    feedforward, switched by the encoder's last count change, takes back part of the
    jitter (and a little of the rate: the count changes late at a reversal)."""
    _, runs = chain
    fig = {k: runs[k]["steady"] for k in ("compensated", "plain")}
    assert fig["compensated"]["platform_angle_jitter_rms_deg"] < 0.9 * fig["plain"]["platform_angle_jitter_rms_deg"]
    assert fig["compensated"]["attenuation_rate"] < fig["plain"]["attenuation_rate"]
    assert runs["plain"]["design"]["friction_feedforward"] is None
    assert "Not compensated (`--no-friction-compensation`)" in runs["plain_report"]
    # Designed on the nominal model, the same plant performs as the uncompensated design
    # on the identified one (the linear designs agree), and nothing is left out.
    assert runs["nominal"]["design"]["left_out"] == []
    assert runs["nominal"]["steady"]["attenuation_rate"] == pytest.approx(fig["plain"]["attenuation_rate"], rel=0.02)


def test_the_encoder_switched_feedforward_fades_as_the_counts_slow():
    """From the encoder, the feedforward's sign is that of the last count change, times
    min(1, r̂ / ENCODER_RATE_BAND), r̂ one count over the samples since the change before
    it (or since it, if longer): full at a count every 5 ms (17.6 °/s), and once the counts
    stop, r̂ = count · rate / n after n samples, so the feedforward fades as 1/n beyond
    count · rate / band samples; a reversal flips it at its first count."""
    count = 2 * math.pi / 4096
    ctrl = controllers.make("lqr", 0.0, 1000.0, friction={"force": 0.01, "source": "encoder"})
    ctrl.start(None)
    theta = [count * (k // 5) for k in range(50)] + [count * 9] * 40 + [count * 8] * 5
    out = []
    for th in theta:
        # On target and at rest, the law's feedback is zero: the command is F* + the feedforward.
        out.append((ctrl.command(controllers.Sample(0.0, 0.0, theta=th)) - ctrl.F_star) / 0.01)
    n0 = count * 1000.0 / controllers.ENCODER_RATE_BAND  # samples at which the fade starts
    assert out[:5] == [0.0] * 5 and out[5:50] == pytest.approx([1.0] * 45, rel=1e-12)
    for k in range(50, 90):  # the last change at sample 45
        assert out[k] == pytest.approx(min(1.0, n0 / (k - 45)), rel=1e-12), k
    assert out[90] == pytest.approx(-n0 / 45, rel=1e-12)  # the interval before it: 45 samples
