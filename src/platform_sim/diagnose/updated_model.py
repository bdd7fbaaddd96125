"""The updated model: ``platform_updated.xml``, the MJCF with the effects found, written
at full precision with public API only, and its replay on the measured runs (a check of
its own, :func:`check`, made by ``diagnose`` before anything is written)."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass

import mujoco
import numpy as np

from .. import effects as fx
from .. import simulation
from .candidates import dynamic
from .discovery_sim import ACTUATOR, add_to_spec
from .result import Diagnosis
from .rollouts import SampleGrid, build_spec, controls, measured, start_state

REPLAY_TOL = 1e-9
"""The updated MJCF, reloaded from its file, must reproduce the fitted run to this [rad]."""

_SPEC_ELEMENT = {"body": "body", "joint": "joint", "geom": "geom", "site": "site", "fixed": "tendon",
                 "spatial": "tendon", "general": "actuator", "motor": "actuator", "connect": "equality",
                 "weld": "equality", "numeric": "numeric", "key": "key"}
"""MJCF tag → the MjSpec finder of that element by name."""
_SPEC_ATTRIBUTE = {"diaginertia": "inertia", "solreffriction": "solref_friction",
                   "solimpfriction": "solimp_friction", "solreflimit": "solref_limit", "solimplimit": "solimp_limit"}
"""MJCF attribute → MjSpec attribute, where the names differ."""


def updated_spec(d: Diagnosis) -> mujoco.MjSpec:
    """The MJCF model with the effects found (full-accuracy timestep).

    Sensor effects do not change the model; every effect found is also recorded in the
    custom text field ``platform_sim_effects`` as spec strings, so that a reader can
    apply them. With a discovered term (``d.discovery``) the spec is built on the named
    effects the term was found on top of, with the term's affine part as an actuator and
    the whole term described in the custom text ``platform_sim_discovered``
    (:func:`platform_sim.diagnose.discovery_sim.add_to_spec`).
    """
    disc = d.discovery
    named = d.effects if disc is None else disc.base_effects
    spec = build_spec(d.base_params, dynamic(named))
    text = "; ".join(str(e) for e in named) or "none"
    spec.add_text(name="platform_sim_effects", data=text)
    own = [f"{s.name}: " + ", ".join([*(str(e) for e in s.known),
                                      *([f"gravity {s.params.g!r} m/s^2"] if s.params.g != d.base_params.g else [])])
           for s in getattr(d, "series", ()) if s.known or s.params.g != d.base_params.g]  # (a model without runs)
    if own:
        # A run's known loads and its own gravity are part of that run's model only.
        spec.add_text(name="platform_sim_runs", data="added per run (replay): " + "; ".join(own))
    if disc is not None:
        add_to_spec(spec, disc.selected, discovered_text(disc))
    return spec


def discovered_text(disc) -> str:
    """What the custom text ``platform_sim_discovered`` says: the whole discovered term,
    which part the actuator carries, and what a user must add by hand."""
    carried = [f"{t.expression} ({c:.10g} {t.unit})" for t, c in disc.selected if t.affine is not None]
    rest = [f"{t.expression} ({c:.10g} {t.unit}) at {t.acts_on}" for t, c in disc.selected if t.affine is None]
    return ("discovered (not a named effect): " + " | ".join(f"{e['acts_on']}: {e['expression']}" for e in disc.entries)
            + f"; on top of: {'; '.join(str(e) for e in disc.base_effects) or 'the baseline (no named effect)'}"
            + f"; carried by actuator {ACTUATOR} (gain 0, affine bias c0 + c1 q + c2 qdot on column_pivot): "
            + (", ".join(carried) or "nothing")
            + "; NOT carried by this MJCF (apply as qfrc_applied, S-terms as a force on shaft_slide): "
            + (", ".join(rest) or "nothing"))


def _numbers(text: str) -> np.ndarray | None:
    try:
        return np.array([float(x) for x in text.split()])
    except ValueError:
        return None


def _fmt(x: float) -> str:
    x = float(x)
    return str(int(x)) if x.is_integer() and abs(x) < 1e16 else repr(x)


def _full(element: ET.Element, source) -> None:
    """Rewrites every numeric attribute of ``element`` that ``source`` (an MjSpec element
    or the option) holds, with the shortest repr that reads back as the same double. A
    number is replaced only where the written one is the spec's rounded to the 6
    significant digits MjSpec.to_xml uses, so no attribute is ever changed in meaning."""
    for attr, text in element.attrib.items():
        if attr == "name":
            continue
        written = _numbers(text)
        value = getattr(source, _SPEC_ATTRIBUTE.get(attr, attr), None)
        if written is None or value is None or isinstance(value, str):
            continue
        try:
            exact = np.atleast_1d(np.asarray(value, dtype=float)).ravel()
        except (TypeError, ValueError):
            continue
        if exact.size < written.size:
            continue
        exact = exact[: written.size]
        if np.allclose(written, exact, rtol=1e-5, atol=0.0):
            element.set(attr, " ".join(_fmt(x) for x in exact))


def full_precision_xml(spec: mujoco.MjSpec) -> str:
    """``spec.to_xml()`` with its numbers at full double precision.

    MjSpec.to_xml writes 6 significant digits, too few for the loop to close to 1e-9 m
    and for the fitted values to survive. MuJoCo's public API has no precision setting
    (its own tests use a private setter); the workaround, here and only here: every named
    element of the written XML (bodies and their inertials, joints, geoms, sites,
    tendons, actuators, equalities, and the option) gets its numbers back from the spec
    they were written from, and so do the keyframes and the custom numerics (a Stribeck
    law's values).
    """
    root = ET.fromstring(spec.to_xml())
    for option in root.iter("option"):
        _full(option, spec.option)
    for text in root.iter("text"):
        # to_xml writes a text with quotes in it as CDATA, which ElementTree keeps only as
        # the element's content; MuJoCo reads a text's content from CDATA or ``data``.
        if text.text is not None:
            text.set("data", text.text)
            text.text = None
    for element in root.iter():
        finder = _SPEC_ELEMENT.get(element.tag)
        name = element.get("name")
        if finder is None or not name:
            continue
        source = getattr(spec, finder)(name)
        if source is None:
            continue
        _full(element, source)
        if element.tag in ("fixed", "spatial") and np.all(np.asarray(source.springlength) == -1):
            # to_xml writes the compiled rest length (6 digits) of a tendon whose spec
            # leaves it to the compiler (-1: its length at qpos_spring); left out, the
            # compiler derives it again from the full-precision springrefs.
            element.attrib.pop("springlength", None)
        if element.tag == "body":
            for inertial in element.findall("inertial"):
                _full(inertial, _Inertial(source))
    return ET.tostring(root, encoding="unicode") + "\n"


class _Inertial:
    """A body's inertial attributes under their MJCF names."""

    def __init__(self, body):
        self.pos, self.quat, self.mass, self.inertia = body.ipos, body.iquat, body.mass, body.inertia


def model_xml(d: Diagnosis) -> str:
    """platform_updated.xml: the spec with the effects found, at full float precision
    (with a discovered term: preceded by a comment that says what the file carries of it)."""
    xml = full_precision_xml(updated_spec(d))
    if d.discovery is None:
        return xml
    note = discovered_text(d.discovery).replace("--", "- -")
    head, sep, tail = xml.partition(">")
    return head + sep + f"\n  <!-- {note} -->" + tail


def run_model(xml: str, s, base) -> mujoco.MjModel:
    """The updated MJCF text as run ``s`` (a :class:`~.runs.Series`) needs it: with its
    known loads (``Series.known``) and its own gravity where it differs from ``base``'s
    (the parameters the file was written with; the file's gravity direction is kept)."""
    spec = mujoco.MjSpec.from_string(xml)
    if s.params.g != base.g:
        grav = np.asarray(spec.option.gravity, dtype=float)
        spec.option.gravity = grav * (s.params.g / base.g) if base.g > 0 else [0.0, 0.0, -s.params.g]
    for e in s.known:
        e.modify_spec(spec, s.params)
    return spec.compile()


def replay(xml: str, d: Diagnosis) -> list[np.ndarray]:
    """Runs the updated MJCF, compiled from its text as written, on every measured run
    (with the run's known loads and gravity: :func:`run_model`) with the fitted θ0 (and
    θ̇0) and the measured force (zero-order hold), and applies the sensor effects. With a
    discovered term, the MJCF is its base model with the term's affine part: the target is
    ``Discovery.xml_after``.

    Independent of the fits' simulator: plain :func:`simulation.rollout_runs`, every
    actuator's control but the motor's 0 (``rollout_batch`` sets only the motor's).

    Returns:
        Per run, the measured θ at the sample times [rad].
    """
    disc = d.discovery
    named, theta0 = (d.effects, d.final.theta0) if disc is None else (disc.base_effects, disc.theta0)
    out = []
    for k, s in enumerate(d.series):
        model = run_model(xml, s, d.base_params)
        g = SampleGrid(s, model.opt.timestep)
        dot0 = d.final.theta_dot0 if disc is None else disc.dtheta0
        state = start_state(model, theta0[k], float(dot0[k]) if dot0 else 0.0, s.params)
        # The motor's command; a discovered term's actuator (gain 0) gets 0.
        with simulation.collect_warnings():
            (run,), _ = simulation.rollout_runs(model, state[None], controls([g], model.nu), mujoco.MjData(model))
        if simulation.first_divergence(run) is not None:
            raise simulation.SimulationError("platform_updated.xml diverged on replay")
        out.append(measured(g.sample(run.theta), s, named))
    return out


@dataclass(frozen=True)
class Replay:
    """The updated MJCF and how well it reproduces the fit.

    Attributes:
        xml: platform_updated.xml's text.
        max_abs_rad: largest |replayed − fitted| measured θ over all runs [rad] (inf: it
            diverged).
    """

    xml: str
    max_abs_rad: float
    tolerance_rad: float = REPLAY_TOL

    @property
    def passed(self) -> bool:
        return self.max_abs_rad <= self.tolerance_rad

    def to_json(self) -> dict:
        return {"max_abs_rad": self.max_abs_rad, "tolerance_rad": self.tolerance_rad, "passed": self.passed}


def check(d: Diagnosis) -> Replay:
    """platform_updated.xml for ``d`` and its replay on every run (:func:`replay_error`)."""
    xml = model_xml(d)
    return Replay(xml, replay_error(xml, d))


def replay_error(xml: str, d: Diagnosis) -> float:
    """Largest |replayed − fitted| measured θ over all runs [rad] (inf if it diverges), of
    the updated MJCF's text ``xml`` (:func:`model_xml`)."""
    try:
        rep = replay(xml, d)
    except simulation.SimulationError:
        return math.inf
    target = d.after if d.discovery is None else d.discovery.xml_after
    return max(float(np.nanmax(np.abs(a - b))) for a, b in zip(rep, target))
