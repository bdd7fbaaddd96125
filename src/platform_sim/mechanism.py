"""One interface for every mechanism the simulator models: the planar platform of the paper
and the three-legged spatial one (docs/conventions.md §10).

A :class:`Mechanism` bundles what the commands, the diagnosis and the stabilization bench
need of a mechanism: its parameters, the MJCF builder, the MuJoCo runner, the analytic
model, the standard experiments, the columns of its run files and its cross-validation.
Each field delegates to the mechanism's own modules (:mod:`platform_sim.mjcf`,
:mod:`platform_sim.experiments`, ... for the planar one; :mod:`platform_sim.spatial` for
the spatial one), so there is one implementation of each. ``--model`` options read
:data:`MECHANISMS`.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any, Callable, Sequence

from .errors import InputError


@dataclass(frozen=True)
class Mechanism:
    """What a mechanism provides.

    Attributes:
        name: the ``--model`` value.
        summary: one line for help texts.
        params: the default parameters (a frozen dataclass in SI).
        load_spec: ``load_spec(params, *, scene=False, timestep=None) -> MjSpec``.
        build_model: ``build_model(params, *, scene=False) -> MjModel``.
        standard_experiments: ``() -> list`` of the standard experiments.
        run_mujoco: ``run_mujoco(experiment, params) -> trace`` on the MuJoCo model.
        run_analytic: ``run_analytic(experiment, t, params) -> trace`` on the analytic
            model, reported at the times t [s] (a MuJoCo run's grid).
        analytic_model: ``analytic_model(params) ->`` the analytic model object.
        columns: the columns of a run's CSV file.
        validate: ``validate(params) -> report`` (its ``passed``, ``metrics()``).
        write_validation: ``write_validation(report, out) -> (passed, summary lines)``:
            the report's files in the folder ``out``.
    """

    name: str
    summary: str
    params: Any
    load_spec: Callable
    build_model: Callable
    standard_experiments: Callable[[], list]
    run_mujoco: Callable
    run_analytic: Callable
    analytic_model: Callable
    columns: tuple[str, ...]
    validate: Callable
    write_validation: Callable[[Any, "str | os.PathLike"], tuple[bool, list[str]]]

    def validate_into(self, out: str | os.PathLike, params: Any = None) -> tuple[bool, list[str]]:
        """Runs the cross-validation and writes it into ``out``; (passed, lines to print)."""
        return self.write_validation(self.validate(self.params if params is None else params), out)


def _planar() -> Mechanism:
    from . import analytic, experiments, mjcf, validation, validation_report
    from .params import PAPER

    def write(report, out):
        pictures, why_not = validation_report.write(report, out)
        lines = validation_report.summary_table(report)
        return report.passed, lines + ["", validation_report.verdict(report, out, pictures, why_not)]

    return Mechanism(
        name="planar", summary="the planar platform of the paper (one leg, θ)", params=PAPER,
        load_spec=mjcf.load_spec, build_model=mjcf.build_model,
        standard_experiments=experiments.standard_experiments,
        run_mujoco=lambda exp, p=PAPER: experiments.run_mujoco(exp, p),
        run_analytic=lambda exp, t=None, p=PAPER: experiments.run_analytic(exp, t, p),
        analytic_model=lambda p=PAPER: analytic.Model(p),
        columns=("t", "theta", "force"), validate=validation.run, write_validation=write,
    )


def _spatial() -> Mechanism:
    from .spatial import analytic, experiments, mjcf, report, validation
    from .spatial.params import SPATIAL

    return Mechanism(
        name="spatial", summary="three planar legs around the column (roll, pitch, yaw; docs/conventions.md §10)",
        params=SPATIAL, load_spec=mjcf.load_spec, build_model=mjcf.build_model,
        standard_experiments=experiments.standard_experiments,
        run_mujoco=lambda exp, p=SPATIAL: experiments.run_mujoco(exp, p),
        run_analytic=lambda exp, t=None, p=SPATIAL: experiments.run_analytic(exp, t, p),
        analytic_model=lambda p=SPATIAL: analytic.Model(p),
        columns=experiments.COLUMNS, validate=validation.run, write_validation=report.write_validation,
    )


MECHANISMS: dict[str, Mechanism] = {"planar": _planar(), "spatial": _spatial()}
"""The registry the commands' ``--model`` reads."""
NAMES: Sequence[str] = tuple(MECHANISMS)


def get(name: str) -> Mechanism:
    """The mechanism called ``name``.

    Raises:
        InputError: no mechanism has that name.
    """
    if name not in MECHANISMS:
        raise InputError(f"unknown mechanism {name!r} (one of {', '.join(NAMES)})")
    return MECHANISMS[name]
