"""Experiment design: the standard experiment that tells two fitted models apart."""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from .. import effects as fx
from .. import experiments as ex
from .. import mjcf, simulation
from ..errors import InputError
from ..kinematics import LoopClosureError
from ..params import PAPER, Params
from .candidates import dynamic
from .rollouts import measured

TELL_APART_T_MAX = 0.5
"""Longest standard experiment run when comparing two fitted models [s]."""


def tell_apart(effects_a: Sequence[fx.Effect], effects_b: Sequence[fx.Effect], base: Params = PAPER) -> dict | None:
    """The standard experiment (docs/conventions.md §5) on which two fitted models differ most.

    Both run from rest until |θ| = 25° (at most ``TELL_APART_T_MAX``) on the full-accuracy
    MuJoCo model; their measured θ is compared over the common samples.

    Returns:
        {"experiment", "rms_diff_deg", "max_diff_deg"} of the largest RMS difference, or
        None if no standard experiment runs on both.
    """
    best = None
    for exp in ex.standard_experiments():
        p = exp.params(base)
        pays = ex.payload_effects(exp.payloads)
        runs = []
        for effs in (effects_a, effects_b):
            try:
                model = mjcf.build_model(p, effects=[*pays, *dynamic(effs)])
                with simulation.collect_warnings():
                    run = simulation.simulate(model, exp.theta0, exp.force, p=p, t_max=TELL_APART_T_MAX)
                runs.append(measured(run.theta, run, effs))
            except (simulation.SimulationError, LoopClosureError, InputError):
                runs = []
                break
        if len(runs) < 2:
            continue
        n = min(len(runs[0]), len(runs[1]))
        d = runs[0][:n] - runs[1][:n]
        rms = math.degrees(float(np.sqrt(np.mean(d**2))))
        if best is None or rms > best["rms_diff_deg"]:
            best = {"experiment": exp.name, "rms_diff_deg": rms, "max_diff_deg": math.degrees(float(np.max(np.abs(d))))}
    return best
