"""Every figure README.md and docs/ quote, against the command that produces it.

Like ``test_derivation.py::test_derivation_md_quotes_the_script`` for DERIVATION.md: a
figure is either the command's value rounded to the digits printed, or a bound the
command's value keeps. ``validate`` runs once for the session (``validate_metrics``); the
effect cross-validation shares its cache with ``tests/test_effects.py``. Not checked here:
README's "The model", "Speed" and "Dependencies" (pkg) and the diagnose walk-through with
docs/diagnose.md (diag).
"""

from __future__ import annotations

import json
import math
import re

import pytest
import test_linearize

from docs_text import DOCS, README, numbers, quotes, read, section, table_rows
from platform_sim import effect_crossval, experiments, reference, validation

ROOT = README.parent


def _rows_by_prefix(metrics: dict, key: str, prefix: str) -> list[dict]:
    return [r for r in metrics[key] if r["name"].startswith(prefix)]


def _worst(rows: list[dict]) -> dict:
    return max(rows, key=lambda r: r["max_abs_dev_deg"])


@pytest.fixture(scope="module")
def run_cli():
    """``platform-sim ARGS...`` in-process for module-scoped fixtures; (code, stdout, stderr)."""
    import contextlib
    import io

    from platform_sim.cli import main

    def run(*argv: str):
        out, err = io.StringIO(), io.StringIO()
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            code = main([str(a) for a in argv])
        return code, out.getvalue(), err.getvalue()

    return run


@pytest.fixture(scope="module")
def accuracy() -> dict[str, list[str]]:
    """README's accuracy table: first words of the check → [result, tolerance]."""
    rows = table_rows(section(read(README), "## Accuracy"))
    return {r[0]: r[1:] for r in rows}


def _row_key(accuracy: dict, start: str) -> str:
    (key,) = [k for k in accuracy if k.startswith(start)]
    return key


def _row(accuracy: dict, start: str) -> list[str]:
    return accuracy[_row_key(accuracy, start)]


def test_readme_dynamic_agreement(accuracy, validate_metrics):
    result, tol = _row(accuracy, "MuJoCo against analytic three-body")
    dynamic = [r for r in validate_metrics["experiments"] if r["name"] != "kinematics"]
    assert f"{len(dynamic)} dynamic experiments" in _row_key(accuracy, "MuJoCo against analytic three-body")
    assert len(dynamic) == len(experiments.standard_experiments())
    m = re.fullmatch(r"max (\S+)° \(fall with (\d+) g load\); push/pull ≤ (\S+)°", result)
    assert m, result
    worst = _worst(dynamic)
    assert quotes(worst["max_abs_dev_deg"], m.group(1)) and worst["name"] == f"fall_load_{m.group(2)}g"
    push_pull = _worst([r for r in dynamic if r["name"].startswith(("push", "pull"))])
    assert quotes(push_pull["max_abs_dev_deg"], m.group(3))
    assert {r["tolerance_deg"] for r in dynamic} == {float(tol.rstrip("°"))} == {validation.DYNAMIC_TOL_DEG}


def test_readme_kinematic_sweep(accuracy, validate_metrics):
    result, tol = _row(accuracy, "kinematic sweep")
    m = re.fullmatch(r"α < (\S+)°, S < (\S+) m \(rounding\)", result)
    assert m, result
    (row,) = [r for r in validate_metrics["experiments"] if r["name"] == "kinematics"]
    assert row["max_abs_dev_deg"] < float(m.group(1)) and row["max_abs_dev_S_m"] < float(m.group(2))
    assert [float(x) for x in numbers(tol)] == [row["tolerance_deg"], row["tolerance_S_m"]]
    assert "±13°" in _row_key(accuracy, "kinematic sweep")


def test_readme_reference_values(accuracy, validate_metrics):
    result, tol = _row(accuracy, "[§4 reference values]")
    (within,) = re.fullmatch(r"trajectory values within (\S+)°", result).groups()
    labels = {r.label + " [deg]" for r in reference.RUNS}
    runs = [r for r in validate_metrics["reference_values"] if r["quantity"] in labels]
    assert len(runs) == len(reference.RUNS)
    assert quotes(max(r["abs_error"] for r in runs), within)
    assert float(tol.rstrip("°")) == reference.RUN_TOL_DEG == runs[0]["tolerance"]


def test_readme_energy(accuracy, validate_metrics):
    key = _row_key(accuracy, "energy drift")
    result, tol = accuracy[key]
    assert f"over {validation.ENERGY_T_END:g} s" in key
    an, mj = re.fullmatch(r"analytic (\S+), MuJoCo (\S+)", result).groups()
    energy = validate_metrics["energy"]
    assert quotes(energy["analytic"]["relative_drift"], an) and quotes(energy["mujoco"]["relative_drift"], mj)
    assert [float(x) for x in numbers(tol)] == [energy["analytic"]["tolerance"]]


def test_readme_paper_approximations(validate_metrics):
    text = " ".join(section(read(README), "## Accuracy").split())
    m = re.search(r"one-body model is off by up to (\S+)° \((pull|push), gravity on\), the printed c2 α̇ of "
                  r"eq\. \(22\) by (\S+)°, and eq\. \(44\)'s printed sign by (\S+)°", text)
    assert m, text
    one = _worst(_rows_by_prefix(validate_metrics, "informational", "one_vs_three_body"))
    assert quotes(one["max_abs_dev_deg"], m.group(1)) and one["name"].endswith(m.group(2))
    assert quotes(_worst(_rows_by_prefix(validate_metrics, "informational", "paper_c2"))["max_abs_dev_deg"], m.group(3))
    assert quotes(_worst(_rows_by_prefix(validate_metrics, "informational", "eq44_sign"))["max_abs_dev_deg"], m.group(4))


def test_readme_linearization(cli):
    text = " ".join(section(read(README), "### Linearization").split())
    m = re.search(r"At θ\* = (\S+)° with Table 1: F\* = (\S+) N, ωn = (\S+) rad/s \((\S+) Hz\), ζ = (\S+), (stable|unstable)\.",
                  text)
    assert m, text
    code, out, _ = cli("linearize", "--theta-deg", m.group(1), "--json")
    assert code == 0 and "linearize --theta-deg 5" in text and m.group(1) == "5"
    ss = json.loads(out)
    F, wn, hz, zeta = (n for n in numbers(" ".join(m.group(2, 3, 4, 5))))
    assert quotes(ss["F_star"], F) and quotes(ss["wn"], wn) and quotes(ss["wn"] / (2 * math.pi), hz)
    assert quotes(ss["zeta"], zeta) and ss["stable"] is (m.group(6) == "stable")
    # The tolerances the tests apply, as README states them.
    m = re.search(r"finite differences of the nonlinear model \(relative tolerance (\S+)\) and against MuJoCo's "
                  r"responses to (\S+)° perturbations over (\d+) ms \(within (\S+) of the perturbation\)", text)
    assert m, text
    assert float(m.group(1)) == test_linearize.FD_RTOL
    assert math.radians(float(m.group(2))) == pytest.approx(test_linearize.DELTA, rel=1e-15)
    assert float(m.group(3)) * 1e-3 == pytest.approx(test_linearize.T_RESP, rel=1e-15)
    assert float(m.group(4)) == test_linearize.RESP_TOL


@pytest.fixture(scope="module")
def effects_check(run_cli):
    code, out, _ = run_cli("effects", "--check", "--json")
    assert code == 0
    return json.loads(out)


def test_readme_effect_crossvalidation(effects_check):
    text = " ".join(section(read(README), "### Effects").split())
    m = re.search(r"all (\w+) standard experiments in both models .* measured worst deviations are ≤ (\S+)° for "
                  r"the smooth effects \(tolerance (\S+)°\), ≤ (\S+)° for dry friction and (\S+)° for the end stop "
                  r"\(tolerance (\S+)°\), while each effect moves θ by (\S+)° to (\S+)°\.", text)
    assert m, text
    s = effects_check["summary"]
    assert m.group(1) == "eleven" and len(experiments.standard_experiments()) == 11
    assert quotes(s["smooth_max_dev_deg"], m.group(2)) and float(m.group(3)) == effect_crossval.SMOOTH_TOL_DEG
    assert quotes(s["dry_friction_max_dev_deg"], m.group(4)) and quotes(s["end_stop_max_dev_deg"], m.group(5))
    assert float(m.group(6)) == effect_crossval.NONSMOOTH_TOL_DEG
    assert quotes(s["min_size_deg"], m.group(7)) and quotes(s["max_size_deg"], m.group(8))


def test_effects_md_quotes_the_check(run_cli, effects_check):
    text = read(DOCS / "effects.md")
    code, out, _ = run_cli("effects", "--check")
    assert code == 0
    last = out.strip().splitlines()[-1]
    assert f"```\n{last}\n```" in text
    flat = " ".join(text.split())
    m = re.search(r"\((\S+)° for smooth effects, (\S+)° for dry friction and the end stop", flat)
    assert m and (float(m.group(1)), float(m.group(2))) == (effect_crossval.SMOOTH_TOL_DEG, effect_crossval.NONSMOOTH_TOL_DEG)
    assert "all eleven standard experiments" in flat


def test_readme_demo_data_sensor():
    text = " ".join(section(read(README), "## Measured data").split())
    m = re.search(r"a realistic sensor \((\S+) kHz, (\S+)° noise, (\S+)° quantization\)", text)
    assert m, text
    sensor = json.loads((ROOT / "validation/data/manifest.json").read_text())["sensor"]
    assert float(m.group(1)) * 1e3 == sensor["rate_hz"]
    assert float(m.group(2)) == sensor["noise_deg"] and float(m.group(3)) == sensor["quantum_deg"]
