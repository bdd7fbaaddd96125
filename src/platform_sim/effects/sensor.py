"""``sensor_bias`` (§7), ``sensor_scale`` and ``sensor_delay`` (§7b): the measurement only.

None changes either model; :func:`platform_sim.effects.measure` applies them to the true θ,
``sensor_bias`` after the others, whatever the order given: measured θ = factor ·
θ(t − delay) + offset (§7b). ``sensor_delay`` reads θ(t₀) before t₀ + delay and
interpolates linearly between the given samples (exact for a delay that is a whole number
of sample intervals). Cross-validated on the measurement: MuJoCo's and the analytic
model's θ read through the effect.
"""

from __future__ import annotations

import numpy as np

from .declare import SMOOTH, Crossval
from .registry import EffectKind, ParamInfo


def no_spec(spec, params, where, v) -> None:
    return None


def no_analytic(model, where, v):
    return model


def _bias_measure(theta, where, v, t=None):
    return theta + v["offset"]


def _scale_measure(theta, where, v, t=None):
    return v["factor"] * theta


def _delay_measure(theta, where, v, t=None):
    if v["delay"] == 0:
        return theta
    if t is None:
        raise ValueError("sensor_delay needs the sample times (effects.measure(..., t=...))")
    t = np.asarray(t, dtype=float)
    if t.shape != np.shape(theta)[-1:]:
        raise ValueError(f"sensor_delay: {t.shape[0]} sample times for {np.shape(theta)[-1]} samples")
    # np.interp holds the first sample before t[0] + delay: θ(t0) until the delay has passed.
    shifted = t - v["delay"]
    return np.apply_along_axis(lambda x: np.interp(shifted, t, x), -1, theta)


BIAS = EffectKind(
    name="sensor_bias",
    doc="measured theta = true theta + offset",
    section="7",
    # Plausible: ±0.1 rad (5.7°), an encoder zeroed by eye.
    params=(ParamInfo("offset", "rad", -0.2, 0.2, 0.005, doc="angle offset", plausible=(-0.1, 0.1)),),
    joints=(),
    spec_fn=no_spec,
    analytic_fn=no_analytic,
    measure_fn=_bias_measure,
    measure_last=True,
    signature=None,  # it acts on the measurement, not as a force
    crossval=Crossval({None: {"offset": 0.005}}, SMOOTH),
)

SCALE = EffectKind(
    name="sensor_scale",
    doc="measured theta = factor * true theta",
    section="7b",
    # Plausible: ±20 %, a mis-set gear ratio or potentiometer gain.
    params=(ParamInfo("factor", "-", 0.5, 1.5, 0.02, neutral=1.0, doc="angle scale factor",
                      plausible=(0.8, 1.2)),),
    joints=(),
    spec_fn=no_spec,
    analytic_fn=no_analytic,
    measure_fn=_scale_measure,
    signature=None,  # it acts on the measurement, not as a force
    crossval=Crossval({None: {"factor": 1.02}}, SMOOTH),
)

DELAY = EffectKind(
    name="sensor_delay",
    doc="measured theta(t) = true theta(t - delay); theta(0) before t = delay",
    section="7b",
    # Plausible: up to 20 ms, 20 samples at 1 kHz (a filter or a bus).
    params=(ParamInfo("delay", "s", 0.0, 0.1, 0.002, doc="measurement delay", plausible=(0.0, 0.02)),),
    joints=(),
    spec_fn=no_spec,
    analytic_fn=no_analytic,
    measure_fn=_delay_measure,
    delay=lambda v: v["delay"],
    signature=None,  # it acts on the measurement, not as a force
    crossval=Crossval({None: {"delay": 0.002}}, SMOOTH),
)
