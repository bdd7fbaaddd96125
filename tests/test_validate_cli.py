"""``platform-sim validate``: outputs, schema, exit codes."""

from __future__ import annotations

import dataclasses
import json

import pytest

from platform_sim import experiments


@pytest.fixture(scope="module")
def validated(validate_run):
    """(exit code, folder) of the session's validate run (it raises unless it exited 0)."""
    return 0, validate_run.folder


def test_validate_passes_and_writes_everything(validated):
    code, out = validated
    assert code == 0
    names = {p.name for p in out.iterdir()}
    assert {"metrics.json", "report.md", "fig2_kinematics.png", "fig4_fall.png", "fig5_push_pull_nofriction.png",
            "fig6_push_pull_friction.png", "fig7_one_vs_three_body.png"} <= names


def test_metrics_schema(validated):
    m = json.loads((validated[1] / "metrics.json").read_text())
    assert m["pass"] is True
    names = [e["name"] for e in m["experiments"]]
    assert names[0] == "kinematics" and "fall" in names and "pull_gravity_friction" in names
    for e in m["experiments"]:
        assert set(e) >= {"name", "max_abs_dev_deg", "rms_dev_deg", "tolerance_deg", "pass"}
        assert e["pass"] is True and e["max_abs_dev_deg"] <= e["tolerance_deg"]
    info = {e["name"]: e for e in m["informational"]}
    assert info["one_vs_three_body_pull"]["max_abs_dev_deg"] > 1.0


def test_report_embeds_every_figure(validated):
    text = (validated[1] / "report.md").read_text()
    for png in validated[1].glob("*.png"):
        assert f"({png.name})" in text


@pytest.mark.slow  # a second full validate; the determinism contract is tested on simulate and diagnose
def test_same_inputs_same_metrics(tmp_path, validated):
    from platform_sim.cli import main

    assert main(["validate", "--out", str(tmp_path)]) == 0
    a = json.loads((tmp_path / "metrics.json").read_text())
    b = json.loads((validated[1] / "metrics.json").read_text())
    a.pop("elapsed_s"), b.pop("elapsed_s")
    assert a == b


def test_failed_agreement_exits_1(cli, tmp_path, monkeypatch, validation_as_run):
    """Exit 1 with the report written; ``--quiet`` leaves stderr empty."""
    monkeypatch.setenv("MUJOCO_GL", "disable")  # no mechanism pictures: faster, and not what is tested
    worst = validation_as_run.comparisons[0]
    failing = dataclasses.replace(worst, tolerance_deg=worst.max_abs_dev_deg / 2)
    monkeypatch.setattr(validation_as_run, "comparisons", [failing, *validation_as_run.comparisons[1:]])
    code, out, err = cli("validate", "--quiet", "--out", tmp_path / "v")
    assert code == 1 and err == ""
    assert "FAIL" in out
    assert json.loads((tmp_path / "v" / "metrics.json").read_text())["pass"] is False


def test_progress_lines_name_each_step_on_stderr(validate_run):
    """Issue 18 item 5: validate takes seconds to minutes; it says what it does on stderr
    (one line per experiment and per step), nothing of it on stdout."""
    lines = validate_run.stderr.splitlines()
    n = len([r for r in validate_run.metrics["experiments"] if r["name"] != "kinematics"])
    assert [ln for ln in lines if ln.startswith("validate: experiment ")] == [
        f"validate: experiment {k}/{n}: {e.name}, MuJoCo and analytic"
        for k, e in enumerate(experiments.standard_experiments(), 1)]
    assert lines[-1].startswith("validate: writing ") or lines[-1].startswith("validate: no mechanism pictures: ")
    assert "validate:" not in validate_run.stdout


def test_without_gl_validate_skips_the_pictures_with_a_note(cli, tmp_path, monkeypatch, validation_as_run):
    """Finding 13 (``MUJOCO_GL=osmesa`` on a machine without OSMesa): no traceback, the
    pictures are skipped with one line, and the exit code is the checks' own."""
    from platform_sim import render

    monkeypatch.setenv("MUJOCO_GL", "osmesa")
    ok, _ = render.available()
    if ok:
        pytest.skip("OSMesa is installed here: the pictures are made")
    code, out, err = cli("validate", "--out", tmp_path / "v")
    assert code == 0 and "Traceback" not in err and "Exception ignored" not in err
    (note,) = [ln for ln in err.splitlines() if "mechanism pictures" in ln]
    assert note.startswith("validate: no mechanism pictures: offscreen rendering is unavailable with MUJOCO_GL=osmesa")
    assert not list((tmp_path / "v").glob("mechanism_*.png"))
    assert "Not rendered: offscreen rendering is unavailable" in (tmp_path / "v" / "report.md").read_text()


def test_unknown_option_exits_2_with_one_line(cli, tmp_path):
    code, out, err = cli("validate", "--bogus", "--out", tmp_path / "v")
    assert code == 2
    assert err.strip() == "error: platform-sim: unrecognized arguments: --bogus"
    assert not (tmp_path / "v").exists()


def test_unwritable_output_exits_2_and_writes_nothing(cli, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    code, out, err = cli("validate", "--out", blocker / "sub")
    assert code == 2
    assert len(err.strip().splitlines()) == 1 and err.startswith("error: ")
    assert blocker.read_text() == "not a folder"
