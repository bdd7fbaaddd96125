"""``--model FILE.xml``: the controller designed on a given MJCF model."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from platform_sim import PAPER, effects, mjcf
from platform_sim.linearize import linearize
from platform_sim.stabilize import design_model

PAYLOAD = "payload:mass=0.015,x=0.012,y=0.005"


@pytest.mark.parametrize("theta_deg", [0.0, -10.0, 12.0])
def test_mujoco_linearization_matches_the_analytic_one(theta_deg):
    """The MuJoCo-numeric A, B, F* of models/platform.xml against platform_sim.linearize
    (the loop closure's softness leaves about 2e-5 relative)."""
    th = math.radians(theta_deg)
    num = design_model.linearize_model(design_model.load(mjcf.MECHANISM_XML).model, th)
    ref = linearize(th)
    np.testing.assert_allclose(num.A, ref.A, rtol=1e-4, atol=1e-12)
    np.testing.assert_allclose(num.B, ref.B, rtol=1e-4)
    assert num.F_star == pytest.approx(ref.F_star, abs=1e-6)  # |F*| ≤ 0.27 N over ±25°


@pytest.fixture
def payload_xml(tmp_path):
    spec = mjcf.load_spec(PAPER, effects=[effects.parse_effect(PAYLOAD)])
    path = tmp_path / "platform_updated.xml"
    path.write_text(spec.to_xml())
    return path


def test_design_on_the_updated_model_holds_the_changed_plant(cli, tmp_path, payload_xml):
    """On a still base, `hold` with F* from the payload model keeps the payload plant at
    θ_ref = −5° (within 3e-3° over 0.5 s: the XML's rounded numbers make its F* differ
    from the plant's by ~3e-4 relative); with F* of the nominal model the platform falls
    out of the mechanism's range, a failed check (exit 1) whose trajectory ends there."""
    common = ("stabilize", "--disturbance", "pitch_sine:amp_deg=0,freq_hz=1", "--controller", "hold",
              "--theta-ref-deg", "-5", "--sensor", "ideal", "--t-end", "0.5", "--effect", PAYLOAD)
    assert cli(*common, "--model", payload_xml, "--out", tmp_path / "updated")[0] == 0
    code, _, err = cli(*common, "--out", tmp_path / "nominal")
    assert code == 1 and err.startswith("check failed:") and "outside the mechanism's range" in err

    def theta(name):
        return np.genfromtxt(tmp_path / name / "trajectory.csv", delimiter=",", names=True)["theta"]

    assert np.degrees(np.abs(theta("updated") - math.radians(-5))).max() <= 3e-3
    fell = theta("nominal")
    assert np.degrees(np.abs(fell)).max() <= 25 < np.degrees(np.abs(fell)).max() + 1  # it ends at the range's edge
    assert not json.loads((tmp_path / "nominal" / "metrics.json").read_text())["pass"]
    m = json.loads((tmp_path / "updated" / "metrics.json").read_text())
    assert m["controller"]["design_model"] == str(payload_xml)


@pytest.mark.parametrize("content, message", [
    (None, "no such model file"),
    ("<mujoco><worldbody/></mujoco>", "not the platform mechanism"),
    ("<mujoco", "not a valid MJCF model"),
])
def test_bad_model_file(cli, tmp_path, content, message):
    path = tmp_path / "m.xml"
    if content is not None:
        path.write_text(content)
    code, _, err = cli("stabilize", "--disturbance", "gait", "--controller", "lqr", "--model", path, "--out", tmp_path / "o")
    assert code == 2 and message in err and err.count("\n") == 1
    assert not (tmp_path / "o").exists()
