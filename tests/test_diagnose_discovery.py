"""Discovery (issue 11 item 3): the missing generalized force estimated by inverse dynamics,
its sparse model, and the gap it closes.

The oracle is independent of the workflow: runs of the analytic three-body model with a
known extra generalized force (``analytic.Model.extra_torque``), read through the sensor
of docs/conventions.md §6 (1 kHz, 0.02° noise, 0.005° quantum). The inverse dynamics must
give that force back, the sparse fit its terms and coefficients, and ``diagnose`` (MuJoCo
fits, blind) a ``discovered`` term that closes the gap, never an ``explained``.
"""

from __future__ import annotations

import json
import math

import mujoco
import numpy as np
import pytest

from platform_sim import PAPER, analytic, data, kinematics
from platform_sim import diagnose as dg
from platform_sim.diagnose import discovery as dc
from platform_sim.diagnose.discovery_sim import ACTUATOR
from platform_sim.diagnose.report import write
from platform_sim.sensor import Sensor

EXPERIMENTS = (("fall", -13.0, 0.0), ("push", -13.0, 0.2), ("pull", 13.0, -0.2))
S0 = kinematics.rest_length(PAPER)
K_SPRING, REST = 2e-3, 0.05      # N m/rad, rad: a spring at the column pivot
K_STROKE = 10.0                  # 1/m: the motor force grows by 10 % per 10 mm of stroke
COG_A, COG_P = 0.05, 6e-3        # N, m: a cogging force along the shaft


def spring(F):
    return lambda t, th, dth, kin: -K_SPRING * (th - REST)


def stroke(F):
    return lambda t, th, dth, kin: float(kin.dS) * F * K_STROKE * (float(kin.S) - S0)


def cogging(F):
    return lambda t, th, dth, kin: float(kin.dS) * COG_A * math.sin(2 * math.pi * float(kin.S) / COG_P)


TRUTH = {
    "none": (None, lambda v: 0.0 * v.theta),
    "spring": (spring, lambda v: -K_SPRING * (v.theta - REST)),
    "stroke": (stroke, lambda v: v.dSdth * v.F * K_STROKE * (v.S - v.S0)),
    "cogging": (cogging, lambda v: v.dSdth * COG_A * np.sin(2 * np.pi * v.S / COG_P)),
}


def runs(case: str, t_max: float = 0.5) -> list[data.Measurement]:
    """fall, push and pull on the analytic model with the case's extra force, measured."""
    make = TRUTH[case][0]
    out = []
    for k, (name, th0, F) in enumerate(EXPERIMENTS):
        model = analytic.Model(extra_torque=(make(F),) if make else ())
        tr = analytic.simulate(model, math.radians(th0), F, t_max=t_max)
        t = np.arange(0.0, tr.t[-1], 1e-3)
        theta = Sensor.from_degrees(1000.0, 0.02, 0.005, seed=k).read(tr.sol(t)[0])
        out.append(data.Measurement(t, theta, np.full(t.size, F), metadata={"name": name}))
    return out


def estimates(case: str):
    series = dg.prepare(runs(case))
    sigma = dg.estimate_noise(series).sigma
    return [dc.missing_force(s, [], sigma) for s in series]


@pytest.mark.parametrize("case, tol", [("spring", 0.25), ("stroke", 0.35)])
def test_missing_force_is_the_hidden_force(case, tol):
    """τ_missing from the smoothed data against the force the runs were made with: RMS
    error under tol of the force's RMS (seen: 0.16 for the spring, 0.25 for the stroke
    force, which steps with F at t = 0 and which the spline smears over its window)."""
    est = estimates(case)
    tau = np.concatenate([e.tau for e in est])
    truth = np.concatenate([TRUTH[case][1](e.vars) for e in est])
    assert np.sqrt(np.mean((tau - truth) ** 2)) < tol * np.sqrt(np.mean(truth**2))


def test_no_missing_force_gives_zero_and_no_term():
    """The model that made the data: τ_missing is noise (RMS < 6e-5 N m, against the
    2.6 mN m gravity torque at −13°; seen 3.5e-5) and the sparse fit selects nothing."""
    est = estimates("none")
    tau = np.concatenate([e.tau for e in est])
    assert np.sqrt(np.mean(tau**2)) < 6e-5
    terms, X, y = dc.library(est)
    assert dc.sparse_fit(X, y, terms).support == []


@pytest.mark.parametrize("case, expected", [
    ("spring", {"1 [N m]": K_SPRING * REST, "theta [N m/rad]": -K_SPRING}),
    ("stroke", {"F*(S-S0) [1/m]": K_STROKE}),
])
def test_sparse_fit_selects_the_terms(case, expected):
    """The equation-error STLSQ fit: exactly the terms of the hidden force, each
    coefficient within 3 % (seen: 0.8 % and 1.8 % for the spring, 0.3 % for the stroke)."""
    terms, X, y = dc.library(estimates(case))
    got = {t.name: c for t, c in dc.sparse_fit(X, y, terms).selected}
    assert set(got) == set(expected)
    for name, value in expected.items():
        assert got[name] == pytest.approx(value, rel=0.03)


def test_library_keeps_only_independent_columns():
    """cos θ is left out where 1 and θ already give it (R² > 0.99 over ±25°); θ, F and
    the cogging pair are kept."""
    terms, X, _ = dc.library(estimates("none"))
    names = [t.name for t in terms]
    assert "cos(theta) [N m]" not in names and {"theta [N m/rad]", "F [-]"} <= set(names)
    assert sum(t.pitch is not None for t in terms) == 2


@pytest.fixture(scope="module")
def stroke_diagnosis(tmp_path_factory):
    """The stroke-dependent force, diagnosed with no named effect tried (max_effects=0):
    discovery works on the baseline."""
    d = dg.diagnose(runs("stroke"), max_effects=0, nthread=1)
    out = tmp_path_factory.mktemp("stroke")
    return d, write(d, out, render=False), out


def test_stroke_force_is_discovered_not_explained(stroke_diagnosis):
    """§8: explained false, no effect, one discovered entry F·(S − S0) on the slide with
    the hidden coefficient within 3 %, resembling no named effect, a ΔBIC < 0; with the
    term every run is within 1.5 × the noise and below its RMSE without it."""
    d, j, _ = stroke_diagnosis
    assert j["explained"] is False and j["effects"] == []
    (entry,) = j["discovered"]
    assert entry["acts_on"] == "shaft_slide" and entry["resembles"] is None
    assert set(entry["coefficients"]) == {"F*(S-S0) [1/m]"}
    assert entry["coefficients"]["F*(S-S0) [1/m]"] == pytest.approx(K_STROKE, rel=0.03)
    assert entry["delta_bic"] < -10
    disc = d.discovery
    for s, before, after in zip(d.series, disc.before_term, disc.after_term):
        rb, ra = (float(np.sqrt(np.mean((p - s.theta) ** 2))) for p in (before, after))
        assert ra < 1.5 * d.sigma
        assert ra <= rb


def test_stroke_outputs(stroke_diagnosis):
    """The report's section and figures, and the XML: the term described (it is not
    affine: no actuator), replayed to REPLAY_TOL (write checks it)."""
    d, j, out = stroke_diagnosis
    assert {"discovered_force.png", "discovered_gap_fall.png"} <= set(j["figures"])
    assert (out / "discovered_force.png").is_file()
    assert "## Discovered term" in (out / "report.md").read_text()
    model = mujoco.MjModel.from_xml_path(str(out / "platform_updated.xml"))
    assert model.nu == 1
    assert "F·(S − S0)" in (out / "platform_updated.xml").read_text()
    assert json.loads((out / "diagnosis.json").read_text())["discovered"] == j["discovered"]


def test_spring_term_is_an_actuator_in_the_xml(tmp_path):
    """An affine term (spring at the column pivot, diagnosed with no named effect tried):
    carried exactly by the general actuator with biasprm (c0, c1, c2) = (k·rest, −k, ·)
    within 5 %, resembling joint_stiffness@column_pivot; the XML replays it (write checks
    it to REPLAY_TOL)."""
    d = dg.diagnose(runs("spring"), max_effects=0, nthread=1)
    j = write(d, tmp_path, render=False)
    (entry,) = j["discovered"]
    assert entry["resembles"] == "joint_stiffness@column_pivot"
    model = mujoco.MjModel.from_xml_path(str(tmp_path / "platform_updated.xml"))
    act = model.actuator(ACTUATOR)
    assert act.gainprm[0] == 0.0
    assert act.biasprm[0] == pytest.approx(K_SPRING * REST, rel=0.05)
    assert act.biasprm[1] == pytest.approx(-K_SPRING, rel=0.05)
    assert j["updated_model_replay_max_abs_rad"] <= 1e-9


def test_clean_data_trigger_no_discovery():
    """The model that made the data explains them: discovery does not run."""
    d = dg.diagnose(runs("none"), max_effects=0, nthread=1)
    assert d.explained and d.discovered == [] and d.discovery is None


def _rmse(preds, series) -> float:
    return math.sqrt(np.mean(np.concatenate([(p - s.theta) ** 2 for p, s in zip(preds, series)])))


@pytest.mark.slow
def test_cogging_diagnosed_blind():
    """Cogging (outside every vocabulary), diagnosed blind with the whole catalogue: not
    explained, a discovered sin/cos pair in S on the slide with the pitch within 5 % and
    the amplitude within 25 % (seen: 6.07 mm, 0.044 N), and the RMSE with the term below
    that of the effects found."""
    d = dg.diagnose(runs("cogging"))
    j = d.to_json()
    assert j["explained"] is False
    entry = next(e for e in j["discovered"] if e["acts_on"] == "shaft_slide")
    pair = [t for t, _ in d.discovery.selected if t.pitch is not None]
    assert len(pair) == 2 and pair[0].pitch == pytest.approx(COG_P, rel=0.05)
    amp = math.hypot(*(c for t, c in d.discovery.selected if t.pitch is not None))
    assert amp == pytest.approx(COG_A, rel=0.25)
    assert entry["delta_bic"] < 0 and entry["delta_bic_vs_effects_found"] < 0
    assert _rmse(d.discovery.after_term, d.series) < _rmse(d.after, d.series)


@pytest.mark.slow
def test_stroke_force_diagnosed_blind():
    """The stroke-dependent motor force, diagnosed blind with the whole catalogue: not
    explained; the named effects found stand in for it, so the term is found on top of the
    baseline (``on_top_of`` empty), F·(S − S0) within 3 % (seen: 0.1 %), and the model with
    it beats the effects found (BIC) and is within 1.5 × the noise on every run."""
    d = dg.diagnose(runs("stroke"))
    assert d.to_json()["explained"] is False
    (entry,) = d.discovered
    assert entry["on_top_of"] == [] and entry["delta_bic_vs_effects_found"] < 0
    assert entry["coefficients"]["F*(S-S0) [1/m]"] == pytest.approx(K_STROKE, rel=0.03)
    for s, p in zip(d.series, d.discovery.after_term):
        assert _rmse([p], [s]) < 1.5 * d.sigma


def test_irregular_times_leave_the_estimate():
    """The spline takes the sample times as they are: with ±0.1 ms of jitter on every
    sample time but the first, the spring's τ_missing is still within 25 % RMS of the truth
    (seen: 0.12) and the fit gives −k within 3 % (seen: 0.6 %)."""
    rng = np.random.default_rng(7)
    series = []
    for k, (name, th0, F) in enumerate(EXPERIMENTS):
        tr = analytic.simulate(analytic.Model(extra_torque=(spring(F),)), math.radians(th0), F, t_max=0.5)
        t = np.arange(0.0, tr.t[-1], 1e-3)
        t = np.sort(np.concatenate([[0.0], (t + rng.uniform(-1e-4, 1e-4, t.size))[1:]]))
        theta = Sensor.from_degrees(1000.0, 0.02, 0.005, seed=k).read(tr.sol(t)[0], t=t)
        series += dg.prepare([data.Measurement(t, theta, np.full(t.size, F), metadata={"name": name})])
    sigma = dg.estimate_noise(series).sigma
    est = [dc.missing_force(s, [], sigma) for s in series]
    tau = np.concatenate([e.tau for e in est])
    truth = np.concatenate([TRUTH["spring"][1](e.vars) for e in est])
    assert np.sqrt(np.mean((tau - truth) ** 2)) < 0.25 * np.sqrt(np.mean(truth**2))
    terms, X, y = dc.library(est)
    got = {t.name: c for t, c in dc.sparse_fit(X, y, terms).selected}
    assert got["theta [N m/rad]"] == pytest.approx(-K_SPRING, rel=0.03)


def test_dry_friction_term_resembles_coulomb(tmp_path):
    """Dry friction at the column pivot, diagnosed with no named effect tried: the
    discovered term is the sign term, its level within 10 % of the hidden 0.3 mN m (seen:
    0.6 %), and it resembles coulomb_friction@column_pivot."""
    level = 3e-4
    ms = []
    for k, (name, th0, F) in enumerate(EXPERIMENTS):
        tr = analytic.simulate(analytic.Model(coulomb=(("column_pivot", level),)), math.radians(th0), F, t_max=0.5)
        t = np.arange(0.0, tr.t[-1], 1e-3)
        theta = Sensor.from_degrees(1000.0, 0.02, 0.005, seed=k).read(tr.sol(t)[0])
        ms.append(data.Measurement(t, theta, np.full(t.size, F), metadata={"name": name}))
    d = dg.diagnose(ms, max_effects=0, nthread=1)
    (entry,) = d.discovered
    assert entry["resembles"] == "coulomb_friction@column_pivot"
    sign = next(c for t, c in d.discovery.selected if t.name.startswith("tanh"))
    assert -sign == pytest.approx(level, rel=0.1)


@pytest.mark.parametrize("dtheta0", [0.0, 0.35])
def test_moving_start_state_follows_the_analytic_model(dtheta0):
    """The MuJoCo state the term is simulated from, moving at θ̇0 [rad/s] (the loop's
    rates from its closure), against the analytic model integrated from (θ0, θ̇0): within
    2e-5 rad over 0.1 s (MuJoCo RK4 at 0.1 ms against DOP853; seen ~1e-6)."""
    from scipy.integrate import solve_ivp

    th0 = math.radians(-13.0)
    t = np.arange(0.0, 0.1, 1e-3)
    m = data.Measurement(t, np.full(t.size, th0), np.full(t.size, 0.2), metadata={"name": "push"})
    (s,) = dg.prepare([m])
    (mj,) = dc.simulate_term([s], [], [th0], 1e-4, [], dtheta0=[dtheta0])
    ref = solve_ivp(analytic.rhs, (0, t[-1]), [th0, dtheta0], args=(analytic.Model(), 0.2), t_eval=t,
                    method="DOP853", rtol=1e-11, atol=1e-13).y[0]
    assert np.max(np.abs(mj - ref)) < 2e-5


@pytest.mark.parametrize("found", ["sensor_delay:delay=0.005",
                                   "stribeck_friction@column_pivot:static=5e-3,kinetic=1e-4,speed=0.05"])
def test_the_term_simulation_is_diagnoses_rollout_with_the_effects_found(found):
    """discovery's forward simulation with no term against diagnose's rollouts, on the
    effects found: the same measured θ (a sensor delay applied on each run's own sample
    times; Stribeck friction stepped by platform_sim.stepping, whose static level holds
    the fall that its kinetic one alone lets go), to 1e-9 rad."""
    from platform_sim import effects as fx
    from platform_sim.commands.simulate import make_measurement
    from platform_sim.diagnose import discovery_sim
    from platform_sim.diagnose.rollouts import Simulator, predict

    ms = [make_measurement("mujoco", math.radians(-13.0), f, t_end=0.1,
                           sensor=Sensor.from_degrees(1000.0, 0.02, 0.0, 3), name="push") for f in (0.2, 0.0)]
    series = dg.prepare(ms)
    effects = [fx.parse_effect(found)]
    theta0 = [float(s.theta[0]) for s in series]
    a = discovery_sim.simulate_term(series, effects, theta0, 1e-3, [])
    sim = Simulator(series, nthread=1)
    try:
        b = predict(sim, effects, theta0, 1e-3)
    finally:
        sim.close()
    for x, y in zip(a, b):
        assert np.max(np.abs(x - y)) <= 1e-9
    if effects[0].name == "sensor_delay":
        assert np.all(a[0][:5] == a[0][0]) and a[0][10] != a[0][0]  # θ(0) held for the first 5 ms
    else:  # held (at the noise) where the kinetic level alone falls 7.6° in 0.1 s
        (c,) = discovery_sim.simulate_term(series[1:], [fx.parse_effect(
            "coulomb_friction@column_pivot:level=1e-4")], theta0[1:], 1e-3, [])
        assert abs(a[1][-1] - a[1][0]) < math.radians(1e-3) and abs(c[-1] - c[0]) > math.radians(5.0)
