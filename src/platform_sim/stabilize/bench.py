"""One bench run, from its settings to its files (``platform-sim stabilize``).

:func:`run` builds the plant (the MuJoCo moving-base model with the ``--effect``
effects), designs the controller about θ_ref (on the nominal analytic model, or on the
``--model`` file), closes the loop and scores it; optionally it adds the rejection
sweep and a Monte Carlo over ``diagnose``'s intervals. :func:`write` writes ``trajectory.csv``, ``metrics.json``,
``report.md`` and the figures through :func:`platform_sim.outputs.staged_dir`, so that
a failure leaves nothing half-written.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

import numpy as np

from .. import analytic, effects as effects_mod, mjcf, simulation, stepping
from ..errors import InputError
from ..linearize import check_theta
from ..outputs import staged_dir
from ..params import PAPER
from . import base_model, controllers, design_model, loop, metrics, montecarlo, rejection, sensors
from .disturbances import parse_all

MAX_T_END = 120.0
"""Longest run accepted [s]."""


@dataclass(frozen=True)
class Settings:
    """The command's settings (SI; angles in rad).

    Attributes:
        disturbances: the ``--disturbance`` specs (they add up).
        controller: ``hold``, ``lqr`` or ``pid``.
        theta_ref: reference angle [rad].
        control_rate: [Hz].  force_limit: [N].  sensor: ``ideal`` or ``default``.
        effects: ``--effect`` specs applied to the plant (not to the design model).
        t_end: run length [s].  seed: seed of the sensor noise.
        gains: LQR weights or PID gains overriding the defaults.
        sweep: also measure the disturbance-rejection curve (:mod:`.rejection`).
        model: an MJCF file to design the controller on (``--model``); default the
            nominal analytic model.
        base_imu: a base IMU, and base-rate feedforward in ``lqr`` and ``pid``.
        accelerometer: fuse a platform accelerometer into the ``default`` angle.
        gyro_rate: sampling rate of the ``default`` gyros [Hz] (default the control rate).
        encoder_rate: sampling rate of the ``default`` encoder [Hz] (default the control rate).
        follow: follow mode: the ``default`` angle takes the encoder's θ below 0.05 Hz.
        animate: also write ``animation.gif`` of the mechanism on its moving base.
        monte_carlo: N > 0 also runs N plants drawn from the intervals of ``diagnosis``
            (a ``diagnosis.json``), in one batch (:mod:`.montecarlo`).
    """

    disturbances: tuple[str, ...]
    controller: str = "lqr"
    theta_ref: float = 0.0
    control_rate: float = 1000.0
    force_limit: float = 2.0
    sensor: str = "default"
    effects: tuple[str, ...] = ()
    t_end: float = 2.0
    seed: int = 0
    gains: dict = field(default_factory=dict)
    sweep: bool = False
    monte_carlo: int = 0
    diagnosis: str | None = None
    model: str | None = None
    animate: bool = False
    base_imu: bool = False
    gyro_rate: float | None = None
    accelerometer: bool = False
    encoder_rate: float | None = None
    follow: bool = False


class Result(NamedTuple):
    settings: Settings
    run: loop.LoopRun
    controller: controllers.Controller
    sensor: object
    metrics: dict
    sweep: rejection.Sweep | None = None
    monte_carlo: dict | None = None


def _positive(name: str, value: float, unit: str, upper: float = math.inf) -> float:
    if not (isinstance(value, (int, float)) and math.isfinite(value) and 0 < value <= upper):
        raise InputError(f"{name} must be a positive number of {unit}" + (f" up to {upper:g}" if upper < math.inf else "")
                         + f", got {value!r}")
    return float(value)


def _plant_effects(specs) -> list:
    out = []
    for spec in specs:
        eff = effects_mod.parse_effect(spec)
        if eff.kind.measure_fn is not None:
            raise InputError(f"effect {eff.kind.name} acts on a measurement of theta; the bench's plant takes "
                             "mechanism effects only")
        if stepping.needs_stepping(mjcf.build_model(PAPER, effects=[eff])):
            # The loop steps the plant with mujoco.rollout, which would leave the law out.
            raise InputError(f"effect {eff}: its law is stepped in Python (platform_sim.stepping), which the "
                             "closed-loop bench does not run")
        out.append(eff)
    return out


def run(s: Settings) -> Result:
    """Runs the bench.

    Raises:
        InputError: bad settings (one line): a disturbance, controller, effect, θ_ref,
            rate, force limit or run length.
    """
    _positive("force limit", s.force_limit, "N")
    _positive("t_end", s.t_end, "s", MAX_T_END)
    if not s.disturbances:
        raise InputError("at least one --disturbance is needed")
    if s.sensor not in sensors.SENSORS:
        raise InputError(f"unknown sensor {s.sensor!r} (one of {', '.join(sensors.SENSORS)})")
    if s.monte_carlo and (s.monte_carlo < 0 or s.diagnosis is None):
        raise InputError("--monte-carlo N needs N > 0 and --diagnosis FILE (a diagnosis.json)")
    if s.monte_carlo:
        montecarlo.read_intervals(s.diagnosis)  # a bad file fails before the runs
    theta_ref = check_theta(s.theta_ref)
    motion = parse_all(s.disturbances, s.t_end)
    plant = base_model.build_model(PAPER, effects=_plant_effects(s.effects))
    ctrl = _controller(s, theta_ref)
    loop.steps_per_period(plant, s.control_rate)
    sensor = _sensor(s, s.seed)
    r = _closed_loop(plant, motion, ctrl, s, sensor)
    m = metrics.metrics(r.t, r.psi_dot[0], r.phi[0], r.phi_dot[0], r.force[0], r.saturated[0], theta_ref)
    sweep = rejection.measure_sweep(s.controller, theta_ref, s.control_rate, force_limit=s.force_limit,
                                    gains=s.gains, ss=_design(s, theta_ref), feedforward=s.base_imu) if s.sweep else None
    mc = _monte_carlo(s, motion, theta_ref) if s.monte_carlo else None
    return Result(s, r, ctrl, sensor, m, sweep, mc)


def _closed_loop(models, motion, ctrl, s: Settings, sensor) -> loop.LoopRun:
    """loop.run_mujoco; a plant that diverges under these settings is bad input."""
    try:
        return loop.run_mujoco(models, motion, ctrl, t_end=s.t_end, force_limit=s.force_limit, sensor=sensor)
    except simulation.SimulationError as exc:
        raise InputError(f"{exc} (are the gains or the force limit too large for the model's 0.1 ms step?)") from None


def _sensor(s: Settings, seed: int):
    return sensors.make(s.sensor, seed=seed, rate_hz=s.gyro_rate or s.control_rate, base_imu=s.base_imu,
                        accelerometer=s.accelerometer, encoder_rate_hz=s.encoder_rate or s.control_rate,
                        follow=s.follow)


def _design(s: Settings, theta_ref: float):
    """The linearization to design on: of ``--model``, or None for the nominal model."""
    return design_model.linearize_model(design_model.load(s.model), theta_ref) if s.model else None


def _controller(s: Settings, theta_ref: float) -> controllers.Controller:
    return controllers.make(s.controller, theta_ref, s.control_rate, analytic.Model(), ss=_design(s, theta_ref),
                            feedforward=s.base_imu, **s.gains)


def _monte_carlo(s: Settings, motion, theta_ref: float) -> dict:
    intervals = montecarlo.read_intervals(s.diagnosis)
    plants = montecarlo.draw(intervals, s.monte_carlo, s.seed)
    base = _plant_effects(s.effects)
    models = [base_model.build_model(PAPER, effects=base + effs) for effs in plants]
    ctrl = _controller(s, theta_ref)
    r = _closed_loop(models, motion, ctrl, s, _sensor(s, s.seed + 1))
    per = [metrics.metrics(r.t, r.psi_dot[i], r.phi[i], r.phi_dot[i], r.force[i], r.saturated[i], theta_ref)
           for i in range(len(models))]
    keys = [k for k, v in per[0].items() if isinstance(v, float)]
    return {"n": len(models), "seed": s.seed, "diagnosis": str(s.diagnosis),
            "intervals": [{"name": e["name"], "where": e["where"],
                           "params": {k: {"value": v, "stderr": sd} for k, (v, sd) in e["params"].items()}}
                          for e in intervals],
            "summary": montecarlo.summary(per, keys),
            "plants": [{"effects": [str(e) for e in effs], **{k: m[k] for k in keys}} for effs, m in zip(plants, per)]}


def _jsonable(x):
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    return x


def metrics_json(res: Result) -> dict:
    """The contents of metrics.json (§9 keys first)."""
    c = res.controller
    ctrl = {"name": c.name, "control_rate_hz": c.rate, "force_limit_n": res.settings.force_limit,
            "theta_ref_deg": math.degrees(c.theta_ref), "holding_force_n": c.F_star,
            "delay_periods": 1, "feedforward": c.feedforward, "design_model": res.settings.model or "nominal analytic model", **{k: _jsonable(v) for k, v in c.gains.items()}}
    if "K" in c.gains:
        ctrl["K_state"] = ["phi - phi_ref [rad]", "phi_dot [rad/s]", "integral of phi - phi_ref [rad s]",
                           "previous dF [N]"]
    out = {"controller": ctrl, **res.metrics, "sensor": res.sensor.params(),
           "disturbances": list(res.settings.disturbances), "effects": list(res.settings.effects),
           "t_end_s": res.settings.t_end}
    if res.monte_carlo is not None:
        out["monte_carlo"] = res.monte_carlo
    if res.sweep is not None:
        out["sweep"] = {"pitch_amp_deg": math.degrees(rejection.SWEEP_AMP), "sensor": "ideal",
                        "freqs_hz": res.sweep.freqs_hz.tolist(),
                        "measured": res.sweep.measured.tolist(), "predicted": res.sweep.predicted.tolist()}
    return out


def write(res: Result, out: str | Path) -> list[str]:
    """Writes the run's files into ``out``; returns their names."""
    from . import report

    r = res.run
    with staged_dir(out) as stage:
        cols = np.column_stack([r.t, r.psi[0], r.theta[0], r.phi[0], r.phi_dot[0], r.force[0]])
        np.savetxt(stage / "trajectory.csv", cols, delimiter=",", header="t,psi,theta,phi,phi_dot,force",
                   comments="", fmt="%.12g")
        (stage / "metrics.json").write_text(json.dumps(metrics_json(res), indent=2) + "\n")
        names = report.write_figures(res, stage)
        if res.settings.animate:
            from ..render import save_animation
            from . import animation

            z = parse_all(res.settings.disturbances, res.settings.t_end).state(r.t).z
            save_animation(animation.frames(r.t, r.theta[0], r.psi[0], z), stage / "animation.gif", animation.FPS)
        (stage / "report.md").write_text(report.markdown(res, names))
        return sorted(p.name for p in stage.iterdir())
