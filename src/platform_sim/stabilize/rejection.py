"""Disturbance rejection: the linear closed-loop prediction and a measured sweep.

About θ_ref, with δφ = φ − φ_ref, the moving-base equation of :mod:`.moving_base`
linearized in the inertial state reads (θ = φ − ψ)

    δφ̈ = −(k/M) δφ − (c/M) φ̇ + (S'/M) δF + w,
    w  = ((k − g Σ m x')/M) ψ + (c/M) ψ̇ + (1 − N/M) ψ̈,

with k, c, S', M of :func:`platform_sim.linearize.linearize` and N, Σ m x' of
:func:`.moving_base.base_terms`. The bench samples this plant, holds δF over each
period, and runs the discrete law with its delay (:func:`.controllers.loop_matrices`).
For a pitch ψ = A e^{iωt}, the sampled state responds in steady state as
ξ_k = X e^{iωkT}:

    (e^{iωT} I − (Φ − Γ K)) X = Wd,   Wd = ∫₀ᵀ e^{A(T−s)} e^{iωs} ds · (0, ŵ),

where ŵ is w's phasor, and the integral is the top-right block of expm([[A, b_w], [0, iω]] T).
With base-rate feedforward (:func:`.controllers.feedforward_gains`), the command gains
the phasor U = −(k_ψ + k_ψ̇ iω + k_ψ̈ iω (1 − e^{−iωT})/T) per unit A (ψ̈ from the last
two ψ̇ samples), and Wd becomes Wd + Γ U. The predicted inertial-rate attenuation is
|X_φ̇| / (A ω): the camera's sampled rate over the base's.
"""

from __future__ import annotations

import math
from typing import NamedTuple, Sequence

import numpy as np

from .. import analytic
from ..errors import CheckFailed
from ..linearize import linearize
from ..params import PAPER
from . import base_model, controllers, loop, moving_base, sensors
from .disturbances import PitchSine


def predicted_attenuation(ctrl: controllers.Controller, freqs_hz, model: analytic.Model = analytic.Model()) -> np.ndarray:
    """The linear closed-loop rate attenuation at each frequency [Hz], shape like freqs_hz:
    the law (its own states included, :func:`.margins.loop`) on the linearized plant."""
    from .margins import loop

    ss = linearize(ctrl.theta_ref, model)
    bt = moving_base.base_terms(ctrl.theta_ref, model)
    M, k, c = ss.M, ss.stiffness, ss.c_eff
    p = model.effective_params
    lp = loop(ctrl, ss)
    Acl = lp.Phi - lp.Gam @ lp.k[None, :]
    n = ss.A.shape[0]
    ip = n + 2  # the law's memory of its command: a feedforward enters it as it enters the actuator
    u_in = lp.Gam[:, 0].copy()
    u_in[ip] = 1.0
    T = 1.0 / ctrl.rate
    out = []
    for f in np.atleast_1d(np.asarray(freqs_hz, dtype=float)):
        w = 2 * math.pi * f
        w_hat = (k - p.g * float(bt.mx)) / M + 1j * w * c / M - w**2 * (1 - float(bt.N) / M)  # per unit A
        aug = np.zeros((n + 1, n + 1), dtype=complex)
        aug[:n, :n], aug[1, n], aug[n, n] = ss.A, w_hat, 1j * w
        Wd = np.zeros(Acl.shape[0], dtype=complex)
        Wd[:n] = controllers.expm_small(aug * T)[:n, n]
        if ctrl.feedforward is not None:
            g = ctrl.feedforward
            U = -(g["psi"] + g["dpsi"] * 1j * w + g["ddpsi"] * 1j * w * (1 - np.exp(-1j * w * T)) / T)
            Wd = Wd + u_in * U
        X = np.linalg.solve(np.exp(1j * w * T) * np.eye(Acl.shape[0]) - Acl, Wd)
        out.append(abs(X[1]) / w)
    return np.asarray(out).reshape(np.shape(freqs_hz))


class Sweep(NamedTuple):
    """A measured sweep: frequencies [Hz], measured and predicted attenuation, and the
    controller of the sweep."""

    freqs_hz: np.ndarray
    measured: np.ndarray
    predicted: np.ndarray
    controller: controllers.Controller


SWEEP_FREQS_HZ = (0.5, 1.0, 2.0, 5.0, 10.0, 20.0, 50.0)
SWEEP_AMP = math.radians(0.1)
"""Pitch amplitude of the sweep [rad]: small, so that the loop stays linear."""


def measure_sweep(name: str, theta_ref: float = 0.0, rate: float = 1000.0, freqs_hz: Sequence[float] = SWEEP_FREQS_HZ,
                  *, amp: float = SWEEP_AMP, periods: int = 4, settle_s: float = 0.3, force_limit: float = 2.0,
                  gains: dict | None = None, ss=None, feedforward: bool = False, timestep: float | None = None,
                  progress=None) -> Sweep:
    """Measures the attenuation at each frequency on the MuJoCo plant (ideal sensor).

    The plant is the nominal one; ``ss`` is the linearization the controller is designed
    on (default the nominal one); ``feedforward`` adds a base IMU (true ψ, ψ̇) and the
    base-rate feedforward. Each run lasts settle_s plus ``periods`` whole periods (at least 0.1 s); the
    attenuation is the camera's sampled rate RMS over the base's over those periods.
    ``timestep`` is the plant's physics step [s] (None: the model's 0.1 ms);
    ``progress(i, n, f)`` is called before the i-th of n frequencies f [Hz].

    Raises:
        CheckFailed: the plant failed at a frequency (the linear loop is unstable there).
    """
    plant = base_model.build_model(PAPER, timestep=timestep)
    measured, preds = [], []
    for i, f in enumerate(freqs_hz):
        if progress:
            progress(i + 1, len(freqs_hz), f)
        ctrl = controllers.make(name, theta_ref, rate, ss=ss, feedforward=feedforward, **(gains or {}))
        window = max(periods / f, 0.1)
        window = math.ceil(window * f) / f  # whole periods
        run = loop.run_mujoco(plant, PitchSine(amp, f), ctrl, t_end=settle_s + window, force_limit=force_limit,
                              sensor=sensors.Ideal(base_imu=feedforward))
        if run.failure[0]:
            raise CheckFailed(f"sweep at {f:g} Hz: {run.failure[0]}")
        late = run.t >= run.t[-1] + 1.0 / rate - window - 1e-9
        measured.append(float(np.sqrt(np.mean(run.phi_dot[0, late] ** 2)) / np.sqrt(np.mean(run.psi_dot[0, late] ** 2))))
        preds.append(float(predicted_attenuation(ctrl, f)))
    return Sweep(np.asarray(freqs_hz, dtype=float), np.asarray(measured), np.asarray(preds), ctrl)


def impact_blur_floor(rate: float, impact: float = math.radians(0.5), theta_ref: float = 0.0,
                      model: analytic.Model = analytic.Model()) -> float:
    """The blur [px] that no controller at this rate removes from a frame whose exposure
    starts at a ``gait`` footfall.

    The footfall jumps ψ̇ by I ω_i (ω_i = 2π 25 Hz), and the camera's rate jumps at once by
    (1 − N/M) I ω_i: a finite force cannot act in zero time. The sample at the footfall
    still shows the state before it. The first sample to see the jump comes one period T
    later, and its command acts one period after that. Until then the camera turns
    freely, decelerated only by the impact's own ringing, ψ̈(0+) = −2 I ω_i / τ. It
    sweeps at least (1 − N/M) (I ω_i 2T + ½ ψ̈(0+) (2T)²).
    """
    from .disturbances import IMPACT_FREQ, IMPACT_TAU
    from .metrics import FOCAL_PX

    M = float(analytic.terms(theta_ref, model).M)
    share = 1 - float(moving_base.base_terms(theta_ref, model).N) / M
    wi = 2 * math.pi * IMPACT_FREQ
    L = 2.0 / rate
    return FOCAL_PX * math.tan(share * (impact * wi * L + 0.5 * (-2 * impact * wi / IMPACT_TAU) * L**2))
