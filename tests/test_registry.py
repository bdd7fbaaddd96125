"""Every kind of the effect registry declares what ``diagnose`` and the cross-validation need
of it, and its declarations are coherent (docs/effects.md, "Adding an effect").

Parametrized over the registry, so that a new kind is checked as soon as it is registered:
its cross-validation case covers every joint it applies to; its screening grid holds
valid effects within its fit bounds; its codec round-trips and maps its whole box to
valid effects; a nested kind's special case is a point of its own parameter space that
gives the inner effect's model, in both models; a kind a model may hold once is refused
twice and the others are not; a discovery signature spans the effect's generalized force
from the analytic model at random states. The cross-validation itself runs in
tests/test_effects.py.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest

from diagnose_fixtures import START, series_of
from platform_sim import PAPER, analytic, data, effect_crossval, effects, experiments, mjcf
from platform_sim import diagnose as dg
from platform_sim.diagnose.candidates import context
from platform_sim.effects.declare import TOLERANCE_CLASSES, Codec, Crossval, State, state
from platform_sim.errors import InputError

KINDS = list(effects.REGISTRY.values())
CANDIDATES = [(k, w) for k in KINDS for w in k.places()]
DT = 1e-3
DEMO = Path(__file__).resolve().parents[1] / "validation" / "data"


def _ids(x):
    return x.name if isinstance(x, effects.EffectKind) else str(x)


def _case(kind: effects.EffectKind, where) -> effects.Effect:
    return effects.make_effect(kind.name, where, **kind.crossval.values[where])


@pytest.fixture(scope="module")
def runs():
    """Measured runs the grids and bounds are drawn from: the demo data set and a swing."""
    rng = np.random.default_rng(1)
    swing = series_of(START * np.cos(np.linspace(0, math.pi, 300)) + 3e-4 * rng.normal(size=300))
    return {"demo": dg.prepare([data.read_csv(p) for p in sorted(DEMO.glob("*.csv"))], PAPER), "swing": swing}


@pytest.mark.parametrize("kind", KINDS, ids=_ids)
def test_kind_declares_everything(kind):
    assert kind in effects.CATALOGUE and re.fullmatch(r"7[a-z]?", kind.section) and kind.doc and kind.params
    assert isinstance(kind.crossval, Crossval) and kind.crossval.tolerance in TOLERANCE_CLASSES
    assert set(kind.crossval.values) == set(kind.places())
    for where in kind.places():  # a case that does something: some magnitude off neutral
        e = _case(kind, where)
        assert any(e.values[pi.name] != pi.neutral for pi in e.param_infos if pi.magnitude), str(e)
    assert issubclass(kind.codec, Codec)
    assert kind.grid is None or callable(kind.grid)
    assert kind.narrow is None or callable(kind.narrow)
    if kind.min_steps is not None:
        assert kind.min_steps[0] in {pi.name for pi in kind.params} and kind.min_steps[1] > 0
    if kind.nests is not None:
        inner = effects.REGISTRY[kind.nests.inner]
        assert inner is not kind and set(kind.places()) <= set(inner.places())
    assert kind.signature is None or callable(kind.signature)
    if kind.is_sensor:  # a sensor effect is no force, and leaves both models alone
        assert kind.signature is None
        e = _case(kind, None)
        assert e.modify_analytic(analytic.Model()) == analytic.Model()
        a, b = mjcf.build_model(PAPER), mjcf.build_model(PAPER, effects=[e])
        assert (a.nq, a.nu, a.na, a.ntext, a.nnumeric) == (b.nq, b.nu, b.na, b.ntext, b.nnumeric)
        assert np.array_equal(a.opt.gravity, b.opt.gravity) and np.array_equal(a.dof_damping, b.dof_damping)


def test_the_effects_layer_imports_neither_diagnose_nor_the_cross_validation():
    from test_package import import_graph

    for module, deps in import_graph().items():
        if module == "platform_sim.effects" or module.startswith("platform_sim.effects."):
            bad = [d for d in deps if d.startswith(("platform_sim.diagnose", "platform_sim.effect_crossval"))]
            assert not bad, (module, bad)


def test_crossval_cases_are_every_candidate():
    assert set(effect_crossval.CASES) == set(effects.candidates())
    assert len(dg.catalogue()) == len(effect_crossval.CASES)


@pytest.mark.parametrize("kind,where", CANDIDATES, ids=_ids)
@pytest.mark.parametrize("name", ["demo", "swing"])
def test_grid_points_are_valid_effects_within_the_fit_bounds(kind, where, name, runs):
    ctx = context(runs[name], DT)
    bounds = kind.fit_bounds(where, ctx)
    assert len(bounds) == len(kind.params_at(where)) and all(b.lo < b.hi for b in bounds)
    for pi, b in zip(kind.params_at(where), bounds):  # narrowed, never widened
        assert (b.lo > pi.lower if pi.open_lower else b.lo >= pi.lower) and b.hi <= pi.upper
    grid = kind.screen_grid(where, bounds, ctx)
    assert grid or name != "demo"  # the demo's runs leave room for every candidate
    for values in grid:
        e = effects.make_effect(kind.name, where, **values)
        for pi, b in zip(e.param_infos, bounds):
            assert b.lo <= values[pi.name] <= b.hi, (str(e), pi.name, b)


@pytest.mark.parametrize("kind,where", CANDIDATES, ids=_ids)
def test_codec_round_trips_within_its_bounds(kind, where, runs):
    ctx = context(runs["demo"], DT)
    bounds = kind.fit_bounds(where, ctx)
    cd = kind.codec(kind.params_at(where), bounds, "c")
    lo, hi = cd.z_bounds()
    assert cd.size == len(cd.labels) == len(bounds) and np.all(lo < hi)
    for values in kind.screen_grid(where, bounds, ctx):
        z = cd.encode(values)
        assert np.all(lo - 1e-12 <= z) and np.all(z <= hi + 1e-12)
        back = cd.decode(z)
        for key, v in values.items():
            assert back[key] == pytest.approx(v, rel=1e-12, abs=1e-15 * cd.scales.max()), key
    # Every point of the box is an effect the registry accepts, within the fit bounds.
    for u in np.random.default_rng(0).random((50, cd.size)):
        values = cd.decode(lo + u * (hi - lo))
        effects.make_effect(kind.name, where, **values)
        assert all(b.lo <= values[n] <= b.hi for n, b in zip(cd.names, bounds))


NESTING = [(k, w) for k, w in CANDIDATES if k.nests is not None]


@pytest.mark.parametrize("kind,where", NESTING, ids=_ids)
def test_special_case_is_a_point_of_the_nesting_kind_with_the_same_model(kind, where):
    """The inner effect (its crossval case) as a point of the nesting kind's space, with
    its free parameters anywhere in their bounds: the same analytic model, and the same
    MuJoCo trajectory."""
    inner = _case(effects.REGISTRY[kind.nests.inner], where)
    fixed = kind.nests.values(inner.values)
    rng = np.random.default_rng(2)
    exp = experiments.standard("push_gravity_friction")
    want = experiments.run_mujoco(exp, effects=[inner])
    for trial in range(2):
        free = {pi.name: pi.neutral if trial == 0 else float(rng.uniform(max(pi.lower, 1e-3 * pi.scale), pi.upper))
                for pi in kind.params_at(where) if pi.name not in fixed}
        outer = effects.make_effect(kind.name, where, **fixed, **free)
        assert outer.modify_analytic(analytic.Model()) == inner.modify_analytic(analytic.Model()), str(outer)
        got = experiments.run_mujoco(exp, effects=[outer])
        assert len(got.t) == len(want.t) and np.max(np.abs(got.theta - want.theta)) <= 1e-12, str(outer)


@pytest.mark.parametrize("kind", KINDS, ids=_ids)
def test_a_kind_held_once_is_refused_twice(kind):
    e = _case(kind, kind.places()[0])
    if kind.once:
        with pytest.raises(InputError, match="given twice"):
            mjcf.build_model(PAPER, effects=[e, e])
        with pytest.raises(InputError, match="given twice"):
            e.modify_analytic(e.modify_analytic(analytic.Model()))
    else:
        mjcf.build_model(PAPER, effects=[e, e])
        e.modify_analytic(e.modify_analytic(analytic.Model()))


SIGNED = [(k, w) for k, w in CANDIDATES if k.signature is not None]
APPROXIMATE = {"payload": 0.05, "base_tilt": 1e-5, "load_friction": 1e-4}
"""Kinds whose basis spans their force only approximately → the unexplained share allowed:
a payload's basis is its gravity torque (its inertia m (x² + y²) θ̈ is left out: 1 % of
its force at these states); a tilt's is its gravity torque linearized in the angle
(second order: 7e-7 at 0.02 rad); a load friction's takes the pin force at the bare
model's θ̈ and couples (its own share of both is second order in the arm: ≤ 2e-5 seen
at the case's 4e-4 m). The others are exact (seen: ≤ 2e-29)."""


def _random_state(n: int = 60) -> State:
    """Random states within the standard runs' range (|θ| ≤ 25°, moving, ±0.2 N), with the
    exact sign of θ̇."""
    rng = np.random.default_rng(3)
    theta, dtheta = rng.uniform(-0.44, 0.44, n), rng.uniform(-4.0, 4.0, n)
    return state(PAPER, theta, dtheta, rng.uniform(-0.2, 0.2, n), np.sign(dtheta))


@pytest.mark.parametrize("kind,where", SIGNED, ids=_ids)
def test_signature_spans_the_effects_generalized_force(kind, where):
    """The effect's generalized force about θ from the analytic model, M (θ̈_with −
    θ̈_without) at each state (what discovery estimates), lies in the span of the kind's
    basis there."""
    s = _random_state()
    bare = analytic.Model(params=PAPER)
    model = _case(kind, where).modify_analytic(bare)

    def accel(m):
        return np.array([analytic.rhs(0.0, [a, b], m, f)[1] for a, b, f in zip(s.theta, s.dtheta, s.force)])

    tau = analytic.terms(s.theta, bare).M * (accel(model) - accel(bare))
    basis = kind.signature(s, where)
    assert basis.shape == (len(s.theta), basis.shape[1]) and np.all(np.isfinite(basis))
    coef, *_ = np.linalg.lstsq(basis, tau, rcond=None)
    r = tau - basis @ coef
    assert float(r @ r) <= APPROXIMATE.get(kind.name, 1e-16) * float(tau @ tau)
