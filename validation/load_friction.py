"""The paper's open question (issue 16, item 5): does ``diagnose`` tell friction that grows
with the load (``load_friction``, conventions §7c) from a constant one
(``coulomb_friction``), in both directions?

Each case is the paper's experiments as one data set: the fall from −13° without and with
the 50 g load (the loaded run states it in its ``# payload:`` metadata, as a rig's log
would), and the push and pull at ±0.2 N, made by the analytic model (independent of the
MuJoCo model diagnose fits with) with one dry friction at the column pivot hidden, read by
the sensor model at 1 kHz with 0.02° noise and 0.005° quantization, recorded until
|θ| = 25° or for at most ``RECORD_S``. The two frictions have the same level at rest on
the unloaded platform, so the unloaded fall alone cannot tell them apart; the loaded one
can (its pin carries 1.4 N instead of 0.9 N).

For each case the right effect must be named with its value within ``STDERR_TOL``
standard errors, the data called explained, and the other friction not called explained
on its own (its best fit scores worse by more than the margin, and leaves the RMSE above
``EXPLAINED_RATIO`` times the noise). The work is counted as
MuJoCo steps (every rollout of every fit) and CPU time.

Usage: python validation/load_friction.py [--dry] [--case NAME]
(the whole catalogue; ``--dry``: the two frictions at every joint, as the default suite).
The figures docs/diagnose.md quotes are the ``--dry`` runs' (their first round's scores
are the whole catalogue's): ``python validation/quotes.py collect load_friction``
(``validation/quote_sources.py``); ``tests/test_diagnose_load.py`` runs the same cases.
"""

from __future__ import annotations

import argparse
import math
import sys
import time

from platform_sim import data
from platform_sim import diagnose as dg
from platform_sim import effects as fx
from platform_sim.diagnose import rollouts
from platform_sim.diagnose.candidates import Candidate
from platform_sim.sensor import Sensor
from platform_sim.synthesis import make_measurement

NOISE_DEG, QUANTUM_DEG, RATE, RECORD_S, SEED = 0.02, 0.005, 1000.0, 0.5, 7
STDERR_TOL = 4.0
LOAD = fx.make_effect("payload", None, mass=0.05, x=0.0, y=0.01)
RUNS = (("fall", -13.0, 0.0, ()), ("fall_load_50g", -13.0, 0.0, (LOAD,)), ("push", -13.0, 0.2, ()),
        ("pull", 13.0, -0.2, ()))
"""[name, θ0 (deg), force (N), known loads]: the paper's falls (Fig. 4), push and pull."""
ARM = 4e-4
"""The hidden load friction's arm [m]: μ = 0.2 on a 2 mm pin (§7c)."""
CASES = {
    "load_friction": f"load_friction@column_pivot:arm={ARM!r}",
    # The same level at rest on the unloaded platform at −13°: arm · |F_J| = 3.6e-4 N m.
    "coulomb_friction": "coulomb_friction@column_pivot:level=3.6e-4",
}
DRY = [Candidate(n, w) for n in ("coulomb_friction", "load_friction") for w in fx.REGISTRY[n].places()]
"""The default suite's catalogue: the two frictions at every joint they apply to."""


def measurements(spec: str, seed: int = SEED) -> list[data.Measurement]:
    """The four runs with effect ``spec`` hidden (the 50 g load stated, not hidden)."""
    true = fx.parse_effect(spec)
    out = []
    for k, (name, theta0, force, loads) in enumerate(RUNS):
        m = make_measurement("analytic", math.radians(theta0), force, effects=[true], payloads=loads,
                             sensor=Sensor.from_degrees(RATE, NOISE_DEG, QUANTUM_DEG, seed + k), name=name)
        keep = m.t <= RECORD_S + 1e-9
        out.append(data.Measurement(m.t[keep], m.theta[keep], m.force[keep], metadata=m.metadata))
    return out


class _Steps:
    """Counts the MuJoCo steps of every diagnose Simulator made while it is open."""

    def __enter__(self):
        self.sims, self._init = [], rollouts.Simulator.__init__
        sims, init = self.sims, self._init

        def counted(sim, *args, **kwargs):
            init(sim, *args, **kwargs)
            sims.append(sim)

        rollouts.Simulator.__init__ = counted
        return self

    def __exit__(self, *exc):
        rollouts.Simulator.__init__ = self._init

    @property
    def steps(self) -> int:
        return sum(s.n_steps for s in self.sims)


def diagnosed(name: str, full: bool = True) -> tuple[fx.Effect, dg.Diagnosis, dict]:
    """Case ``name`` diagnosed on the whole catalogue (``full``) or on ``DRY``: the true
    effect, the diagnosis and its work (MuJoCo steps, CPU seconds)."""
    true = fx.parse_effect(CASES[name])
    ms = measurements(CASES[name])
    cpu = time.process_time()
    with _Steps() as steps:
        d = dg.diagnose(ms, cands=None if full else DRY, nthread=1)
    return true, d, {"mujoco_steps": steps.steps, "cpu_s": time.process_time() - cpu}


def outcome(true: fx.Effect, d: dg.Diagnosis) -> dict:
    """What a case shows: the effects named, whether explained, the true value against the
    fit, and how the other friction (at the same joint) scored in the round that added the
    true one."""
    other = {"load_friction": "coulomb_friction", "coulomb_friction": "load_friction"}[true.name]
    found = [e for e in d.effects if (e.name, e.where) == (true.name, true.where)]
    (key,) = true.values
    out = {"named": [str(e) for e in d.effects], "explained": d.explained, "true": str(true)}
    if found:
        i = d.effects.index(found[0])
        se = d.final.stderr[i][key]
        out.update(value=found[0].values[key], stderr=se,
                   off_in_stderr=abs(found[0].values[key] - true.values[key]) / se if se else None)
    first = {str(r.cand): r for r in (d.rounds[0].ranking if d.rounds else [])}
    mine, theirs = first.get(f"{true.name}@{true.where}"), first.get(f"{other}@{true.where}")
    out["delta_bic_true"] = mine.delta_bic if mine else None
    out["delta_bic_other"] = theirs.delta_bic if theirs else None
    # The other friction's own best fit, as the verdict would see it alone.
    out["rmse_other_over_noise"] = theirs.fit.rmse if theirs is not None and theirs.fit is not None else None
    return out


def check(name: str, out: dict, margin: float = dg.MARGIN) -> list[str]:
    """What is wrong with a case's outcome (empty: it passes)."""
    true = fx.parse_effect(CASES[name])
    bad = []
    if [n.split(":")[0] for n in out["named"]] != [f"{true.name}@{true.where}"]:
        bad.append(f"named {out['named']}, not {true.name}@{true.where} alone")
    if not out["explained"]:
        bad.append("not explained")
    if out.get("off_in_stderr") is None or out["off_in_stderr"] > STDERR_TOL:
        bad.append(f"value {out.get('value')} off the truth by {out.get('off_in_stderr')} standard errors")
    if out["delta_bic_other"] is not None and out["delta_bic_other"] - out["delta_bic_true"] < margin:
        bad.append(f"the other friction scores within the margin (dBIC {out['delta_bic_other']:+.1f} against "
                   f"{out['delta_bic_true']:+.1f})")
    if out["rmse_other_over_noise"] is None or not out["rmse_other_over_noise"] > dg.EXPLAINED_RATIO:
        bad.append(f"the other friction alone leaves the RMSE at {out['rmse_other_over_noise']} x the noise, "
                   f"not above the {dg.EXPLAINED_RATIO:g} that explained allows")
    return bad


PREFIX = {"load_friction": "load", "coulomb_friction": "coulomb"}
"""Each case's prefix in the figures' keys."""


def run_all(full: bool = False) -> dict[str, tuple]:
    """Every case diagnosed (:func:`diagnosed`): name → (true effect, diagnosis, work)."""
    return {name: diagnosed(name, full) for name in CASES}


def quotes(name: str, out: dict, work: dict) -> dict:
    """The figures of case ``name`` (its :func:`outcome` and work) in the schema of
    validation/quotes: ``{key: {"value", "text", "check"}}``."""
    p = PREFIX[name]
    named = out["named"][0].split(":")[0] if out["named"] else ""
    gap = out["delta_bic_other"] - out["delta_bic_true"] if out["delta_bic_other"] is not None else math.inf
    true = next(iter(fx.parse_effect(CASES[name]).values.values()))
    rmse = out["rmse_other_over_noise"]
    return {
        f"{p}_named": {"value": named, "text": named, "check": "eq"},
        f"{p}_explained": {"value": out["explained"], "text": "explained" if out["explained"] else "not explained",
                           "check": "eq"},
        f"{p}_true": {"value": true, "text": f"{true:g}", "check": "eq"},
        f"{p}_value": {"value": out.get("value"), "text": f"{out.get('value', math.nan):.4g}", "check": "rel:1e-3"},
        f"{p}_off_in_stderr": {"value": out.get("off_in_stderr"), "text": f"{STDERR_TOL:g}",
                               "check": f"le:{STDERR_TOL:g}"},
        f"{p}_dbic_gap": {"value": gap, "text": f"{gap:.0f}", "check": "rel:0.02"},
        f"{p}_other_rmse_over_noise": {"value": rmse, "text": f"{rmse:.1f}", "check": "rel:0.02"},
        f"{p}_mujoco_steps": {"value": work["mujoco_steps"], "text": f"{work['mujoco_steps'] / 1e6:.2g}M",
                              "check": "timing"},
        f"{p}_cpu_s": {"value": work["cpu_s"], "text": f"{work['cpu_s']:.0f} s", "check": "timing"},
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dry", action="store_true", help="the two frictions at every joint, not the whole catalogue")
    ap.add_argument("--case", choices=list(CASES), action="append", help="run only this case (repeatable)")
    args = ap.parse_args(argv)
    failed = False
    for name in args.case or list(CASES):
        true, d, work = diagnosed(name, not args.dry)
        out = outcome(true, d)
        bad = check(name, out)
        failed |= bool(bad)
        print(f"{name}: named {out['named']}, explained {out['explained']}, "
              f"value {out.get('value', float('nan')):.4g} +- {out.get('stderr') or float('nan'):.2g} "
              f"(true {true.values[next(iter(true.values))]:g}), first round dBIC {out['delta_bic_true']:+.1f} "
              f"against {out['delta_bic_other']:+.1f} for the other (RMSE {out['rmse_other_over_noise']:.2f} x noise); "
              f"{work['mujoco_steps']} MuJoCo steps, {work['cpu_s']:.0f} s CPU"
              + ("" if not bad else f"  FAILED: {'; '.join(bad)}"), flush=True)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
