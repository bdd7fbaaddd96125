"""The MuJoCo model on a moving base: the base's own degrees of freedom, driven exactly.

The variant is built on :func:`platform_sim.mjcf.load_spec` with ``mujoco.MjSpec``. The
``base`` body gets a vertical slide ``base_z`` (O's displacement z) and then a hinge
``base_pitch`` about O (ψ, about −y like every hinge, so positive ψ is counter-clockwise
like θ). θ stays the relative angle of ``column_pivot``; the joints' damping acts on the
relative rates, as §9 asks.

Why this drive. A mocap base would move the bodies kinematically, but its velocities
and accelerations would not enter the mechanism's dynamics. Instead each base DOF gets a
huge armature M_b (:data:`INERTIA_RATIO` times the mechanism's mass, or its inertia about
O) and an actuator whose force is the computed-torque law

    f = M_b (ctrl − k_p q − k_d q̇) + bias,   ctrl = q̈_ref + k_p q_ref + k_d q̇_ref,

i.e. M_b (q̈_ref + k_p (q_ref − q) + k_d (q̇_ref − q̇)) (a ``general`` actuator: gain M_b,
affine bias −M_b (k_p q + k_d q̇), plus the mechanism's weight on the slide). The
mechanism's reaction on the base then changes q̈ by (reaction)/M_b, about 1e-6 of the
mechanism's own accelerations, and the stiff tracking (:data:`TRACK_HZ`, critically
damped) keeps that error from integrating into a drift. ctrl is held over each physics
step and taken at the step's midpoint, the second-order-accurate sample; an impulse
(a jump of ψ̇ or ż) is realized over two steps so that value and rate join the exact
motion after them. The test
``tests/test_stabilize_moving_base.py`` measures the resulting θ error against the
analytic model of :mod:`.moving_base` (about 1e-6° over 0.5 s).
"""

from __future__ import annotations

import math
from typing import Iterable, NamedTuple

import mujoco
import numpy as np

from .. import mjcf, simulation
from ..params import PAPER, Params
from .disturbances import Disturbance

BASE_JOINTS = ("base_z", "base_pitch")
"""The base's DOFs: O's vertical slide [m] and the pitch hinge about O [rad]."""
BASE_ACTUATORS = {"base_z": "base_z_drive", "base_pitch": "base_pitch_drive"}
INERTIA_RATIO = 1e6
"""Base armature over the mechanism's mass (slide) or inertia about O (hinge)."""
TRACK_HZ = 20.0
"""Natural frequency of the base's (critically damped) tracking of its reference [Hz] at
the mechanism's 0.1 ms step (:data:`TRACK_STEP`)."""
TRACK_STEP = 1e-4
"""At coarser steps the tracking is slower by the ratio of the steps (ω dt stays 0.013):
the feedback acts on the within-step variation of its held reference, and at 0.5 ms and
20 Hz that cost 3.5e-4 of ψ̇'s amplitude and 1.4 % of the 2 Hz goal's attenuation; at
4 Hz, 2e-5 and 2e-4 (docs/stabilize.md §5)."""


def tracking_hz(timestep: float) -> float:
    """The tracking frequency [Hz] at a physics step [s]."""
    return TRACK_HZ * min(1.0, TRACK_STEP / timestep)


def _mechanism_inertia(spec: mujoco.MjSpec) -> tuple[float, float]:
    """(mass [kg], inertia about O's hinge axis at qpos0 [kg m²]) of the mechanism."""
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    dof = int(model.joint("base_pitch").dofadr[0])
    M = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, M)
    return float(model.body("base").subtreemass[0]), float(M[dof, dof])


def load_spec(p: Params = PAPER, *, effects: Iterable = (), scene: bool = False, timestep: float | None = None,
              inertia_ratio: float = INERTIA_RATIO, track_hz: float | None = None) -> mujoco.MjSpec:
    """The moving-base variant of :func:`platform_sim.mjcf.load_spec`.

    Args:
        p: the parameters (gravity and friction included).
        effects: as for :func:`platform_sim.mjcf.load_spec`.
        scene: the scene (floor, light, camera) instead of the bare mechanism.
        timestep: the physics step [s] (None: the MJCF's 0.1 ms). The loop closure's
            time constant is then MuJoCo's floor of two steps (its ``refsafe``).
        inertia_ratio: base armature over the mechanism's mass or inertia about O.
        track_hz: natural frequency of the base's tracking [Hz] (None: :func:`tracking_hz`
            of the step).

    Returns:
        The spec (not compiled) with the joints :data:`BASE_JOINTS`, their drives
        :data:`BASE_ACTUATORS` and the sensors ``psi``, ``psi_dot``, ``base_z``.
    """
    spec = mjcf.load_spec(p, effects=effects, scene=scene, timestep=timestep)
    base = spec.body("base")
    # Joints of one body apply in their order: slide O first, then turn about the moved O.
    base.add_joint(name="base_z", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0, 0, 1], pos=[0, 0, 0])
    base.add_joint(name="base_pitch", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, -1, 0], pos=[0, 0, 0])
    # MuJoCo wants a moving body to have mass; a milligram at O, whose weight the slide's
    # bias carries with the mechanism's. The armature below is the base's real inertia.
    base.mass, base.ipos, base.inertia = 1e-6, [0, 0, 0], [1e-12] * 3
    mass, inertia = _mechanism_inertia(spec)
    wn = 2 * math.pi * (track_hz if track_hz is not None else tracking_hz(spec.option.timestep))
    for joint, ref_inertia, weight in (("base_z", mass, mass * p.g), ("base_pitch", inertia, 0.0)):
        Mb = inertia_ratio * ref_inertia
        spec.joint(joint).armature = Mb
        act = spec.add_actuator(name=BASE_ACTUATORS[joint], target=joint, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        # The slide also carries the mechanism (gain M_b + mass); its weight is a constant bias.
        gain = Mb + (mass if joint == "base_z" else 0.0)
        act.gaintype, act.biastype = mujoco.mjtGain.mjGAIN_FIXED, mujoco.mjtBias.mjBIAS_AFFINE
        act.gainprm = [gain] + [0.0] * 9
        act.biasprm = [weight, -gain * wn**2, -gain * 2 * wn] + [0.0] * 7
    for name, kind, joint in (("psi", mujoco.mjtSensor.mjSENS_JOINTPOS, "base_pitch"),
                              ("psi_dot", mujoco.mjtSensor.mjSENS_JOINTVEL, "base_pitch"),
                              ("base_z", mujoco.mjtSensor.mjSENS_JOINTPOS, "base_z")):
        spec.add_sensor(name=name, type=kind, objtype=mujoco.mjtObj.mjOBJ_JOINT, objname=joint)
    _lighten(spec)
    return spec


UNUSED_SENSORS = ("potential_energy", "kinetic_energy")
"""Sensors of the mechanism's model that the bench does not read."""


def _lighten(spec: mujoco.MjSpec) -> None:
    """Leaves out of each physics step what the bench does not use: the energies (their
    sensors and MuJoCo's energy computation, four times per RK4 step) and the constraint
    islands (one island here: the loop closure; the results are bit for bit the same).
    On a batch of plants the step then costs 0.81 to 0.87 of what it did (docs/stabilize.md §5)."""
    for sensor in [s for s in spec.sensors if s.name in UNUSED_SENSORS]:
        spec.delete(sensor)
    spec.option.enableflags &= ~int(mujoco.mjtEnableBit.mjENBL_ENERGY)
    spec.option.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_ISLAND)


def build_model(p: Params = PAPER, **kwargs) -> mujoco.MjModel:
    """Compiles :func:`load_spec` (same keyword arguments)."""
    return load_spec(p, **kwargs).compile()


def variants(p: Params, effects: Iterable, per_plant: Iterable[Iterable], timestep: float | None = None) -> list:
    """One model per plant: :func:`load_spec` with ``effects`` built once, then each
    plant's own effects applied to a copy of it and compiled (a tenth of the cost of
    building each from the file). The base's armature is the one of ``effects``'s
    mechanism: a plant's own effects change the mechanism's inertia by far less than the
    1e6 the armature exceeds it by."""
    spec = load_spec(p, effects=effects, timestep=timestep)
    out = []
    for effs in per_plant:
        s = spec.copy()
        for e in effs:
            e.modify_spec(s, p)
        out.append(s.compile())
    return out


def _track_rate(model: mujoco.MjModel, joint: str) -> float:
    """The tracking's natural frequency ω [rad/s] of a drive, read back from its bias
    (−gain · 2ω on q̇), so that the ctrl below always matches the model."""
    act = model.actuator(BASE_ACTUATORS[joint])
    return float(-act.biasprm[2] / (2 * act.gainprm[0]))


def _impulse_steps(jump: float, t_imp: float, t_step: float, dt: float) -> list[tuple[float, float, float]]:
    """How the drive realizes a rate jump at t_imp within the step starting at t_step.

    The exact motion adds the ramp jump · (t − t_imp) from t_imp on. Held accelerations
    a1, a2 over this step and the next, with a1 + a2 = jump/dt and the position at the
    end of the second step equal to the ramp's (1.5 a1 + 0.5 a2 = jump · r / dt,
    r = (t_step + 2 dt − t_imp)/dt), join the exact motion in value and rate after two
    steps. Returns, per step, (acceleration, and the realized ramp's value and rate at
    the step's midpoint, minus the exact ramp's there)."""
    r = (t_step + 2 * dt - t_imp) / dt
    a1, a2 = jump / dt * (r - 0.5), jump / dt * (1.5 - r)
    out = []
    for k, (pos0, vel0, a) in enumerate(((0.0, 0.0, a1), (a1 * dt**2 / 2, a1 * dt, a2))):
        mid = t_step + (k + 0.5) * dt
        pos, vel = pos0 + vel0 * dt / 2 + a * dt**2 / 8, vel0 + a * dt / 2
        ramp = max(mid - t_imp, 0.0)
        out.append((a, pos - jump * ramp, vel - (jump if ramp > 0 else 0.0)))
    return out


def base_controls(model: mujoco.MjModel, motion: Disturbance, t0: float, nstep: int,
                  jumped: Iterable[float] = ()) -> np.ndarray:
    """The drives' ctrl for the physics steps starting at t0, t0 + dt, ..., shape (nstep, 2).

    Columns: ``base_z_drive``, ``base_pitch_drive`` (order of :data:`BASE_JOINTS`).
    Each step's ctrl is q̈_ref + k_p q_ref + k_d q̇_ref at the step's midpoint; a rate
    jump is realized over two steps (:func:`_impulse_steps`), except those at the times
    ``jumped`` [s], which the caller applies to the state (:func:`impulse_state`).
    """
    jumped = tuple(jumped)
    dt = model.opt.timestep
    w = np.array([_track_rate(model, "base_z"), _track_rate(model, "base_pitch")])
    mid = t0 + dt * (np.arange(nstep) + 0.5)
    st = motion.state(mid)
    acc = np.stack([st.ddz, st.ddpsi], -1)
    pos = np.stack([st.z, st.psi], -1)
    vel = np.stack([st.dz, st.dpsi], -1)
    for imp in motion.impulses:
        if any(abs(imp.t - tj) < 1e-9 for tj in jumped):
            continue
        first = int(math.floor((imp.t - t0) / dt + 1e-9))
        t_step = t0 + first * dt
        for col, jump in ((0, imp.dz), (1, imp.dpsi)):
            if not jump:
                continue
            for k, (a, dpos, dvel) in enumerate(_impulse_steps(jump, imp.t, t_step, dt)):
                if 0 <= first + k < nstep:
                    acc[first + k, col] += a
                    pos[first + k, col] += dpos
                    vel[first + k, col] += dvel
    return acc + w**2 * pos + 2 * w * vel


def impulse_state(model: mujoco.MjModel, data: mujoco.MjData, state: np.ndarray,
                  dpsi: float) -> tuple[np.ndarray, np.ndarray]:
    """The full state just after the base's pitch rate jumps by ψ̇ += dpsi [rad/s] (a
    footfall), ż unchanged, and the sensordata just before it (what a sample at the
    footfall reads: the jump is not seen before the next one, as in the analytic loop).

    An impact is an impulse: the base's DOFs receive generalized impulses p, the loop
    closure its own (λ), and the velocities jump by Δv = M⁻¹ (B p + Jᵀ λ) with J Δv = 0
    (J the loop closure's rows; M with the base's armature): p is chosen so that the
    base's rates jump by exactly (0, dpsi), and the mechanism takes its share, as the
    analytic model's M Δθ̇ = −N Δψ̇ (:func:`.moving_base.impulse_jump`, to 1e-13).
    Positions do not jump. This is exact where the step-held drive realizes a jump over
    two steps (:func:`base_controls`).
    """
    mujoco.mj_setState(model, data, state, simulation.FULL)
    mujoco.mj_forward(model, data)
    before = data.sensordata.copy()
    nv = model.nv
    rows = data.efc_type[:data.nefc] == mujoco.mjtConstraint.mjCNSTR_EQUALITY
    J = data.efc_J[:data.nefc * nv].reshape(data.nefc, nv)[rows]
    J = J[np.abs(J).sum(axis=1) > 0]  # the planar loop's closure has a row of zeros (across the plane)
    base = [int(model.joint(n).dofadr[0]) for n in BASE_JOINTS]
    E = np.zeros((nv, 2))
    E[base, [0, 1]] = 1.0
    rhs = np.ascontiguousarray(np.hstack([E, J.T]).T)
    sol = np.empty_like(rhs)
    mujoco.mj_solveM(model, data, sol, rhs)  # M⁻¹ by MuJoCo's own factorization of M
    Mi_E, Mi_Jt = sol[:2].T, sol[2:].T
    dv = Mi_E - Mi_Jt @ np.linalg.solve(J @ Mi_Jt, J @ Mi_E)  # velocity jumps per unit impulse on each base DOF
    p = np.linalg.solve(dv[base], np.array([0.0, dpsi]))
    data.qvel[:] = data.qvel + dv @ p
    out = np.empty_like(state)
    mujoco.mj_getState(model, data, out, simulation.FULL)
    return out, before


def actuator_index(model: mujoco.MjModel) -> dict[str, int]:
    """ctrl index of the motor and of the base drives, by name."""
    names = ("motor",) + tuple(BASE_ACTUATORS.values())
    return {n: int(model.actuator(n).id) for n in names}


def initial_state(model: mujoco.MjModel, motion: Disturbance, theta0: float, p: Params = PAPER,
                  force: float = 0.0) -> np.ndarray:
    """Full physics state at t = 0: the loop closed at θ0, at rest relative to the base,
    the base on its prescribed motion (ψ(0), ψ̇(0), z(0), ż(0)), and an actuator lag's
    state at the command ``force`` [N] the motor has been given (it has been holding the
    platform, §9: at rest)."""
    data = simulation.assemble(model, theta0, p)
    st = motion.state(np.array([0.0]))
    for joint, q, v in (("base_z", st.z, st.dz), ("base_pitch", st.psi, st.dpsi)):
        data.joint(joint).qpos = float(q[0])
        data.joint(joint).qvel = float(v[0])
    if model.na:
        data.act[int(model.actuator_actadr[model.actuator("motor").id])] = force
    mujoco.mj_forward(model, data)
    state = np.empty(mujoco.mj_stateSize(model, simulation.FULL))
    mujoco.mj_getState(model, data, state, simulation.FULL)
    return state


class Sensed(NamedTuple):
    """Sensor rows of a rollout by name: t [s], θ, θ̇, ψ, ψ̇ [rad, rad/s], z [m], loop gap [m]."""

    t: np.ndarray
    theta: np.ndarray
    dtheta: np.ndarray
    psi: np.ndarray
    dpsi: np.ndarray
    z: np.ndarray
    loop_gap: np.ndarray


def read(model: mujoco.MjModel, sensordata: np.ndarray, t: np.ndarray, slices: dict | None = None) -> Sensed:
    """The named sensors of rows of ``sensordata`` (shape (..., nsensordata)) at times t
    (``slices``: :func:`sensor_slices` of the model, to reuse in a loop)."""
    sl = slices or simulation.sensor_slices(model)
    one = lambda n: sensordata[..., sl[n]][..., 0]  # noqa: E731
    gap = np.linalg.norm(sensordata[..., sl["loop_gap"]], axis=-1)
    return Sensed(t, one("theta"), one("theta_dot"), one("psi"), one("psi_dot"), one("base_z"), gap)


def simulate_open_loop(model: mujoco.MjModel, motion: Disturbance, theta0: float, force, t_end: float,
                       p: Params = PAPER) -> Sensed:
    """A run from rest relative to the base at θ0, sampled at every physics step
    t = 0, dt, ..., t_end (one ``rollout`` call).

    Args:
        force: motor command [N], a constant or one value per step, shape (nstep,).
    """
    dt = model.opt.timestep
    nstep = int(round(t_end / dt)) + 1
    idx = actuator_index(model)
    ctrl = np.zeros((nstep, model.nu))
    ctrl[:, idx["motor"]] = force
    drives = base_controls(model, motion, 0.0, nstep)
    ctrl[:, idx["base_z_drive"]], ctrl[:, idx["base_pitch_drive"]] = drives[:, 0], drives[:, 1]
    state0 = initial_state(model, motion, theta0, p)
    with simulation.collect_warnings():
        _, sens = mujoco.rollout.rollout(model, mujoco.MjData(model), state0[None], ctrl[None])
    # rollout's sensordata row i belongs to the state before step i, at t = i dt.
    return read(model, sens[0], dt * np.arange(nstep))
