"""The discrepancy workflow (issue 5): noise, the batched simulator, hidden effects found
and fitted, no effect on clean data, two effects, ambiguity, no-fit verdict, outputs and
bad input.

Data are made with the simulate machinery (``make_measurement``: MuJoCo, the sensor model
of docs/conventions.md §6) at realistic noise (0.02°, 0.005° quantization, 1 kHz) and given to
the workflow without the effect. The default suite runs a representative subset; the
sweep over every catalogue effect at random (seeded) magnitudes is ``-m slow``.
"""

from __future__ import annotations

import importlib
import json
import math
import zlib
from functools import lru_cache
from pathlib import Path

import mujoco
import numpy as np
import pytest

from platform_sim import PAPER, data, simulation
from platform_sim import diagnose as dg
from platform_sim.diagnose import report as report_mod
from platform_sim.diagnose.updated_model import REPLAY_TOL
from platform_sim import effects as fx
from platform_sim.commands.simulate import make_measurement
from platform_sim.sensor import Sensor

from diagnose_fixtures import assert_same_diagnosis, untimed

ROOT = Path(__file__).resolve().parents[1]
DEMO = ROOT / "validation" / "data"
NOISE_DEG = 0.02
QUANTUM_DEG = 0.005
RECORD_S = 0.5
"""A run is recorded until |θ| = 25° or for 0.5 s, whichever comes first (a platform
that sticks would otherwise fill 5 s with a stuck angle)."""
EXPERIMENTS = (("fall", -13.0, 0.0), ("push", -13.0, 0.2), ("pull", 13.0, -0.2))
RMSE_RATIO = 1.5
PARAM_TOL = 0.2


def measurements(effects=(), seed=0, experiments=EXPERIMENTS, model="mujoco", noise_deg=NOISE_DEG):
    """fall, push and pull with the effects hidden in them, as ``simulate`` makes them."""
    out = []
    for k, (name, theta0, force) in enumerate(experiments):
        m = make_measurement(model, math.radians(theta0), force, effects=list(effects),
                             sensor=Sensor.from_degrees(1000.0, noise_deg, QUANTUM_DEG, seed + k), name=name)
        keep = m.t <= RECORD_S + 1e-9
        out.append(data.Measurement(m.t[keep], m.theta[keep], m.force[keep], metadata=m.metadata))
    return out


def draw(name: str, where: str | None, rng: np.random.Generator) -> dict:
    """A random magnitude of an effect: 0.7 to 2.5 times its registry scale away from
    neutral, random sign where both are physical; end stops 16° to 22° out, on one side."""
    if name == "end_stop":
        a = rng.uniform(0.28, 0.38)
        return {"lower": -0.45, "upper": a} if rng.random() < 0.5 else {"lower": -a, "upper": 0.45}
    if name == "payload":
        sign = rng.choice([-1.0, 1.0], size=2)
        return {"mass": 0.02 * rng.uniform(0.7, 2.5), "x": 0.01 * sign[0] * rng.uniform(0.5, 1.5),
                "y": 0.01 * sign[1] * rng.uniform(0.5, 1.5)}
    out = {}
    for pi in fx.param_infos(name, where):
        sign = 1.0 if pi.lower >= pi.neutral else float(rng.choice([-1.0, 1.0]))
        out[pi.name] = pi.neutral + sign * pi.scale * rng.uniform(0.7, 2.5)
    return out


def hidden(label: str, seed: int) -> fx.Effect:
    name, _, where = label.partition("@")
    rng = np.random.default_rng(zlib.crc32(f"{label}/{seed}".encode()))
    return fx.make_effect(name, where or None, **draw(name, where or None, rng))


def param_errors(found: fx.Effect, true: fx.Effect) -> dict[str, float]:
    """|fitted − true| relative to the true departure from neutral (end stops: to the
    angle), for the parameters the data determine (an end stop out of reach is not)."""
    out = {}
    for pi in fx.param_infos(true.name, true.where):
        tv, fv = true.values[pi.name], found.values[pi.name]
        if true.name == "end_stop":
            if abs(tv) >= 0.449:
                continue
            out[pi.name] = abs(fv - tv) / abs(tv)
        else:
            out[pi.name] = abs(fv - tv) / abs(tv - pi.neutral)
    return out


@lru_cache(maxsize=None)
def diagnosed(label: str, seed: int):
    """(true effect, diagnosis) of fall/push/pull with one hidden effect."""
    true = hidden(label, seed)
    return true, dg.diagnose(measurements([true], seed=seed))


def named(d: dg.Diagnosis, true: fx.Effect) -> fx.Effect | None:
    hits = [e for e in d.effects if (e.name, e.where) == (true.name, true.where)]
    return hits[0] if hits and len(d.effects) == 1 else None


# ---------------------------------------------------------------------------------------
# noise and simulator


@pytest.mark.parametrize("sigma_deg", [0.005, 0.02, 0.1])
def test_noise_estimate_recovers_the_injected_noise(sigma_deg):
    ms = measurements(seed=5, noise_deg=sigma_deg)
    est = dg.estimate_noise(dg.prepare(ms))
    # 560 samples: the MAD-based estimate scatters by ~5 %; quantization (0.005°) adds
    # q²/12 to the variance, 8 % of it at the smallest σ.
    expected = math.hypot(sigma_deg, QUANTUM_DEG / math.sqrt(12))
    assert math.degrees(est.sigma) == pytest.approx(expected, rel=0.12)


def test_batched_simulator_matches_simulate_on_the_fine_step(mj_model):
    ms = measurements(seed=3)
    series = dg.prepare(ms)
    sim = dg.Simulator(series)
    try:
        theta0 = [float(s.theta[0]) for s in series]
        got = sim.true_theta([dg.Job((), k, theta0[k]) for k in range(3)], dg.fine_timestep())
        for k, s in enumerate(series):
            run = simulation.simulate(mj_model, theta0[k], float(s.force[0]), p=PAPER, t_end=float(s.t[-1]))
            ref = run.theta[np.round(s.t / mj_model.opt.timestep).astype(int)]
            assert np.max(np.abs(got[k] - ref)) < 1e-12
        # The fits' 1 ms step: far below the noise (here ~1e-5 of it).
        coarse = sim.true_theta([dg.Job((), k, theta0[k]) for k in range(3)], 1e-3)
        err = max(float(np.max(np.abs(a - b))) for a, b in zip(coarse, got))
        assert math.degrees(err) < 1e-3 * NOISE_DEG
    finally:
        sim.close()


# (every candidate's screening grid: tests/test_registry.py)


# ---------------------------------------------------------------------------------------
# hidden effects: a representative subset by default, the whole catalogue under -m slow

SUBSET = ["payload"]
"""The default suite's share of the sweep: the demo data set covers
coulomb_friction@column_pivot, the ambiguity test the actuator, the rest is -m slow."""
SWEEP = [str(c) for c in dg.catalogue() if c.kind.section == "7"]
"""Every §7 effect at every joint. The §7b effects have their own blind cases
(tests/test_diagnose_7b.py), with runs and values chosen so that each is identifiable:
draws around neutral do not fit their placement parameters (a Stribeck speed, a spring's
rest), and fall/push/pull alone do not show a static level above the kinetic one."""
SEEDS = (1, 2)


def _check_case(label: str, seed: int) -> None:
    true, d = diagnosed(label, seed)
    assert math.degrees(d.rmse_after) <= RMSE_RATIO * NOISE_DEG, d.verdict()
    found = named(d, true)
    if found is not None:
        errs = param_errors(found, true)
        assert max(errs.values()) <= PARAM_TOL, (str(found), str(true), errs)


@pytest.mark.parametrize("label", SUBSET)
def test_hidden_effect_is_named_and_fitted(label):
    true, d = diagnosed(label, 1)
    found = named(d, true)
    assert found is not None, f"hidden {true}, found {[str(e) for e in d.effects]}"
    assert max(param_errors(found, true).values()) <= PARAM_TOL
    assert math.degrees(d.rmse_after) <= RMSE_RATIO * NOISE_DEG
    assert d.explained
    # The residual before the effect is systematic; after it, white.
    before = dg.disagreement(d.series[0], d.before[0], d.sigma)
    after = dg.disagreement(d.series[0], d.after[0], d.sigma)
    assert before["lag1_autocorr"] > 0.9 and abs(after["lag1_autocorr"]) < 0.3


@pytest.mark.slow
@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("label", SWEEP)
def test_hidden_effect_sweep_case(label, seed):
    _check_case(label, seed)


@pytest.mark.slow
def test_hidden_effect_sweep_names_the_right_effect_in_90_percent():
    cases = [(label, seed) for label in SWEEP for seed in SEEDS]
    hits = []
    for label, seed in cases:
        true, d = diagnosed(label, seed)
        found = named(d, true)
        hits.append(found is not None)
        errs = param_errors(found, true) if found is not None else {}
        print(f"{label}/{seed}: hidden {true}; found {[str(e) for e in d.effects]}; "
              f"max param error {max(errs.values(), default=float('nan')):.3g}; "
              f"RMSE after {math.degrees(d.rmse_after) / NOISE_DEG:.2f} x noise; {d.elapsed_s:.1f} s")
    print(f"named {sum(hits)} of {len(hits)} ({100 * sum(hits) / len(hits):.0f} %)")
    misses = [f"{c[0]}/{c[1]}: {[str(e) for e in diagnosed(*c)[1].effects]}" for c, h in zip(cases, hits) if not h]
    assert sum(hits) / len(hits) >= 0.9, misses


def test_clean_data_get_no_effect():
    d = dg.diagnose(measurements(seed=11))
    assert d.effects == []
    assert d.explained
    assert math.degrees(d.rmse_after) <= RMSE_RATIO * NOISE_DEG
    # The last (only) round ranks the whole catalogue and none reaches the margin.
    assert len(d.last_ranking()) == len(dg.catalogue())
    assert min(r.delta_bic for r in d.last_ranking()) > -dg.MARGIN


TWO = (fx.make_effect("payload", mass=0.03, x=0.008, y=0.012),
       fx.make_effect("coulomb_friction", "column_pivot", level=4e-4))


@lru_cache(maxsize=None)
def two_effects() -> dg.Diagnosis:
    # Two effects at most: the round after (nothing helps) is what the clean-data test
    # checks; here, which two are found and how well.
    return dg.diagnose(measurements(TWO, seed=21), max_effects=2)


@pytest.mark.slow  # a minute: the default suite keeps the demo; this case is also the benchmark's
def test_two_hidden_effects_are_both_found():
    """The paper's case: a larger load on the platform, and dry friction in its bearing.

    (With a payload to fit as well, friction at the column pivot and at the shaft pin come
    within the margin of each other below ~3e-4 N m on these three runs, and the diagnosis
    then reports them as ambiguous; at 4e-4 N m they are 25-35 apart.)"""
    true = list(TWO)
    d = two_effects()
    assert sorted((e.name, e.where) for e in d.effects) == sorted((e.name, e.where) for e in true)
    for t in true:
        (f,) = [e for e in d.effects if e.name == t.name]
        assert max(param_errors(f, t).values()) <= PARAM_TOL, (str(f), str(t))
    assert math.degrees(d.rmse_after) <= RMSE_RATIO * NOISE_DEG


@pytest.mark.slow
def test_two_effects_are_found_alike_on_a_leaping_clock(monkeypatch):
    """The two-effect set diagnosed with every clock of the time module leaping 1000 s
    per reading (with no time budget nothing may read a clock to decide): the same
    diagnosis.json as on the real clock, wall times aside."""
    import time

    ref = json.loads(json.dumps(report_mod._finite(two_effects().to_json())))
    ms = measurements(TWO, seed=21)

    def leap(state=[0.0]):
        state[0] += 1000.0
        return state[0]

    for name in ("perf_counter", "monotonic", "time", "process_time"):
        monkeypatch.setattr(time, name, leap)
    d = dg.diagnose(ms, max_effects=2)
    monkeypatch.undo()
    assert_same_diagnosis(json.loads(json.dumps(report_mod._finite(d.to_json()))), ref)
    assert sorted(e.name for e in d.effects) == ["coulomb_friction", "payload"]


@lru_cache(maxsize=None)
def one_push_with_gain():
    return measurements([fx.make_effect("actuator_gain", gain=1.2)], seed=31, experiments=[("push", -13.0, 0.2)])


def test_gain_and_offset_are_ambiguous_on_one_push_and_the_report_says_which_run_splits_them():
    # At one constant force F, gain g and offset f apply the same force when f = (g − 1) F.
    d = dg.diagnose(one_push_with_gain())
    assert [e.name for e in d.effects] in (["actuator_gain"], ["actuator_offset"])
    (amb,) = d.ambiguity
    other = {"actuator_gain": "actuator_offset", "actuator_offset": "actuator_gain"}[d.effects[0].name]
    assert other in [a["name"] for a in amb]
    a = next(a for a in amb if a["name"] == other)
    assert abs(a["delta_bic"] - d.found[0].delta_bic) < dg.MARGIN
    # The two fitted models give the same push; a run at another force tells them apart.
    assert a["tell_apart"]["experiment"].startswith(("pull", "fall"))
    assert a["tell_apart"]["over_noise"] > 10
    j = d.to_json()
    assert j["effects"][0]["ambiguous_with"][0]["name"] == other


def test_data_the_catalogue_cannot_explain_get_that_verdict():
    # A 30 Hz vibration of 0.15° on the angle signal (a shaking base, say): no effect of
    # the catalogue makes an oscillation, so none may be named with confidence.
    ms = measurements(seed=41)
    for m in ms:
        m.theta = m.theta + math.radians(0.15) * np.sin(2 * math.pi * 30.0 * m.t)
    d = dg.diagnose(ms)
    assert not d.explained
    assert math.degrees(d.rmse_after) > RMSE_RATIO * NOISE_DEG
    v = d.verdict()
    assert v.startswith("No ") and "unexplained" in v
    best = d.best_candidate()
    assert best is not None and str(best.cand) in v or any(str(e) in v for e in d.effects)
    assert d.to_json()["explained"] is False


# ---------------------------------------------------------------------------------------
# the command: outputs and bad input


def test_a_second_diagnosis_in_one_folder_replaces_the_first(demo_out):
    names = sorted(p.name for p in demo_out.iterdir())
    assert names == sorted(["candidates.png", "diagnosis.json", "notes.txt", "platform_updated.xml", "report.md"]
                           + [f"experiment_{m.name}.png" for m in data.read_dataset(DEMO)])
    assert not any(p.name.startswith(".") for p in demo_out.parent.iterdir())


def test_demo_data_set_is_diagnosed(demo_out):
    """validation/data hides coulomb_friction@column_pivot:level=3e-4 (its MANIFEST.md)."""
    j = json.loads((demo_out / "diagnosis.json").read_text())
    assert set(j) >= {"effects", "rmse_before_deg", "rmse_after_deg", "noise_deg", "candidates"}
    (e,) = j["effects"]
    assert (e["name"], e["where"]) == ("coulomb_friction", "column_pivot")
    assert set(e) >= {"name", "where", "params", "stderr", "delta_bic"}
    assert e["params"]["level"] == pytest.approx(3e-4, rel=PARAM_TOL)
    assert abs(e["params"]["level"] - 3e-4) < 4 * e["stderr"]["level"]
    assert e["delta_bic"] <= -dg.MARGIN
    assert j["noise_deg"] == pytest.approx(NOISE_DEG, rel=0.12)
    assert j["rmse_before_deg"] > 10 * j["noise_deg"]
    assert j["rmse_after_deg"] <= RMSE_RATIO * j["noise_deg"]
    # The last round ranks every candidate left, best first; none passes the margin.
    c = j["candidates"]
    assert len(c) == len(dg.catalogue()) - 1
    assert [x["delta_bic"] for x in c] == sorted(x["delta_bic"] for x in c)
    assert all(x["delta_bic"] > -dg.MARGIN for x in c)
    for name in ["report.md", "candidates.png"] + [f"experiment_{m.name}.png" for m in data.read_dataset(DEMO)]:
        assert (demo_out / name).stat().st_size > 0, name
    report = (demo_out / "report.md").read_text()
    assert "coulomb_friction@column_pivot" in report and "## Candidate ranking" in report


def test_updated_model_loads_and_reproduces_the_fitted_run(demo_out):
    """platform_updated.xml, on its own: loaded, run on each CSV with the fitted θ0 and the
    CSV's force, it gives the RMSE diagnosis.json reports."""
    j = json.loads((demo_out / "diagnosis.json").read_text())
    model = mujoco.MjModel.from_xml_path(str(demo_out / "platform_updated.xml"))
    assert model.opt.timestep == pytest.approx(1e-4)
    assert model.dof_frictionloss[model.joint("column_pivot").dofadr[0]] == pytest.approx(
        j["effects"][0]["params"]["level"], rel=1e-12)
    by_name = {e["name"]: e for e in j["experiments"]}
    sq, n = 0.0, 0
    for m in data.read_dataset(DEMO):
        e = by_name[m.name]
        theta0 = math.radians(e["theta0_after_deg"])
        run = simulation.simulate(model, theta0, float(m.force[0]), p=PAPER, t_end=float(m.t[-1]))
        pred = run.theta[np.round(m.t / model.opt.timestep).astype(int)]
        rmse = math.degrees(float(np.sqrt(np.mean((pred - m.theta) ** 2))))
        assert rmse == pytest.approx(e["after"]["rmse_deg"], rel=1e-9)
        sq += float(np.sum((pred - m.theta) ** 2))
        n += m.n
    assert math.degrees(math.sqrt(sq / n)) == pytest.approx(j["rmse_after_deg"], rel=1e-9)
    assert j["updated_model_replay_max_abs_rad"] <= REPLAY_TOL


@pytest.mark.parametrize(
    "args, message",
    [
        (["nowhere.csv"], "nowhere.csv: no such file or folder"),
        (["--margin", "-1", "{demo}"], "--margin must be a positive number"),
        (["--max-effects", "x", "{demo}"], "argument --max-effects: invalid int value"),
    ],
)
def test_bad_input_is_one_line_exit_2_and_writes_nothing(cli, tmp_path, args, message):
    out = tmp_path / "out"
    code, stdout, err = cli("diagnose", *[a.format(demo=DEMO) for a in args], "--out", out)
    assert code == 2
    assert err.count("\n") == 1 and message in err
    assert not out.exists()


def test_bad_csv_names_file_line_and_column(cli, tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("# platform-sim measurement v1\nt,theta,force\n" + "".join(
        f"{i / 1000:.3f},{'x' if i == 4 else -0.2269},0\n" for i in range(20)))
    out = tmp_path / "out"
    code, _, err = cli("diagnose", bad, "--out", out)
    assert code == 2 and err.count("\n") == 1
    assert "bad.csv:7:" in err and "'theta'" in err
    assert not out.exists()


def test_same_inputs_same_diagnosis():
    """Twice, on one thread and on two with the second process (the whole catalogue,
    its Stribeck and load friction candidates stepped in Python): the same diagnosis."""
    a, b = (dg.diagnose(one_push_with_gain(), nthread=n).to_json() for n in (1, 2))
    assert a["effects"][0]["name"] in ("actuator_offset", "actuator_gain")
    assert json.dumps(untimed(a), sort_keys=True) == json.dumps(untimed(b), sort_keys=True)


@pytest.mark.parametrize("spec", ["viscous_friction@column_pivot:coef=2e-6", "payload:mass=0.03,x=0.01,y=-0.005"])
def test_the_early_stop_of_a_fit_moves_nothing_that_matters(spec, monkeypatch):
    """A fit stopped once an iteration gains < FTOL against the same fit run to the
    optimizer's own end (FTOL = 0): BIC within 2 FTOL n / RSS, each parameter within
    0.1 of its standard error, and fewer rollouts."""
    from platform_sim.diagnose import problem as pb_mod
    from platform_sim.diagnose.candidates import Candidate

    fit_mod = importlib.import_module("platform_sim.diagnose.fit")
    true = fx.parse_effect(spec)
    series = dg.prepare(measurements([true], seed=11))
    sim = dg.Simulator(series, nthread=1)
    try:
        sigma = dg.estimate_noise(series).sigma
        pb = pb_mod.Problem(sim, [Candidate(true.name, true.where)], sigma, 1e-3)
        start = {k: 0.5 * v for k, v in true.values.items()}  # half-way from neutral (0 for these)
        z0 = pb.to_z([start], [float(s.theta[0]) for s in series])
        early, ftol = fit_mod.fit(pb, z0), fit_mod.FTOL
        monkeypatch.setattr(fit_mod, "FTOL", 0.0)
        full = fit_mod.fit(pb, z0)
    finally:
        sim.close()
    assert early.converged and full.converged and early.nfev < full.nfev
    assert abs(early.bic - full.bic) <= 2 * ftol * early.n / full.rss
    for key, value in full.effects[0].values.items():
        assert abs(early.effects[0].values[key] - value) <= 0.1 * full.stderr[0][key], key
