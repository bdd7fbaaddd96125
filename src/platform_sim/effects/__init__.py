"""The effect catalogue of docs/conventions.md §7, §7b and §7c, as a registry.

An effect is a small frozen object: its kind (name, allowed joints, parameters with units
and bounds, and everything the rest of the package needs of it) and its values. It changes
the MuJoCo model through ``MjSpec`` (:meth:`Effect.modify_spec`), the analytic model
(:meth:`Effect.modify_analytic`) and, for sensor effects, the measurement
(:func:`measure`). The same object drives both models, so each effect can be checked in
one model against the other.

Each family of effects is one module of this package, which defines its kinds
(:class:`EffectKind`) and how each enters both models, and declares what ``diagnose`` and
the cross-validation need of it (:mod:`.declare`); this module registers them, in the
order of the conventions. Adding an effect is adding its module and its line in
:data:`CATALOGUE` (docs/effects.md, "Adding an effect"; ``tests/test_registry.py`` says
what a new kind lacks).

- :mod:`.friction`: ``coulomb_friction``, ``viscous_friction``.
- :mod:`.payload`: ``payload``.
- :mod:`.actuator`: ``actuator_gain``, ``actuator_offset``, ``actuator_lag``.
- :mod:`.sensor`: ``sensor_bias``, ``sensor_scale``, ``sensor_delay``.
- :mod:`.base`: ``base_tilt``.
- :mod:`.end_stop`: ``end_stop``.
- :mod:`.stribeck`: ``stribeck_friction``.
- :mod:`.spring`: ``joint_stiffness``.
- :mod:`.load_friction`: ``load_friction``.
"""

from __future__ import annotations

from . import actuator, base, end_stop, friction, load_friction, payload, sensor, spring, stribeck
from .end_stop import END_STOP_SOLIMP, END_STOP_TIMECONST  # noqa: F401
from .friction import FRICTION_IMPEDANCE  # noqa: F401
from .joints import JOINTS  # noqa: F401
from .payload import PAYLOAD_INERTIA  # noqa: F401
from .registry import (  # noqa: F401
    REGISTRY,
    Effect,
    EffectKind,
    ParamInfo,
    candidates,
    make_effect,
    measure,
    on_analytic,
    param_infos,
    parse_effect,
    register,
    sensor_affine,
)

CATALOGUE = (
    friction.COULOMB, friction.VISCOUS, payload.PAYLOAD, actuator.GAIN, actuator.OFFSET, actuator.LAG, sensor.BIAS,
    base.TILT, end_stop.STOP,  # §7
    stribeck.STRIBECK, spring.SPRING, sensor.SCALE, sensor.DELAY,  # §7b
    load_friction.LOAD,  # §7c
)
"""Every kind, in the order of docs/conventions.md (the order of the registry, of
``platform-sim effects`` and of diagnose's catalogue)."""

for _kind in CATALOGUE:
    register(_kind)
