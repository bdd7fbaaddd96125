"""Bounded, honest work (issue 11, item 5): every candidate a verdict rests on is fitted or
listed in ``not_fitted`` with why; ``--time-budget``; and the force profile that splits
an ambiguity (item 4).

The time-varying-force case is blind: data made with ``simulate``'s machinery and a
force profile of :mod:`platform_sim.force_profiles`, the effect withheld from the workflow.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
import time
from functools import lru_cache
from pathlib import Path

import numpy as np
import pytest

from platform_sim import data, force_profiles
from platform_sim import diagnose as dg
from platform_sim import effects as fx
from platform_sim import experiments as ex
from platform_sim.diagnose import budget as budget_mod
from platform_sim.diagnose import design, report
from platform_sim.diagnose.design import PROFILES, best_profile, tell_apart
from platform_sim.diagnose.selection import BUDGET, SCREENED, Workflow
from platform_sim.errors import InputError
from platform_sim.sensor import Sensor
from platform_sim.synthesis import make_measurement

from diagnose_fixtures import assert_same_diagnosis

ROOT = Path(__file__).resolve().parents[1]
DEMO = ROOT / "validation" / "data"
FRICTION = 6e-4
"""[N m] the hidden dry friction at the motor pivot (3 registry scales)."""
PROFILE_RUNS = (("square", "square:amp=0.2,freq_hz=5,offset=-0.07"),
                ("chirp", "chirp:amp=0.2,f0_hz=3,f1_hz=15,t1=0.6,offset=-0.07"))
"""0.2 N square waves at 5 Hz and a 3-15 Hz chirp about the -0.07 N that holds the platform
near level, from 0°: the platform swings through about ±20° and reverses 3 to 5 times, so
the friction sticks at every reversal."""


@lru_cache(maxsize=None)
def square_and_chirp():
    hidden = [fx.make_effect("coulomb_friction", "motor_pivot", level=FRICTION)]
    return [make_measurement("mujoco", 0.0, force_profiles.parse(spec, hold=1e-3), t_end=0.6, effects=hidden,
                             sensor=Sensor.from_degrees(1000.0, 0.02, 0.005, 7 + k), name=name)
            for k, (name, spec) in enumerate(PROFILE_RUNS)]


@lru_cache(maxsize=None)
def square_and_chirp_diagnosis():
    # One effect at most: the round after it (nothing helps, every fit on the 0.1 ms step
    # dry friction needs) is the clean-data tests' concern, and costs minutes here.
    return dg.diagnose(square_and_chirp(), max_effects=1)


def test_the_data_swing_and_reverse_under_the_force_profiles():
    for m in square_and_chirp():
        assert np.ptp(m.force) == pytest.approx(0.4, abs=1e-3)  # ± 0.2 N
        reversals = np.count_nonzero(np.diff(np.sign(np.diff(m.theta[::10]))))
        assert reversals >= 3 and np.max(np.abs(np.degrees(m.theta))) < 30


@pytest.mark.slow  # 40 s: dry friction is found on the demo in the default suite
def test_dry_friction_at_the_motor_pivot_under_square_waves_and_a_chirp_is_found():
    d = square_and_chirp_diagnosis()
    (e,) = d.effects
    assert (e.name, e.where) == ("coulomb_friction", "motor_pivot")
    ci = d.final.ci95[0]["level"]
    assert ci is not None and abs(e.values["level"] - FRICTION) <= ci
    assert d.rmse_after <= dg.EXPLAINED_RATIO * d.sigma and d.explained and d.complete
    assert d.budget_ran_out is None
    # Every candidate of the round was fitted or screened out with its reason, none left
    # by a budget (the failure: the true one, scored on the coarse grid only, was
    # never fitted), and the pick is on the finer step it needs.
    (rd,) = d.rounds
    assert all(nf["cause"] == SCREENED for nf in d.not_fitted)
    assert {nf["candidate"] for nf in d.not_fitted} == {str(r.cand) for r in rd.ranking if r.fit is None}
    true = next(r for r in rd.ranking if r.cand == rd.accepted.cand)
    assert true.settled and true.fit.dt < d.fit_dt
    # Each candidate screened out: its promise short of half the best ΔBIC seen before it.
    for nf in d.not_fitted:
        promise, best = (float(x.split(" ")[0].rstrip(")")) for x in nf["reason"].split("(dBIC ")[1:])
        assert promise > 0.5 * best and best <= min(r.screen.delta_bic for r in rd.ranking)


class Clock:
    """A fake ``time.perf_counter`` that advances 1 s per reading, but while ``frozen``."""

    def __init__(self):
        self.t = 0.0
        self.frozen = False

    def perf_counter(self):
        self.t += 0.0 if self.frozen else 1.0
        return self.t


def frozen_in_the_baseline_fit(monkeypatch, clock: Clock) -> None:
    """The clock stands still inside the baseline fit (which reads it after each
    iteration), so that the readings a test counts are the selection's."""
    inner = Workflow.fit_baseline

    def fit_baseline(self):
        clock.frozen = True
        try:
            return inner(self)
        finally:
            clock.frozen = False

    monkeypatch.setattr(Workflow, "fit_baseline", fit_baseline)


def test_a_budget_cut_stops_the_round_where_it_is_and_lists_what_was_not_fitted(monkeypatch):
    # The budget is read once when it starts and once before each fit: 6 s on a clock
    # that advances 1 s per reading leaves time for the first 5 readings (the round's start
    # and 4 fits), the rest of the round is cut.
    clock = Clock()
    monkeypatch.setattr(budget_mod, "time", clock)
    frozen_in_the_baseline_fit(monkeypatch, clock)
    ms = data.read_dataset(DEMO)
    d = dg.diagnose(ms, time_budget=6.0)
    assert d.budget_s == 6.0 and d.budget_ran_out.startswith("round 1:")
    (rd,) = d.rounds
    fitted = [r for r in rd.ranking if r.fit is not None]
    assert len(fitted) == 4
    cut = [nf for nf in d.not_fitted if nf["cause"] == BUDGET and nf["reason"] == "time budget"]
    screened = [nf for nf in d.not_fitted if nf["cause"] == SCREENED]
    assert len(cut) + len(screened) == len(rd.ranking) - 4 and all(nf["round"] == 1 for nf in cut) and cut
    # The cut candidates are those the screening ranked after the fourth fit (each
    # special case moved just before the candidate nesting it), but those it screened out.
    from platform_sim.diagnose.selection import _nested_first

    order = [str(sc.cand) for sc in _nested_first(sorted((r.screen for r in rd.ranking), key=lambda sc: sc.promise))]
    fourth = max(order.index(str(r.cand)) for r in fitted)
    assert [nf["candidate"] for nf in cut] == [c for c in order[fourth + 1:]
                                               if c not in {nf["candidate"] for nf in screened}]
    # No leader could be settled on its timestep: nothing is added, nothing explained,
    # and the leader is listed as fitted on the fit timestep only.
    assert rd.accepted is None and d.effects == [] and not d.explained
    leader = min(fitted, key=lambda r: r.delta_bic)
    unsettled = [nf["candidate"] for nf in d.not_fitted if "not settled" in nf["reason"]]
    assert str(leader.cand) in unsettled
    # Unfinished, and said so: the leader with its figures, never "no candidate explains".
    j = d.to_json()
    assert not d.complete and j["complete"] is False and j["explained"] is False
    v = d.verdict()
    assert v.startswith("Unfinished: the time budget (6 s) ran out before the diagnosis was complete")
    rmse = math.degrees(leader.fit.rmse * d.sigma)
    assert (f"Best so far: the leading candidate, {leader.cand} (dBIC {leader.delta_bic:+.1f}, fitted on the "
            f"0.001 s step only, not settled on its accurate timestep), would bring the RMSE from "
            f"{math.degrees(d.rmse_before):.4f} deg to {rmse:.4f} deg") in v
    assert "No candidate" not in v and "explains" not in v
    assert f"Not done: {d.budget_ran_out}" in v and "not_fitted" in v
    assert j["budget"]["not_done"][0] == d.budget_ran_out == d.budget_cuts[0]


class Leaping:
    """A clock that jumps ``step`` seconds at every reading (a machine so slow that any
    decision taken on a clock would come out otherwise); counts its readings."""

    def __init__(self, step: float = 1000.0):
        self.t, self.step, self.reads = 0.0, step, 0

    def __call__(self) -> float:
        self.t += self.step
        self.reads += 1
        return self.t


def leaping_clocks(monkeypatch) -> Leaping:
    """Every clock of the time module made one leaping clock."""
    clock = Leaping()
    for name in ("perf_counter", "monotonic", "time", "process_time"):
        monkeypatch.setattr(time, name, clock)
    return clock


def test_with_no_time_budget_no_clock_decides_anything(demo_out, monkeypatch):
    """The demo with default options on a clock that leaps 1000 s per reading gives the
    command's diagnosis.json (made on the real clock): the same effects, values to 1e-9,
    verdict and every check. The budget itself never reads a clock then."""
    j_ref = json.loads((demo_out / "diagnosis.json").read_text())
    ms = data.read_dataset(DEMO)
    clock = leaping_clocks(monkeypatch)
    b = budget_mod.Budget(None, clock=clock)
    assert not b.expired() and b.left() == math.inf and clock.reads == 0
    d = dg.diagnose(ms)
    monkeypatch.undo()
    assert clock.reads > 0  # the wall times reported read it: they decide nothing
    j = json.loads(json.dumps(report._finite(d.to_json())))
    assert j["complete"] is True and j["explained"] is True and j_ref["complete"] is True
    assert_same_diagnosis(j, j_ref)


@pytest.mark.slow
def test_under_load_the_command_gives_the_same_diagnosis(demo_out, tmp_path):
    """The demo through the command while two busy processes share the cores: the same
    diagnosis.json as the session's (made at whatever load the suite ran at)."""
    busy = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(2)]
    try:
        out = tmp_path / "out"
        subprocess.run([sys.executable, "-m", "platform_sim", "diagnose", str(DEMO), "--out", str(out), "--quiet",
                        "--no-render"], check=True, stdout=subprocess.DEVNULL, timeout=1800)
    finally:
        for p in busy:
            p.kill()
            p.wait()
    assert_same_diagnosis(json.loads((out / "diagnosis.json").read_text()),
                          json.loads((demo_out / "diagnosis.json").read_text()))


def test_time_budget_spent_writes_the_result_so_far(cli, tmp_path):
    out = tmp_path / "out"
    code, stdout, err = cli("diagnose", DEMO, "--out", out, "--time-budget", "0.001", "--no-render")
    assert code == 0 and "Traceback" not in err
    # The budget runs out in the baseline fit's first iteration: it stops there, and no
    # round starts (the progress says why).
    assert "the baseline fit stopped after 1 iteration" in err and "round 1 not started" in err
    j = json.loads((out / "diagnosis.json").read_text())
    base = "the baseline fit: stopped after 1 iteration, not converged"
    cut = f"round 1 not started: its {len(dg.catalogue())} candidates not fitted"
    assert j["budget"]["time_budget_s"] == 0.001 and j["budget"]["ran_out"] == base
    assert j["budget"]["not_done"][:2] == [base, cut]
    assert sorted(nf["candidate"] for nf in j["not_fitted"]) == sorted(map(str, dg.catalogue()))
    assert {nf["reason"] for nf in j["not_fitted"]} == {"time budget"}
    assert j["effects"] == [] and j["explained"] is False and j["complete"] is False
    assert j["verdict"].startswith("Unfinished: the time budget (0.001 s) ran out") and "Best so far: nothing fitted" \
        in j["verdict"] and f"Not done: {base}" in j["verdict"] and cut in j["verdict"]
    assert "**Unfinished (time budget).**" in (out / "report.md").read_text()
    assert (out / "report.md").exists() and (out / "platform_updated.xml").exists()


@pytest.mark.parametrize("value, message", [
    ("0", "--time-budget must be a finite number of seconds > 0, got '0'"),
    ("-5", "--time-budget must be a finite number of seconds > 0, got '-5'"),
    ("nan", "--time-budget must be a finite number of seconds > 0, got 'nan'"),
    ("inf", "--time-budget must be a finite number of seconds > 0, got 'inf'"),
    ("ten", "--time-budget must be a number of seconds > 0, got 'ten'"),
])
def test_bad_time_budget_is_one_line_exit_2_and_writes_nothing(cli, tmp_path, value, message):
    out = tmp_path / "out"
    code, _, err = cli("diagnose", DEMO, "--out", out, f"--time-budget={value}")
    assert code == 2 and err.count("\n") == 1 and "Traceback" not in err
    assert message in err
    assert not out.exists()


@pytest.mark.parametrize("value", [0.0, -1.0, math.nan, math.inf, "x", None])
def test_library_refuses_a_bad_budget(value):
    if value is None:
        assert budget_mod.Budget(None).left() == math.inf
        return
    with pytest.raises(InputError, match="--time-budget"):
        budget_mod.check_time_budget(value)


# -- the force profile that splits an ambiguity -----------------------------------------

GAIN = [fx.make_effect("actuator_gain", gain=1.2)]
OFFSET = [fx.make_effect("actuator_offset", force=0.04)]
"""At the standard push's constant 0.2 N, a gain of 1.2 and an offset of 0.04 N apply the
same force: the pair no constant-force run can split."""


def _theta(cli, tmp_path, command: str, effects, name: str) -> np.ndarray:
    argv = command.split()[1:]  # the command as the report gives it, less "platform-sim"
    argv = [a.strip("'") for a in argv]
    out = tmp_path / f"{name}.csv"
    code, _, err = cli(*argv, *[f"--effect={e}" for e in effects], "--out", out)
    assert code == 0, err
    return data.read_csv(out).theta


def test_the_proposed_profile_splits_a_pair_the_standard_push_cannot(cli, tmp_path):
    ta = tell_apart(GAIN, OFFSET)
    push = next(e for e in ex.standard_experiments() if e.name == "push_gravity_friction")
    same = design.Runs().difference(GAIN, OFFSET, push.params(), (), push.theta0, push.force, push.name)
    assert same[0] < 1e-9  # identical at constant 0.2 N
    pr = ta["profile"]
    assert pr["force_profile"] in PROFILES and pr["rms_diff_deg"] > 0.5
    # The run it names, made with `platform-sim simulate` as a user would (1 kHz samples
    # of the same runs), differs by the RMS it reports.
    a = _theta(cli, tmp_path, pr["simulate"], GAIN, "gain")
    b = _theta(cli, tmp_path, pr["simulate"], OFFSET, "offset")
    rms = math.degrees(float(np.sqrt(np.mean((a - b) ** 2))))
    assert rms == pytest.approx(pr["rms_diff_deg"], rel=0.05)


def test_shared_runs_give_the_fresh_answer_and_simulate_each_model_once():
    """One Runs for a found model and two alternatives: each alternative's design is the
    one made from scratch, and the found model's runs are simulated once (the standard
    experiments and the profiles from each start, per model)."""
    runs = design.Runs()
    alternatives = [OFFSET, [fx.make_effect("actuator_gain", gain=1.1)]]
    for alt in alternatives:
        assert tell_apart(GAIN, alt, runs=runs) == tell_apart(GAIN, alt)
    per_model = len(ex.standard_experiments()) + len(PROFILES) * len(design.PROFILE_THETA0_DEG)
    assert len(runs._cache) == per_model * (1 + len(alternatives))


def test_identical_models_have_nothing_to_split():
    pr = best_profile(GAIN, [fx.make_effect("actuator_gain", gain=1.2)])
    assert pr["rms_diff_deg"] == 0.0


def test_an_ambiguity_in_the_report_names_the_profile(tmp_path):
    ms = [make_measurement("mujoco", math.radians(-13.0), 0.2, effects=GAIN,
                           sensor=Sensor.from_degrees(1000.0, 0.02, 0.005, 31), name="push")]
    d = dg.diagnose(ms)
    (amb,) = d.ambiguity
    other = {"actuator_gain": "actuator_offset", "actuator_offset": "actuator_gain"}[d.effects[0].name]
    a = next(a for a in amb if a["name"] == other)
    pr = a["tell_apart"]["profile"]
    assert pr["over_noise"] == pytest.approx(math.radians(pr["rms_diff_deg"]) / d.sigma, rel=1e-12)
    assert pr["over_noise"] > 10
    report.write(d, tmp_path / "out", render=False)
    j = json.loads((tmp_path / "out" / "diagnosis.json").read_text())
    assert j["effects"][0]["ambiguous_with"][0]["tell_apart"]["profile"]["force_profile"] == pr["force_profile"]
    assert f"`{pr['force_profile']}`" in (tmp_path / "out" / "report.md").read_text()


# ---------------------------------------------------------------------------------------
# a candidate decided by the special case it nests


def test_candidates_decided_by_their_special_case_or_the_screening_are_not_fits_not_made(demo_out):
    """The demo's round 2 (nothing helps): no candidate is fitted; each is listed in
    not_fitted as decided by its special case (Stribeck friction whose Coulomb case does
    not help) or by the screening (its promise short of half the margin), and neither
    the verdict nor the round's line counts it as a fit not made."""
    from platform_sim.diagnose.selection import MARGIN, NESTED, SCREENED

    j = json.loads((demo_out / "diagnosis.json").read_text())
    second = [nf for nf in j["not_fitted"] if nf["round"] == 2]
    assert len(second) == len(dg.catalogue()) - 1
    assert all(nf["cause"] in (NESTED, SCREENED) for nf in second)
    for nf in second:
        if nf["cause"] == SCREENED:
            promise = float(nf["reason"].split("promise (dBIC ")[1].split(" ")[0])
            assert promise > -0.5 * MARGIN
    assert {r["scored_by"] for r in j["rounds"][1]["ranking"]} <= {"screen", "linear prediction"}
    printed = (demo_out.parent / "printed.txt").read_text()
    assert "not made" not in j["verdict"] and "not fitted" not in printed


def test_the_special_case_is_fitted_first():
    from platform_sim.diagnose.candidates import Candidate
    from platform_sim.diagnose.selection import _nested_first
    from platform_sim.diagnose.screening import Screen

    def sc(name, where=None):
        return Screen(Candidate(name, where), {}, 0.0, 0.0, 1e-3, 0.0)

    order = [sc("stribeck_friction", "shaft_pin"), sc("payload"), sc("coulomb_friction", "shaft_pin"),
             sc("coulomb_friction", "motor_pivot"), sc("stribeck_friction", "motor_pivot")]
    got = [str(x.cand) for x in _nested_first(order)]
    assert got == ["coulomb_friction@shaft_pin", "stribeck_friction@shaft_pin", "payload",
                   "coulomb_friction@motor_pivot", "stribeck_friction@motor_pivot"]


def test_a_budget_spent_in_the_round_that_adds_one_effect_cuts_no_elimination(monkeypatch):
    """With one effect there is nothing to eliminate: a budget spent by the end of round 1
    cuts round 2 (not started), and does not claim to have cut a backward elimination."""
    from platform_sim.diagnose.selection import Workflow

    rounds = []
    original = Workflow.round

    def round_then_spend(self, current, number):
        rd = original(self, current, number)
        rounds.append(rd)
        self.budget.deadline = -math.inf  # spent as the round ends
        return rd

    monkeypatch.setattr(Workflow, "round", round_then_spend)
    ms = data.read_dataset(DEMO)
    d = dg.diagnose(ms, cands=[dg.Candidate("coulomb_friction", "column_pivot"), dg.Candidate("payload")],
                    time_budget=600.0)
    assert len(rounds) == 1 and rounds[0].accepted is not None
    assert [e.name for e in d.effects] == ["coulomb_friction"]
    assert d.budget_ran_out == "round 2 not started: its 1 candidates not fitted"


def test_a_budget_spent_inside_the_baseline_fit_stops_it_there(monkeypatch):
    """Finding 5 of issue 18: the baseline fit, which every later stage waits for, is cut
    after the iteration in which the budget runs out (0.5 s on a clock advancing 1 s per
    reading: after its first), and the diagnosis says it is unfinished and why."""
    monkeypatch.setattr(budget_mod, "time", Clock())
    d = dg.diagnose(data.read_dataset(DEMO), time_budget=0.5)
    assert d.baseline.cut and not d.baseline.converged
    assert d.baseline.iterations == 1
    assert d.budget_ran_out == "the baseline fit: stopped after 1 iteration, not converged"
    assert d.rounds == [] and d.effects == [] and not d.complete and not d.explained
    cut = [nf for nf in d.not_fitted if nf["cause"] == BUDGET]
    assert cut and all(nf["round"] == 1 for nf in cut)
    assert d.verdict().startswith("Unfinished: the time budget (0.5 s) ran out")


def test_a_budget_spent_before_each_effects_need_cuts_those_refits(monkeypatch):
    """The refits of the final model without each effect found (the verdict's `needed`)
    run when the budget is spent, but stop after their first iteration, and the diagnosis
    says it is unfinished: --time-budget covers them too (issue 18, item 4)."""
    inner = Workflow.finalize
    refits = []

    def finalize(self, final, found):
        self.budget.deadline = -math.inf  # spent from here on
        real = self.without

        def without(f, i, stop=None):
            refits.append(real(f, i, stop=stop))
            return refits[-1]

        self.without = without
        return inner(self, final, found)

    monkeypatch.setattr(Workflow, "finalize", finalize)
    d = dg.diagnose(data.read_dataset(DEMO), time_budget=1e9)
    assert refits and all(g.cut and g.iterations == 1 and not g.converged for g in refits)
    assert d.budget_ran_out == ("each effect's need: the final model without it not refitted to convergence "
                                "(its dBIC an upper bound)")
    assert not d.complete and not d.explained and d.verdict().startswith("Unfinished: the time budget")
