"""The verdict (issue 11, item 1): ``explained`` holds only when every run is at the noise
and white, every effect is needed, determined, plausible and off its fit bounds, and the
effects agree across runs; blind data made with effects outside every vocabulary
(tests/oov.py: backlash, cogging, a stroke-dependent force) are never "explained".

Unit tests on constructed residuals and fits; end to end on the demo data set (default)
and on the out-of-vocabulary cases (``-m slow``: one diagnosis each, 1 to 4 minutes).
"""

from __future__ import annotations

import itertools
import json
import math
from functools import lru_cache
from pathlib import Path

import numpy as np
import pytest
from diagnose_fixtures import series_of

import oov
from platform_sim import PAPER
from platform_sim import diagnose as dg
from platform_sim import effects as fx
from platform_sim.commands.simulate import make_measurement
from platform_sim.diagnose import checks as ck
from platform_sim.diagnose.budget import Budget
from platform_sim.diagnose.candidates import Candidate, candidate_bounds
from platform_sim.diagnose.fit import Fit
from platform_sim.diagnose.noise import NoiseEstimate
from platform_sim.diagnose.selection import BUDGET, Found, Ranked, Round, Workflow
from platform_sim.sensor import Sensor

ROOT = Path(__file__).resolve().parents[1]
SIGMA = 3e-4
"""Noise of the constructed runs [rad] (0.017°)."""


def _kinds_and_joints():
    return [(k.name, w) for k in fx.REGISTRY.values() for w in (k.joints or (None,))]


# ---------------------------------------------------------------------------------------
# the plausible ranges of the registry


@pytest.mark.parametrize("name, where", _kinds_and_joints())
def test_every_parameter_has_a_plausible_range_inside_its_bounds_around_neutral(name, where):
    for pi in fx.param_infos(name, where):
        assert pi.plausible is not None, pi.name
        lo, hi = pi.plausible
        assert pi.lower <= lo <= pi.neutral <= hi <= pi.upper, (pi.name, pi.plausible)
        # The registry's typical sizes (the sweep of tests/test_diagnose.py draws up to
        # 2.5 scales from neutral) are plausible where they are physical.
        for v in (pi.neutral - 2.5 * pi.scale, pi.neutral + 2.5 * pi.scale):
            if pi.lower <= v <= pi.upper and name != "end_stop":
                assert lo <= v <= hi, (pi.name, v, pi.plausible)


def test_the_effects_command_shows_the_plausible_ranges(cli):
    code, out, _ = cli("effects")
    assert code == 0
    assert "mass [kg] in [0, 1], plausible [0, 0.15]" in out
    assert "x [m] in [-0.1, 0.1], plausible [-0.05, 0.05], neutral 0 (placement)" in out


# ---------------------------------------------------------------------------------------
# per run: at the noise and white


def _run(residual: np.ndarray):
    """One constructed run (a swing) and its model prediction = measured + residual."""
    n = residual.size
    theta = math.radians(-13) * np.cos(np.linspace(0, math.pi, n))
    series = series_of(theta)
    return series, [theta + residual]


def test_white_noise_passes_the_whiteness_test_at_its_stated_level():
    # Under white noise the Ljung-Box p-value is uniform: over 2000 runs of 300 samples
    # the share below a level α is α within binomial scatter.
    rng = np.random.default_rng(3)
    p = np.array([ck.ljung_box(rng.normal(size=300), ck.WHITE_LAGS)[1] for _ in range(2000)])
    for alpha in (0.01, 0.05, 0.2):
        assert abs(np.mean(p < alpha) - alpha) <= 4 * math.sqrt(alpha * (1 - alpha) / p.size) + 1e-3, alpha
    series, preds = _run(SIGMA * np.random.default_rng(4).normal(size=300))
    white, = [c for c in ck.run_checks(series, preds, SIGMA) if c.name == "white"]
    assert white.passed and white.numbers["level"] == ck.WHITE_ALPHA


@pytest.mark.parametrize("n, amplitude", [(300, 0.5), (150, 0.7)])
def test_the_whiteness_test_rejects_a_smooth_structure_under_the_noise(n, amplitude):
    # WHITE_ALPHA's docstring: a sine of 40-120 samples' period, of this RMS in units of
    # the noise, is found in ≥ 90 % of runs at the level of one of three runs.
    rng = np.random.default_rng(10)
    hits = 0
    for _ in range(200):
        t = np.arange(n)
        s = amplitude * math.sqrt(2) * np.sin(2 * math.pi * t / rng.uniform(40, 120) + rng.uniform(0, 2 * math.pi))
        hits += ck.ljung_box(rng.normal(size=n) + s, ck.white_lags(n))[1] < ck.WHITE_ALPHA / 3
    assert hits / 200 >= 0.9


@pytest.mark.parametrize("shape", ["ar1", "sine"])
def test_structured_residual_at_the_noise_fails_the_whiteness_test(shape):
    rng = np.random.default_rng(5)
    n = 300
    if shape == "ar1":  # φ = 0.5: as large as the noise, correlated over a few samples
        e = rng.normal(size=n)
        r = np.empty(n)
        r[0] = e[0]
        for i in range(1, n):
            r[i] = 0.5 * r[i - 1] + math.sqrt(1 - 0.25) * e[i]
        r *= SIGMA
    else:  # a 30 Hz ripple of half the noise's RMS under the noise
        r = SIGMA * (rng.normal(size=n) + 0.5 * math.sqrt(2) * np.sin(2 * math.pi * 30 * np.arange(n) / 1000))
    series, preds = _run(r)
    by = {c.name: c for c in ck.run_checks(series, preds, SIGMA)}
    assert by["at_noise"].passed  # the RMSE alone would call it explained ...
    assert not by["white"].passed and by["white"].numbers["p"] < ck.WHITE_ALPHA  # ... the structure does not


def test_each_run_must_be_at_the_noise_not_only_the_pooled_rmse():
    rng = np.random.default_rng(6)
    good = series_of(np.full(900, -0.2) + SIGMA * rng.normal(size=900))[0]
    bad = series_of(np.full(100, -0.2) + SIGMA * rng.normal(size=100))[0]
    preds = [good.theta + SIGMA * rng.normal(size=900), bad.theta + 2.5 * SIGMA * rng.normal(size=100)]
    r = np.concatenate([p - s.theta for p, s in zip(preds, (good, bad))])
    assert math.sqrt(np.mean(r**2)) < 1.3 * SIGMA  # pooled: "at the noise" (√(0.9 + 0.1 · 2.5²) = 1.23)
    at = [c for c in ck.run_checks([good, bad], preds, SIGMA) if c.name == "at_noise"]
    assert [c.passed for c in at] == [True, False]
    assert at[1].numbers["over_noise"] == pytest.approx(2.5, rel=0.2)


def test_a_run_the_model_diverged_on_fails():
    series, preds = _run(SIGMA * np.random.default_rng(11).normal(size=300))
    preds[0][250:] = np.nan
    by = {c.name: c for c in ck.run_checks(series, preds, SIGMA)}
    assert not by["at_noise"].passed and not by["white"].passed and "diverged" in by["at_noise"].detail


def test_outliers_are_left_out_of_the_run_tests():
    rng = np.random.default_rng(8)
    series, preds = _run(SIGMA * rng.normal(size=300))
    spikes = [40, 41, 150]
    preds[0][spikes] += 0.035  # three 2° wild samples
    by = {c.name: c for c in ck.run_checks(series, preds, SIGMA)}
    assert not by["at_noise"].passed
    by = {c.name: c for c in ck.run_checks(series, preds, SIGMA, outliers=[spikes])}
    assert by["at_noise"].passed and by["white"].passed and by["white"].numbers["n"] == 297


# ---------------------------------------------------------------------------------------
# per effect: needed, determined, plausible, off the bounds


@pytest.fixture
def swing():
    return _run(np.zeros(300))[0]


def _flags(cand, values, ci, series, dt=1e-3):
    return ck.effect_flags(cand, values, ci, candidate_bounds(cand, series, dt))


def test_a_value_at_a_fit_bound_is_flagged(swing):
    pl = Candidate("payload")
    f = _flags(pl, {"mass": 2e-4, "x": -0.1, "y": 0.01}, {"mass": 1e-5, "x": 1e-3, "y": 1e-3}, swing)
    assert f["at_bound"] and f["params"]["x"]["at_bound"] and not f["params"]["y"]["at_bound"]
    f = _flags(pl, {"mass": 1.0, "x": 7e-7, "y": 0.0}, {"mass": 0.5, "x": 1e-6, "y": None}, swing)
    assert f["params"]["mass"]["at_bound"] and not f["plausible"] and not f["determined"]
    ok = _flags(pl, {"mass": 0.03, "x": 0.008, "y": 0.012}, {"mass": 3e-3, "x": 1e-3, "y": 1e-3}, swing)
    assert (ok["at_bound"], ok["plausible"], ok["determined"]) == (False, True, True)
    lag = Candidate("actuator_lag")  # pressed against its lower bound, half a timestep
    assert _flags(lag, {"tau": 0.5e-3}, {"tau": 1e-4}, swing)["at_bound"]
    assert not _flags(lag, {"tau": 5e-3}, {"tau": 1e-4}, swing)["at_bound"]


def test_an_interval_over_neutral_is_not_determined(swing):
    c = Candidate("coulomb_friction", "column_pivot")
    assert _flags(c, {"level": 3e-4}, {"level": 1e-5}, swing)["determined"]
    assert not _flags(c, {"level": 3e-5}, {"level": 4e-5}, swing)["determined"]
    assert not _flags(c, {"level": 3e-4}, {"level": None}, swing)["determined"]
    g = Candidate("actuator_gain")  # neutral 1
    assert not _flags(g, {"gain": 1.02}, {"gain": 0.03}, swing)["determined"]
    assert _flags(g, {"gain": 1.2}, {"gain": 0.03}, swing)["determined"]
    # A placement (a payload's y) needs an interval, not one that excludes 0.
    pl = Candidate("payload")
    assert _flags(pl, {"mass": 0.03, "x": 0.01, "y": 0.0005}, {"mass": 3e-3, "x": 1e-3, "y": 2e-3}, swing)["determined"]


def test_an_end_stop_out_of_reach_on_one_side_is_absent_not_at_its_bound(swing):
    c = Candidate("end_stop", "column_pivot")
    f = _flags(c, {"lower": -0.45, "upper": 0.33}, {"lower": None, "upper": 1e-3}, swing)
    assert f["params"]["lower"]["absent"] and not f["at_bound"] and f["determined"] and f["plausible"]
    f = _flags(c, {"lower": -0.45, "upper": 0.45}, {"lower": None, "upper": None}, swing)
    assert not f["determined"]


def _fit(cands, values, ci, series, dt=1e-3):
    effs = [fx.make_effect(c.name, c.where, **v) for c, v in zip(cands, values)]
    return Fit(list(cands), effs, [float(s.theta[0]) for s in series], 300.0, 300, 1 + len(series), 0.0, dt,
               stderr=[{k: (w / 2 if w else None) for k, w in c.items()} for c in ci], ci95=list(ci))


def test_effect_checks_name_the_effect_and_what_failed(swing):
    c = Candidate("payload")
    f = _fit([c], [{"mass": 1.0, "x": 7e-7, "y": 0.0}], [{"mass": 2.0, "x": 1e-6, "y": None}], swing)
    by = {ch.name: ch for ch in ck.effect_checks(f, [Found(c, 0, -40.0, delta_bic_final=6.0)], swing, 10.0)}
    assert set(by) == {"needed", "determined", "plausible", "off_bounds"}
    assert all(ch.subject == "payload" and not ch.passed for ch in by.values())
    assert "mass = 1 outside its plausible range [0.0, 0.15]" in by["plausible"].detail
    assert "mass = 1 at its fit bound" in by["off_bounds"].detail
    assert "6.0" in by["needed"].detail


# ---------------------------------------------------------------------------------------
# the Diagnosis: explained = every check, and the fields other stages set


def _diagnosis(residual_scale=1.0, **fields) -> dg.Diagnosis:
    rng = np.random.default_rng(9)
    s = series_of(math.radians(-13) * np.cos(np.linspace(0, math.pi, 300)) + SIGMA * rng.normal(size=300))
    f = Fit([], [], [float(s[0].theta[0])], 300.0, 300, 1, 0.0, 1e-3)
    pred = [s[0].theta + residual_scale * SIGMA * rng.normal(size=300)]
    fields.setdefault("max_effects", 0)
    return dg.Diagnosis(s, NoiseEstimate(SIGMA, (SIGMA,)), f, f, [], [], pred, pred, 0.0, 0.0, [], 10.0, 1e-3, 1e-4,
                        **fields)


def test_explained_needs_every_check_and_the_verdict_says_which_failed():
    d = _diagnosis()
    assert d.explained and d.verdict().startswith("The baseline model explains the data")
    j = d.to_json()
    assert {c["name"] for c in j["checks"]} == {"at_noise", "white"} and all(c["passed"] for c in j["checks"])
    d = _diagnosis(residual_scale=3.0)
    assert not d.explained and "explains the data" not in d.verdict()


@pytest.mark.parametrize("field, value, said", [
    ("not_fitted", [{"candidate": "coulomb_friction@motor_pivot", "reason": "time budget", "cause": BUDGET}],
     "the time budget left candidates unfitted where an effect was picked: coulomb_friction@motor_pivot"),
    ("budget_ran_out", "round 2", "the time budget ran out before the selection ended (round 2)"),
])
def test_unfitted_candidates_and_a_cut_selection_are_never_explained(field, value, said):
    d = _diagnosis(**{field: value, "max_effects": 4})
    assert not d.explained and not d.complete
    assert said in [f.text for f in d.failures()] and d.to_json()["explained"] is False and d.to_json()["complete"] is False
    assert d.verdict().startswith("Unfinished: the time budget ran out before the diagnosis was complete")


def test_the_verdict_says_why_the_best_candidate_was_not_added():
    d = _diagnosis(residual_scale=3.0, max_effects=4)
    c = Candidate("coulomb_friction", "shaft_pin")
    r = Ranked(c, -6.0, _fit([c], [{"level": 4e-4}], [{"level": 1e-6}], d.series), None, settled=True)
    d.rounds = [Round(d.baseline, [r], None)]
    v = d.verdict()
    assert not d.explained and d.complete and "coulomb_friction@shaft_pin (dBIC -6.0, short of the -10 needed)" in v


@pytest.mark.parametrize("settled, said", [
    (False, "fitted on the 0.001 s step only, not settled on its accurate timestep"),
    (True, "settled on its accurate timestep"),
])
def test_a_cut_diagnosis_says_it_is_unfinished_and_gives_the_best_so_far(settled, said):
    """The issue's failure: a budget cut before the leader was settled, and the verdict
    opened 'No candidate of the catalogue explains the data' about a leader that would."""
    d = _diagnosis(residual_scale=3.0, max_effects=4, budget_ran_out="round 1: 1 contenders not settled",
                   budget_cuts=["round 1: 1 contenders not settled", "the verdict's consistency refits"])
    c = Candidate("coulomb_friction", "shaft_pin")
    f = _fit([c], [{"level": 4e-4}], [{"level": 1e-6}], d.series)
    r = Ranked(c, -4817.7, f, None, settled=settled)
    d.rounds = [Round(d.baseline, [r], None)]
    v = d.verdict()
    assert not d.explained and not d.complete and d.to_json()["complete"] is False
    assert v.startswith("Unfinished: the time budget ran out before the diagnosis was complete, so the data are "
                        "not called explained. Best so far: the leading candidate, coulomb_friction@shaft_pin "
                        f"(dBIC -4817.7, {said}), would bring the RMSE from")
    rm = math.degrees(f.rmse * d.sigma)
    assert f"to {rm:.4f} deg, {rm / math.degrees(d.sigma):.2f} x the noise" in v
    assert "Not done: round 1: 1 contenders not settled; the verdict's consistency refits." in v
    assert "No candidate" not in v and "explains" not in v


def test_a_whole_catalogue_left_unfitted_is_counted_not_listed_in_the_verdict():
    names = [str(c) for c in dg.catalogue()]
    d = _diagnosis(not_fitted=[{"candidate": n, "reason": "time budget", "cause": BUDGET} for n in names],
                   max_effects=4)
    v = d.verdict()
    assert not d.explained
    assert f"{len(names)} candidate fits were not made" in v and f"and {len(names) - 4} more" in v
    assert names[-1] not in v and len(d.to_json()["not_fitted"]) == len(names)


def test_a_payload_pressed_against_its_bound_is_flagged_and_not_explained():
    # The case: a 1 kg payload (its bound) where only a tiny moment is determined,
    # its interval running into negative mass; the residual itself at the noise and white.
    d = _diagnosis(max_effects=4)
    d.rounds = [Round(d.baseline, [], None)]
    c = Candidate("payload")
    d.final = _fit([c], [{"mass": 1.0, "x": 7e-7, "y": 0.0}], [{"mass": 2.0, "x": 1e-6, "y": None}], d.series)
    d.found = [Found(c, 0, -40.0, delta_bic_final=25.0)]
    assert not d.explained
    (e,) = d.to_json()["effects"]
    assert (e["needed"], e["determined"], e["plausible"], e["at_bound"]) == (True, False, False, True)
    assert e["ci95_past_bounds"] == ["mass"]
    v = d.verdict()
    assert "but the data are not explained" in v and "explains the data" not in v and "payload" in v


def test_a_discovered_term_never_makes_it_explained():
    d = _diagnosis(residual_scale=3.0, discovered=[{"expression": "0.1*sin(theta)", "acts_on": "theta",
                                                     "coefficients": {}, "resembles": None, "delta_bic": -50.0}])
    assert not d.explained
    assert "A term found from the data, not a named effect acts on theta: 0.1*sin(theta) (dBIC -50.0)" in d.verdict()


# ---------------------------------------------------------------------------------------
# across runs: leave one run out


def _push_pull(gains, seed=51):
    ms = []
    for k, ((name, th0, force), g) in enumerate(zip((("push", -13.0, 0.2), ("pull", 13.0, -0.2)), gains)):
        m = make_measurement("mujoco", math.radians(th0), force, effects=[fx.make_effect("actuator_gain", gain=g)],
                             sensor=Sensor.from_degrees(1000.0, 0.02, 0.005, seed + k), name=name)
        ms.append(m)
    return dg.prepare(ms, PAPER)


@pytest.mark.parametrize("gains, consistent", [((1.2, 1.2), True), ((1.3, 1.1), False)])
def test_leave_one_run_out_tells_a_consistent_gain_from_two_different_ones(gains, consistent):
    c = Candidate("actuator_gain")
    with Workflow(_push_pull(gains), cands=[c], max_effects=1, nthread=2) as wf:
        th0 = [float(s.theta[0]) for s in wf.series]
        final = wf.refit([c], [{"gain": float(np.mean(gains))}], th0, 1e-3)
        check = ck.consistency(wf, final)
        assert check.tested and check.passed is consistent, check.detail
        loo = check.numbers["leave_one_out"]
        assert [x["left_out"] for x in loo] == ["push", "pull"]
        if not consistent:  # each run alone gives its own gain back
            for x, g in zip(loo, gains[::-1]):
                assert float(x["effects"][0].split("=")[1]) == pytest.approx(g, abs=0.02)
        spent = Budget(1.0, clock=itertools.count().__next__)  # read at 0 (start), then 1: spent
        skipped = ck.consistency(wf, final, budget=spent)
        assert skipped.passed and not skipped.tested and "time budget" in skipped.detail
        assert spent.cuts == ["the verdict's consistency refits"]


def test_one_run_is_not_tested_for_consistency():
    c = Candidate("actuator_gain")
    with Workflow(_push_pull((1.2,))[:1], cands=[c], max_effects=1, nthread=1) as wf:
        final = wf.refit([c], [{"gain": 1.2}], [float(wf.series[0].theta[0])], 1e-3, max_iters=1)
        check = ck.consistency(wf, final)
    assert check.passed and not check.tested and "one run" in check.detail


# ---------------------------------------------------------------------------------------
# end to end


def test_demo_is_explained_with_every_check_passed(demo_out):
    """validation/data hides coulomb_friction@column_pivot:level=3e-4 (its MANIFEST.md)."""
    j = json.loads((demo_out / "diagnosis.json").read_text())
    assert [(e["name"], e["where"]) for e in j["effects"]] == [("coulomb_friction", "column_pivot")]
    assert j["explained"], j["verdict"]
    names = [c["name"] for c in j["checks"]]
    assert names.count("at_noise") == names.count("white") == 3
    assert {"needed", "determined", "plausible", "off_bounds", "consistent"} <= set(names)
    assert all(c["passed"] and c["tested"] for c in j["checks"]), [c for c in j["checks"] if not c["passed"]]
    (e,) = j["effects"]
    assert (e["needed"], e["determined"], e["plausible"], e["at_bound"]) == (True, True, True, False)


@lru_cache(maxsize=None)
def oov_diagnosis(kind: str):
    return dg.diagnose(oov.measurements(kind, seed=7))


@pytest.mark.slow
@pytest.mark.parametrize("kind", oov.KINDS)
def test_an_effect_outside_every_vocabulary_is_not_explained_by_named_effects(kind):
    d = oov_diagnosis(kind)
    assert not d.explained or d.discovered, d.verdict()
    if not d.explained:
        # ("No set of catalogue effects explains the data" is the negative verdict.)
        assert "the updated model explains the data" not in d.verdict()
        assert "model explains the data to within the noise" not in d.verdict()
        assert any(not c.passed for c in d.all_checks()) or d.failures()
