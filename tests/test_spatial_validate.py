"""``platform-sim validate --model spatial``: its verdict, its figures and the run CSVs an
independent spatial model is checked against (docs/conventions.md §10)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from platform_sim.spatial import experiments, runfiles
from platform_sim.spatial.analytic import Model
from platform_sim.spatial.experiments import COLUMNS, Experiment, STANDARD

NAMES = [e.name for e in STANDARD]


def test_validate_passes_every_check(spatial_validate):
    out, m, printed = spatial_validate
    assert m["model"] == "spatial" and m["pass"] is True
    assert [e["name"] for e in m["experiments"]] == NAMES
    for e in m["experiments"]:
        assert e["max_abs_dev_deg"] <= 1e-4 and e["max_loop_gap_m"] < 1e-9, e
        assert max(e[f"max_abs_dev_{a}_deg"] for a in ("roll", "pitch", "yaw")) == e["max_abs_dev_deg"]
    assert m["symmetry"]["max_deg"] <= 1e-9 and m["symmetry"]["same_length"]
    assert m["energy"]["analytic"]["relative_drift"] <= 1e-8
    assert m["energy"]["mujoco"]["relative_drift"] > 0  # reported
    assert m["kinematics"]["pass"] and all(r["pass"] for r in m["reference_values"])
    assert m["stability"]["yaw_unstable"] and m["stability"]["tilt_stable"]
    assert "PASS" in printed.splitlines()[-1]
    for name in ("metrics.json", "report.md", "conditioning.png", "energy.png", *[f"fig_{n}.png" for n in NAMES]):
        assert (out / name).stat().st_size > 0


def test_stops_are_those_of_section_10(spatial_validate):
    """push_all and fall_home turn in pure yaw until |yaw| = 30°; push_leg0 tilts to 25°;
    the holds run the full 0.3 s; yaw10_hold runs off in yaw."""
    by = {e["name"]: e for e in spatial_validate[1]["experiments"]}
    assert {n: by[n]["stop"] for n in NAMES} == {
        "hold_roll10": None, "hold_pitch10": None, "hold_tilt7_7": None, "push_leg0": "tilt",
        "push_all": "yaw", "fall_home": "yaw", "yaw10_hold": "yaw"}
    for name in ("push_all", "fall_home"):
        run = runfiles.read_csv(spatial_validate[0] / f"{name}.csv")
        assert np.max(np.abs(np.degrees(run.euler[:, :2]))) <= 1e-9  # by symmetry a pure yaw
    fall = runfiles.read_csv(spatial_validate[0] / "fall_home.csv")
    assert fall.euler[-1, 2] > 0  # gravity's yaw moment is positive


@pytest.mark.parametrize("name", NAMES)
def test_run_csv_rows_every_millisecond(spatial_validate, name):
    out, m = spatial_validate[:2]
    text = (out / f"{name}.csv").read_text().splitlines()
    header = next(line for line in text if not line.startswith("#"))
    assert header.split(",") == list(COLUMNS)
    run = runfiles.read_csv(out / f"{name}.csv")
    row = next(e for e in m["experiments"] if e["name"] == name)
    k = np.arange(len(run.t))
    np.testing.assert_allclose(run.t, k * 1e-3, rtol=0, atol=1e-9)
    assert len(run.t) == math.floor(row["t_end_s"] * 1e3 + 1e-6) + 1
    exp = experiments.standard(name)
    np.testing.assert_allclose(run.euler[0], [exp.roll, exp.pitch, exp.yaw], atol=1e-12)
    assert run.meta["name"] == name


@pytest.mark.parametrize("name", ["hold_tilt7_7", "push_leg0", "yaw10_hold"])
def test_csv_is_reproduced_from_its_header_by_the_analytic_model(spatial_validate, name):
    """What an independent model does with these files: read the start and the forces from
    the header, simulate, compare roll, pitch and yaw at every row (here with the analytic
    model, which shares no code with MuJoCo; the checker's tolerance is 1e-3°)."""
    run = runfiles.read_csv(spatial_validate[0] / f"{name}.csv")
    start = dict(part.split()[:2] for part in run.meta["start"].split(", ")[:3])
    forces = [float(x) for x in run.meta["forces"].split()[0].split(",")]
    exp = Experiment(name, *(math.radians(float(start[k])) for k in ("roll", "pitch", "yaw")), hold=False,
                     offset=tuple(forces))
    an = experiments.run_analytic(exp, run.t)
    dev = runfiles.euler_deg_close(np.degrees(an.euler), np.degrees(run.euler[: len(an.t)]))
    assert len(an.t) == len(run.t) and np.max(dev) <= 1e-4
    assert Model().params == exp.params()


def test_unknown_mechanism_is_bad_usage(cli, tmp_path):
    code, _, err = cli("validate", "--model", "hexapod", "--out", tmp_path / "v")
    assert code == 2 and "invalid choice" in err and err.count("\n") == 1
    assert not (tmp_path / "v").exists()
