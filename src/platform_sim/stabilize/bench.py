"""One bench run, from its settings to its files (``platform-sim stabilize``).

:func:`run` checks the settings and bounds the work before any of it starts, builds the
plant (the MuJoCo moving-base model with the ``--effect`` effects), designs the
controller about θ_ref (on the nominal analytic model, or on the ``--model`` file with
its dry friction left out and compensated), computes the design's stability margins,
closes the loop and scores it; optionally it adds the rejection sweep and a Monte Carlo
over ``diagnose``'s intervals. A plant that leaves the mechanism's range, or that MuJoCo
cannot run, is a failed check: the result says why (``Result.failure``). :func:`write`
writes ``trajectory.csv``, ``metrics.json``, ``report.md`` and the figures through
:func:`platform_sim.outputs.staged_dir`, so that a failure leaves nothing half-written,
and removes an earlier run's files that this one did not write.
"""

from __future__ import annotations

import fnmatch
import functools
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, NamedTuple

import numpy as np

from .. import analytic, effects as effects_mod, mjcf, stepping
from ..errors import InputError
from ..linearize import check_theta, linearize
from ..outputs import staged_dir
from ..params import PAPER
from . import base_model, controllers, design_model, loop, margins, metrics, montecarlo, rejection, sensors
from .disturbances import parse_all

MAX_T_END = 120.0
"""Longest run accepted [s]."""
MAX_STEPS = 1_000_000
"""Most physics steps one run may take (t_end · control rate · steps per period): about
a minute of work on one core, 120 s at 2 kHz."""
MAX_PLANTS = montecarlo.MAX_PLANTS
MAX_PLANT_STEPS = 100_000_000
"""Most plant-steps a Monte Carlo may take (plants · steps): 10,000 plants of a 5 s run
at 1 kHz, about 10 minutes on two cores."""
MAX_FORCE_LIMIT = 1000.0
"""Largest force limit accepted [N] (the rig's motor gives 2 N)."""
MAX_SEED = 2**63 - 1
OUR_FILES = ("trajectory.csv", "metrics.json", "report.md", "angles.png", "force.png", "blur.png", "bode.png",
             "rejection.png", "montecarlo.png", "animation.gif")
"""The files a run may write; an earlier run's that this one does not write are removed."""

Progress = Callable[[str], None]
"""Receives one line of progress (``platform-sim stabilize`` prints it on stderr)."""


@dataclass(frozen=True)
class Settings:
    """The command's settings (SI; angles in rad).

    Attributes:
        disturbances: the ``--disturbance`` specs (they add up).
        controller: ``hold``, ``lqr`` or ``pid``.
        theta_ref: reference angle [rad].
        control_rate: [Hz].  force_limit: [N].  sensor: ``ideal`` or ``default``.
        effects: ``--effect`` specs applied to the plant (not to the design model).
        t_end: run length [s].  seed: seed of the sensor noise (≥ 0).
        gains: LQR weights or PID gains overriding the defaults.
        sweep: also measure the disturbance-rejection curve (:mod:`.rejection`).
        model: an MJCF file to design the controller on (``--model``); default the
            nominal analytic model.
        friction_compensation: with ``model``, compensate the dry friction the linear
            design leaves out (:mod:`.design_model`) by a feedforward.
        base_imu: a base IMU, and base-rate feedforward in ``lqr`` and ``pid``.
        accelerometer: fuse a platform accelerometer into the ``default`` angle.
        gyro_rate: sampling rate of the ``default`` gyros [Hz] (None: the control rate).
        encoder_rate: sampling rate of the ``default`` encoder [Hz] (None: the control rate).
        follow: follow mode: the ``default`` angle takes the encoder's θ below 0.05 Hz.
        physics_step: the physics step [s] (None: :func:`.loop.physics_step`'s choice).
        animate: also write ``animation.gif`` of the mechanism on its moving base.
        monte_carlo: N > 0 also runs N plants drawn from the intervals of ``diagnosis``
            (a ``diagnosis.json``), in batches (:mod:`.montecarlo`); None: none.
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
    monte_carlo: int | None = None
    diagnosis: str | None = None
    model: str | None = None
    friction_compensation: bool = True
    animate: bool = False
    base_imu: bool = False
    gyro_rate: float | None = None
    accelerometer: bool = False
    encoder_rate: float | None = None
    follow: bool = False
    physics_step: float | None = None


class Design(NamedTuple):
    """What the controller was designed on: the linearization (None: the nominal analytic
    model's), the file with the dry friction it left out (None: the nominal model), the
    friction feedforward, and the feedback law's loop and margins on it (None: ``hold``)."""

    ss: object
    model: design_model.DesignModel | None
    friction: dict | None
    loop: margins.Loop | None = None
    margins: margins.Margins | None = None


class Result(NamedTuple):
    settings: Settings
    run: loop.LoopRun
    controller: controllers.Controller
    sensor: object
    metrics: dict
    design: Design
    physics_step: float
    sweep: rejection.Sweep | None = None
    monte_carlo: dict | None = None

    @property
    def failure(self) -> str | None:
        """Why the plant failed (it left the mechanism's range, or MuJoCo could not run it), or None."""
        return self.run.failure[0]


def _positive(name: str, value, unit: str, upper: float = math.inf) -> float:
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


def check(s: Settings) -> tuple[float, float, int]:
    """Checks the settings and bounds the work, before any of it starts.

    Returns:
        (θ_ref [rad], the physics step [s], the physics steps of one plant's run).

    Raises:
        InputError: one line naming the setting that is wrong, or the work it would take.
    """
    _positive("force limit", s.force_limit, "N", MAX_FORCE_LIMIT)
    _positive("t_end", s.t_end, "s", MAX_T_END)
    rate = _positive("control rate", s.control_rate, "Hz")
    if not s.disturbances:
        raise InputError("at least one --disturbance is needed")
    if s.sensor not in sensors.SENSORS:
        raise InputError(f"unknown sensor {s.sensor!r} (one of {', '.join(sensors.SENSORS)})")
    if not (isinstance(s.seed, int) and 0 <= s.seed <= MAX_SEED):
        raise InputError(f"--seed must be a whole number from 0 to 2**63 - 1, got {s.seed!r}")
    for name, value in (("--gyro-rate", s.gyro_rate), ("--encoder-rate", s.encoder_rate)):
        if value is not None:
            _positive(name, value, "Hz", rate)
    if s.monte_carlo is not None and s.diagnosis is None:
        raise InputError("--monte-carlo N needs --diagnosis FILE (a diagnosis.json)")
    if s.diagnosis is not None and s.monte_carlo is None:
        raise InputError("--diagnosis is read by --monte-carlo N only; give both")
    if s.monte_carlo is not None and not (isinstance(s.monte_carlo, int) and 1 <= s.monte_carlo <= MAX_PLANTS):
        raise InputError(f"--monte-carlo N needs a whole number of plants from 1 to {MAX_PLANTS}, got {s.monte_carlo!r}")
    nper = loop.periods(s.t_end, rate)
    dt = loop.physics_step(rate, s.physics_step, loop.jumps(parse_all(s.disturbances, s.t_end), rate, nper / rate)[1])
    steps = nper * round(1.0 / (rate * dt))
    if steps > MAX_STEPS:
        raise InputError(f"the run would take {steps:.3g} physics steps (t_end {s.t_end:g} s at {rate:g} Hz, "
                         f"{dt * 1e3:.3g} ms steps), more than the {MAX_STEPS:.0e} a run may take; shorten --t-end or "
                         "lower --control-rate")
    if s.monte_carlo is not None and s.monte_carlo * steps > MAX_PLANT_STEPS:
        raise InputError(f"the Monte Carlo would take {s.monte_carlo * steps:.3g} plant-steps ({s.monte_carlo} plants "
                         f"of {steps} steps), more than the {MAX_PLANT_STEPS:.0e} it may take; fewer plants or a "
                         "shorter run")
    return check_theta(s.theta_ref), dt, steps


def run(s: Settings, progress: Progress | None = None) -> Result:
    """Runs the bench.

    Args:
        s: the settings.
        progress: receives a line at each stage that takes more than a few seconds.

    Raises:
        InputError: bad settings (one line): a disturbance, controller, effect, θ_ref,
            rate, force limit, run length or the work they ask for.
    """
    say = progress or (lambda line: None)
    theta_ref, dt, steps = check(s)
    intervals = montecarlo.read_intervals(s.diagnosis) if s.monte_carlo else None  # a bad file fails first
    motion = parse_all(s.disturbances, s.t_end)
    effects = _plant_effects(s.effects)
    plant = base_model.build_model(PAPER, effects=effects, timestep=dt)
    sensor = _sensor(s, s.seed)
    design = _design(s, theta_ref, sensor)
    ctrl = _controller(s, theta_ref, design)
    if ctrl.name != "hold":
        lp = margins.loop(ctrl, design.ss if design.ss is not None else linearize(theta_ref), _gyro_bandwidth(sensor))
        design = design._replace(loop=lp, margins=margins.margins(lp))
    r = loop.run_mujoco(plant, motion, ctrl, t_end=s.t_end, force_limit=s.force_limit, sensor=sensor,
                        progress=_fraction(say, "closed loop"))
    m = metrics.metrics(r.t, r.psi_dot[0], r.phi[0], r.phi_dot[0], r.force[0], r.saturated[0], theta_ref,
                        motion.period)
    sweep = None
    if s.sweep:
        sweep = rejection.measure_sweep(s.controller, theta_ref, s.control_rate, force_limit=s.force_limit,
                                        gains=s.gains, ss=design.ss, feedforward=s.base_imu, timestep=dt,
                                        progress=lambda i, n, f: say(f"sweep: {f:g} Hz ({i} of {n})"))
    mc = None
    if s.monte_carlo:
        mc = montecarlo.run(intervals, s.monte_carlo, base_effects=effects, motion=motion,
                            controller=_controller(s, theta_ref, design),
                            make_sensor=functools.partial(_sensor, s), seed=s.seed, t_end=s.t_end,
                            force_limit=s.force_limit, timestep=dt, theta_ref=theta_ref,
                            gyro_bandwidth_hz=_gyro_bandwidth(sensor), progress=say)
        mc["diagnosis"] = str(s.diagnosis)
    return Result(s, r, ctrl, sensor, m, design, dt, sweep, mc)


def _fraction(say: Progress, what: str) -> loop.Progress:
    return lambda x: say(f"{what}: {100 * x:.0f} %")


def _sensor(s: Settings, seed: int):
    return sensors.make(s.sensor, seed=seed, rate_hz=s.gyro_rate or s.control_rate, base_imu=s.base_imu,
                        accelerometer=s.accelerometer, encoder_rate_hz=s.encoder_rate or s.control_rate,
                        follow=s.follow)


def _gyro_bandwidth(sensor) -> float | None:
    """The gyro's bandwidth [Hz] in the margins' loop (None: the ideal sensor's true rate)."""
    return sensor.platform.bandwidth_hz if isinstance(sensor, sensors.Imu) else None


def _design(s: Settings, theta_ref: float, sensor) -> Design:
    """The linearization to design on, the dry friction it left out and its feedforward,
    and the margins of the feedback law on it (computed after the gains, see run)."""
    dm = design_model.load(s.model, theta_ref) if s.model else None
    ss = design_model.linearize_model(dm.model, theta_ref) if dm else None
    friction = None
    forces = [lo.force for lo in (dm.left_out if dm else ()) if lo.force]
    if forces and s.friction_compensation and s.controller != "hold":
        friction = {"force": float(sum(forces)), "source": "base_imu" if s.base_imu else "encoder"}
    return Design(ss, dm, friction)


def _controller(s: Settings, theta_ref: float, design: Design) -> controllers.Controller:
    model = analytic.Model()
    if s.base_imu and design.model is not None and s.controller != "hold":
        model = design_model.analytic_model(design.model, theta_ref)  # the feedforward's gains
    return controllers.make(s.controller, theta_ref, s.control_rate, model, ss=design.ss,
                            feedforward=s.base_imu, friction=design.friction, **s.gains)


def _jsonable(x):
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def metrics_json(res: Result) -> dict:
    """The contents of metrics.json (§9 keys first)."""
    c, s = res.controller, res.settings
    ctrl = {"name": c.name, "control_rate_hz": c.rate, "force_limit_n": s.force_limit,
            "theta_ref_deg": math.degrees(c.theta_ref), "holding_force_n": c.F_star,
            "delay_periods": 1, "feedforward": c.feedforward, "design_model": s.model or "nominal analytic model",
            **{k: _jsonable(v) for k, v in c.gains.items()}}
    if "K" in c.gains:
        ctrl["K_state"] = ["phi - phi_ref [rad]", "phi_dot [rad/s]",
                           *(["the actuator lag's state (the law's estimate) - F* [N]"] if c.lag else []),
                           "integral of phi - phi_ref [rad s]", "previous dF [N]"]
    d = res.design
    design = {"model": s.model or "nominal analytic model",
              "left_out": [lo._asdict() for lo in (d.model.left_out if d.model else ())],
              "model_effects": list(d.model.effects) if d.model else [],
              "friction_feedforward": d.friction,
              "margins": d.margins.to_json() if d.margins else None,
              "margins_loop": "broken at the motor command; discrete, with the one-period delay"
                              + (" and the gyro's filter" if isinstance(res.sensor, sensors.Imu) else "")}
    out = {"controller": ctrl, **res.metrics, "pass": res.failure is None, "failure": res.failure,
           "design": design, "sensor": res.sensor.params(), "disturbances": list(s.disturbances),
           "effects": list(s.effects), "t_end_s": s.t_end, "periods": int(res.run.t.size),
           "physics_step_s": res.physics_step,
           "steady_window": {"from_s": res.metrics.get("steady", {}).get("from_s"),
                             "to_s": res.metrics.get("steady", {}).get("to_s"),
                             "base_period_s": parse_all(s.disturbances, s.t_end).period,
                             "why": "after the start transient, over whole periods of the base motion; the goal "
                                    "figures are these (docs/stabilize.md §4)"}}
    if res.monte_carlo is not None:
        out["monte_carlo"] = res.monte_carlo
    if res.sweep is not None:
        out["sweep"] = {"pitch_amp_deg": math.degrees(rejection.SWEEP_AMP), "sensor": "ideal",
                        "freqs_hz": res.sweep.freqs_hz.tolist(),
                        "measured": res.sweep.measured.tolist(), "predicted": res.sweep.predicted.tolist()}
    return _finite(out)


def _finite(x):
    """JSON has no inf/NaN: they become null."""
    if isinstance(x, dict):
        return {k: _finite(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_finite(v) for v in x]
    return _jsonable(x)


def write(res: Result, out: str | Path, progress: Progress | None = None) -> list[str]:
    """Writes the run's files into ``out``; returns their names."""
    from . import report

    say = progress or (lambda line: None)
    r = res.run
    n = r.valid()
    out = Path(out)
    with staged_dir(out) as stage:
        cols = np.column_stack([r.t, r.psi[0], r.theta[0], r.phi[0], r.phi_dot[0], r.force[0]])[:n]
        np.savetxt(stage / "trajectory.csv", cols, delimiter=",", header="t,psi,theta,phi,phi_dot,force",
                   comments="", fmt="%.12g")
        (stage / "metrics.json").write_text(json.dumps(metrics_json(res), indent=2) + "\n")
        names = report.write_figures(res, stage)
        if res.settings.animate and n > 1:
            from ..render import save_animation
            from . import animation

            say("animation: drawing the frames")
            z = parse_all(res.settings.disturbances, res.settings.t_end).state(r.t[:n]).z
            save_animation(animation.frames(r.t[:n], r.theta[0, :n], r.psi[0, :n], z), stage / "animation.gif",
                           animation.FPS)
        (stage / "report.md").write_text(report.markdown(res, names))
        written = sorted(p.name for p in stage.iterdir())
    if out.is_dir():
        for p in out.iterdir():
            if p.is_file() and p.name not in written and any(fnmatch.fnmatchcase(p.name, pat) for pat in OUR_FILES):
                p.unlink(missing_ok=True)
    return written
