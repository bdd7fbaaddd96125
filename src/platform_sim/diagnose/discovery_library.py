"""The candidate functions of the discovered term: a small library of generalized forces
about the column pivot, each with its name, units and where it acts, and the named effect
(docs/conventions.md §7, §7b) whose generalized force each discovered term is compared with.

Every library function is the generalized force about θ per unit coefficient [N m per
the coefficient's unit], evaluated on :class:`Vars` (arrays along a run, or floats during
a simulation). Terms that act along the shaft (``acts_on = "shaft_slide"``) are a force
f along the slide, whose generalized force is S'(θ) f (virtual work); their coefficients
are in units of a force [N per ...].

The first three terms, c0 + c1 θ + c2 θ̇ at the column pivot, are what MuJoCo can carry
exactly (an affine bias on the joint, :attr:`Term.affine`); every other term is written
out in platform_updated.xml as text only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, NamedTuple, Sequence

import numpy as np

from .. import effects as fx
from .. import kinematics
from ..effects import declare
from ..params import Params

SIGN_SPEED = 0.05
"""v₀ of the dry-friction term tanh(θ̇/v₀) [rad/s]. The smoothed θ̇ is uncertain by a few
mrad/s on the paper's runs, so an exact sign would flip on noise near a reversal; 0.05
rad/s (3 °/s) is far below the runs' typical 1-5 rad/s, so the term is a sign elsewhere."""
PITCHES = tuple(np.geomspace(0.5e-3, 40e-3, 90))
"""Pitches p of the cogging pair S'·sin(2π S/p), S'·cos(2π S/p) scanned [m] (0.5-40 mm;
the stroke over ±25° is about 25 mm): the pitch is fitted, the pair is then one term."""


class Vars(NamedTuple):
    """What the library functions are functions of (arrays of one shape, or floats).

    Attributes:
        theta: θ [rad].  dtheta: θ̇ [rad/s].
        S: shaft length [m].  dSdth: S'(θ) [m/rad].  S0: S(0) [m].
        F: the commanded motor force [N].
    """

    theta: np.ndarray
    dtheta: np.ndarray
    S: np.ndarray
    dSdth: np.ndarray
    S0: float
    F: np.ndarray


def evaluate_vars(theta, dtheta, force, p: Params) -> Vars:
    """The :class:`Vars` at θ [rad], θ̇ [rad/s] and F [N] (loop closure from kinematics)."""
    kin = kinematics.evaluate(theta, p)
    return Vars(np.asarray(theta, dtype=float), np.asarray(dtheta, dtype=float), kin.S, kin.dS,
                kinematics.rest_length(p), np.asarray(force, dtype=float))


@dataclass(frozen=True)
class Term:
    """One candidate function.

    Attributes:
        name: its key in the coefficients (with the coefficient's unit).
        expression: how it reads in a formula (c times this).
        unit: the coefficient's unit.
        acts_on: the joint it acts at.
        fn: :class:`Vars` → generalized force about θ per unit coefficient.
        affine: which of MuJoCo's affine bias (c0, c1, c2) it is, or None.
        pitch: the pitch of a cogging term [m], else None.
    """

    name: str
    expression: str
    unit: str
    acts_on: str
    fn: Callable[[Vars], np.ndarray]
    affine: int | None = None
    pitch: float | None = None


def _tanh(v: Vars):
    return np.tanh(v.dtheta / SIGN_SPEED)


BASE_TERMS: tuple[Term, ...] = (
    Term("1 [N m]", "1", "N m", "column_pivot", lambda v: np.ones_like(v.theta), affine=0),
    Term("theta [N m/rad]", "θ", "N m/rad", "column_pivot", lambda v: v.theta, affine=1),
    Term("theta_dot [N m s/rad]", "θ̇", "N m s/rad", "column_pivot", lambda v: v.dtheta, affine=2),
    Term(f"tanh(theta_dot/{SIGN_SPEED:g}) [N m]", f"tanh(θ̇/{SIGN_SPEED:g} rad/s)", "N m", "column_pivot", _tanh),
    Term("theta_dot*|theta_dot| [N m s^2/rad^2]", "θ̇|θ̇|", "N m s²/rad²", "column_pivot",
         lambda v: v.dtheta * np.abs(v.dtheta)),
    Term("cos(theta) [N m]", "cos θ", "N m", "column_pivot", lambda v: np.cos(v.theta)),
    Term("S-S0 [N/m]", "(S − S0)", "N/m", "shaft_slide", lambda v: v.dSdth * (v.S - v.S0)),
    Term("F [-]", "F", "-", "shaft_slide", lambda v: v.dSdth * v.F),
    Term("F*(S-S0) [1/m]", "F·(S − S0)", "1/m", "shaft_slide", lambda v: v.dSdth * v.F * (v.S - v.S0)),
)
"""The library without the cogging pair (generalized forces: a slide term is S' times the
force along the slide, written as that force)."""


def cogging_terms(pitch: float) -> tuple[Term, Term]:
    """The pair S'·sin(2π S/p), S'·cos(2π S/p) at pitch p [m] (a force along the slide [N])."""
    mm = f"{1e3 * pitch:.4g}"
    k = 2 * math.pi / pitch
    return (Term(f"sin(2 pi S/{mm} mm) [N]", f"sin(2π S/{mm} mm)", "N", "shaft_slide",
                 lambda v: v.dSdth * np.sin(k * v.S), pitch=pitch),
            Term(f"cos(2 pi S/{mm} mm) [N]", f"cos(2π S/{mm} mm)", "N", "shaft_slide",
                 lambda v: v.dSdth * np.cos(k * v.S), pitch=pitch))


def matrix(terms: Sequence[Term], v: Vars) -> np.ndarray:
    """The library matrix, shape (n, len(terms)) [N m per coefficient unit]."""
    return np.column_stack([np.broadcast_to(t.fn(v), np.shape(v.theta)) for t in terms])


# ---------------------------------------------------------------------------------------
# what a discovered term resembles: the generalized forces of the named effects


def signatures(p: Params, v: Vars) -> dict[str, np.ndarray]:
    """Named effect (``name@where``) → the basis of the generalized forces it can produce
    along the data, shape (n, m): a discovered term that this basis reproduces resembles it.

    Each kind declares its basis (``EffectKind.signature``); dry friction's sign is taken
    here as the term's tanh(θ̇/``SIGN_SPEED``), like the library's own dry-friction term.
    """
    state = declare.state(p, v.theta, v.dtheta, v.F, _tanh(v))
    return {f"{kind.name}@{where}" if where else kind.name: kind.signature(state, where)
            for kind in fx.REGISTRY.values() if kind.signature is not None for where in kind.places()}


RESEMBLES_R2 = 0.9
"""A discovered term resembles a named effect when that effect's basis reproduces at least
this share of the term's mean square along the data."""


def resemblance(term: np.ndarray, sig: dict[str, np.ndarray]) -> tuple[str | None, float]:
    """(name@where, R²) of the named effect whose basis best reproduces ``term`` (shape
    (n,)) by least squares, or (None, best R²) when none reaches ``RESEMBLES_R2``."""
    ms = float(term @ term)
    if ms <= 0:
        return None, 0.0
    best, r2 = None, -math.inf
    for name, B in sig.items():
        c, *_ = np.linalg.lstsq(B, term, rcond=None)
        r = term - B @ c
        score = 1.0 - float(r @ r) / ms
        if score > r2:
            best, r2 = name, score
    return (best if r2 >= RESEMBLES_R2 else None), r2
