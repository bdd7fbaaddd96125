"""Monte Carlo of the closed loop over the parameter intervals that ``diagnose`` reports.

``diagnosis.json`` (CONVENTIONS §8) lists the effects found, each parameter with its
value and standard error. Each of the N plants draws every parameter from a normal
distribution of that mean and standard deviation, clipped to the parameter's physical
bounds. The plants run under one controller, the run's own, in batches of
:data:`CHUNK` plants (one rollout per control period for a batch; the batches in worker
processes, one per core), each batch with its own noise seed drawn from the run's seed:
the batch size is a constant, so the plants' results do not depend on the machine. Effects that act on a measurement (sensor effects)
are not part of the plant and are skipped.

Each plant gets the metrics of :mod:`.metrics` and the margins of the controller on the
plant's own linearization (its smooth effects; its dry friction left out, as in the
design). A plant that fails (it leaves the mechanism's range, or MuJoCo cannot run it)
or whose linear loop is unstable counts as unstable; the distributions are over the
others: median, 95th percentile and worst (the largest, or for a margin the smallest).
"""

from __future__ import annotations

import json
import math
import multiprocessing
import os
import signal
from pathlib import Path
from typing import Callable, NamedTuple

import numpy as np

from .. import analytic, effects as effects_mod, inputs
from ..errors import InputError
from ..kinematics import LoopClosureError
from ..linearize import linearize
from ..params import PAPER
from . import base_model, design_model, loop, margins, metrics

MAX_PLANTS = 20_000
"""Most plants a Monte Carlo may draw."""
CHUNK = 100
"""Plants per batch: a constant, so that the noise each plant sees (one seed per batch)
does not depend on the machine; large enough that the per-period Python work is shared."""
SUMMARY_KEYS = ("attenuation_rate", "platform_angle_rms_deg", "platform_angle_jitter_rms_deg", "blur_px_p95",
                "blur_px_p95_any_phase", "force_peak_n", "saturated_fraction")
"""Metrics of the steady window summarized (larger is worse)."""
MARGIN_KEYS = ("gain_margin_db", "phase_margin_deg", "delay_margin_s", "s_max", "t_max", "crossover_hz")
"""Margins summarized; for the first three smaller is worse, for |S|max and |T|max larger."""
LOWER_IS_WORSE = ("gain_margin_db", "phase_margin_deg", "delay_margin_s")


MAX_DIAGNOSIS_BYTES = 50_000_000
"""Largest diagnosis.json read [bytes] (diagnose writes a few hundred kB)."""


def read_intervals(path: str | Path) -> list[dict]:
    """The plant effects of a ``diagnosis.json``: [{"name", "where", "params": {p: (value, stderr)}}].

    Raises:
        InputError: an unreadable file, or one without the §8 ``effects`` list.
    """
    path = Path(path)
    try:
        with inputs.open_text(path, "diagnosis", MAX_DIAGNOSIS_BYTES) as fh:
            doc = json.load(fh)
        found = doc["effects"]
        out = []
        for e in found:
            kind = effects_mod.REGISTRY[e["name"]]
            if kind.measure_fn is not None:
                continue
            err = e.get("stderr") or {}
            params = {k: (float(v), float(err.get(k) or 0.0)) for k, v in e["params"].items()}
            if not all(math.isfinite(v) and math.isfinite(s) for v, s in params.values()):
                raise ValueError("a value or standard error is not finite")
            out.append({"name": e["name"], "where": e.get("where"), "params": params})
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: cannot read the diagnosis ({exc.strerror if getattr(exc, 'strerror', None) else exc})") from None
    except (ValueError, KeyError, TypeError) as exc:
        raise InputError(f"{path}: not a diagnosis.json with an 'effects' list ({exc})") from None
    return out


def draw(intervals: list[dict], n: int, seed: int) -> list[list]:
    """n plants' effect lists, each parameter drawn from N(value, stderr²) within its bounds."""
    rng = np.random.default_rng(seed)
    plants = []
    for _ in range(n):
        effs = []
        for e in intervals:
            kind = effects_mod.REGISTRY[e["name"]]
            values = {}
            for key, (v, s) in e["params"].items():
                info = kind.param(key, e["where"])
                x = v + s * rng.standard_normal()
                lo = info.lower + (1e-12 * max(1.0, abs(info.lower)) if info.open_lower else 0.0)
                values[key] = float(min(max(x, lo), info.upper))
            effs.append(effects_mod.make_effect(e["name"], e["where"], **values))
        plants.append(effs)
    return plants


def plant_linearization(effects, theta_ref: float):
    """The linearization of a plant's smooth effects about θ_ref (its dry friction left
    out, as the design does): analytic where the analytic model carries every effect,
    else MuJoCo-numeric (:func:`.design_model.linearize_model`)."""
    smooth = [e for e in effects if not design_model.is_dry_friction(e.kind)]
    try:
        return linearize(theta_ref, effects_mod.on_analytic(analytic.Model(), smooth))
    except InputError:
        from .. import mjcf

        return design_model.linearize_model(mjcf.load_spec(PAPER, effects=smooth).compile(), theta_ref)


def summary(per_plant: list[dict], keys, lower_is_worse=()) -> dict:
    """Median, 95th percentile and worst of each value over the plants that have it."""
    out = {}
    for k in keys:
        x = np.array([m[k] for m in per_plant if m.get(k) is not None], dtype=float)
        if x.size:
            out[k] = {"n": int(x.size), "p50": float(np.percentile(x, 50)), "p95": float(np.percentile(x, 95)),
                      "p5": float(np.percentile(x, 5)), "worst": float(x.min() if k in lower_is_worse else x.max())}
    return out


class Batch(NamedTuple):
    """What every batch of a Monte Carlo shares (sent to the worker processes)."""

    base_effects: tuple
    motion: object
    controller: object
    make_sensor: Callable
    seed: int
    t_end: float
    force_limit: float
    timestep: float
    theta_ref: float
    gyro_bandwidth_hz: float | None
    nthread: int | None


def run_batch(shared: Batch, b: int, chunk: list[list]) -> list[dict]:
    """Batch b of the plants (their effect lists): closed loop, metrics and margins, one
    entry per plant (see :func:`run`)."""
    models = base_model.variants(PAPER, shared.base_effects, chunk, timestep=shared.timestep)
    chunk_seed = int(np.random.SeedSequence([shared.seed, b]).generate_state(1)[0])
    ctrl = shared.controller
    r = loop.run_mujoco(models, shared.motion, ctrl, t_end=shared.t_end, force_limit=shared.force_limit,
                        sensor=shared.make_sensor(chunk_seed), nthread=shared.nthread)
    out = []
    for i, effs in enumerate(chunk):
        args = (r.t, r.psi_dot[i], r.phi[i], r.phi_dot[i], r.force[i], r.saturated[i], shared.theta_ref,
                shared.motion.period)
        m = metrics.metrics(*args, whole=False).get("steady") or metrics.metrics(*args)
        entry = {"effects": [str(e) for e in effs], "failure": r.failure[i], **{k: m.get(k) for k in SUMMARY_KEYS}}
        if ctrl.name != "hold":
            try:
                lin = plant_linearization(list(shared.base_effects) + list(effs), shared.theta_ref)
                mg = margins.margins(margins.loop(ctrl, lin, shared.gyro_bandwidth_hz))
                entry.update(linear_stable=mg.stable, **{k: getattr(mg, k) for k in MARGIN_KEYS})
            except (InputError, LoopClosureError) as exc:
                entry.update(linear_stable=None, margins_error=str(exc))
        entry["unstable"] = entry["failure"] is not None or entry.get("linear_stable") is False
        out.append(entry)
    return out


def _run_batch(job) -> list[dict]:
    return run_batch(*job)


def _worker_start() -> None:
    # Ctrl-C reaches the whole process group: the parent alone unwinds (and terminates
    # the workers); a worker would print a traceback.
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def workers(nbatch: int) -> int:
    """Worker processes for nbatch batches: one per core, at most one per batch."""
    return max(1, min(os.cpu_count() or 1, nbatch))


def run(intervals: list[dict], n: int, *, base_effects, motion, controller, make_sensor: Callable,
        seed: int, t_end: float, force_limit: float, timestep: float, theta_ref: float,
        gyro_bandwidth_hz: float | None, progress: Callable[[str], None] | None = None) -> dict:
    """Runs n plants drawn from the intervals (see the module's docstring).

    The batches run in worker processes, one per core (:func:`workers`), each batch in
    ``mujoco.rollout`` on its process's one thread. Threads alone would leave a core
    idle while the per-period Python work of a batch runs between its rollout calls, a
    sixth of the work (docs/stabilize.md §5). With one process the batches run here,
    each in rollout's threads. Each batch's noise seed comes from (seed, batch index):
    the results do not depend on the number of processes.

    Args:
        intervals: from :func:`read_intervals`.
        n: plants.
        base_effects: the ``--effect`` effects every plant carries under the drawn ones.
        motion: the base motion.
        controller: the run's controller (its design; each batch starts it afresh).
        make_sensor: the sensor model for a given noise seed (picklable: it is sent to
            the worker processes).
        seed: the draw's seed; batch b's sensors get seeds from (seed, b).
        t_end, force_limit, timestep: as for :func:`.loop.run_mujoco` and the plants.
        theta_ref: [rad].
        gyro_bandwidth_hz: the gyro's filter in the margins' loop (None: none).
        progress: receives a line per batch.

    Returns:
        The ``monte_carlo`` entry of metrics.json.
    """
    plants = draw(intervals, n, seed)
    chunks = [plants[start:start + CHUNK] for start in range(0, n, CHUNK)]
    nproc = workers(len(chunks))
    shared = Batch(tuple(base_effects), motion, controller, make_sensor, seed, t_end, force_limit, timestep,
                   theta_ref, gyro_bandwidth_hz, None if nproc == 1 else 0)
    jobs = [(shared, b, chunk) for b, chunk in enumerate(chunks)]
    per = []

    def done(b: int, entries: list[dict]) -> None:
        per.extend(entries)
        if progress:
            start = b * CHUNK
            progress(f"monte carlo: plants {start + 1} to {start + len(entries)} of {n} done")

    if nproc == 1:
        for job in jobs:
            done(job[1], _run_batch(job))
    else:
        # spawn, not fork: a forked child would inherit the parent's BLAS and MuJoCo threads' locks.
        with multiprocessing.get_context("spawn").Pool(nproc, initializer=_worker_start) as pool:
            for (_, b, _), entries in zip(jobs, pool.imap(_run_batch, jobs)):
                done(b, entries)
    good = [e for e in per if not e["unstable"]]
    return {"n": n, "seed": seed, "chunk": CHUNK,
            "intervals": [{"name": e["name"], "where": e["where"],
                           "params": {k: {"value": v, "stderr": sd} for k, (v, sd) in e["params"].items()}}
                          for e in intervals],
            "unstable": sum(e["unstable"] for e in per), "share_unstable": sum(e["unstable"] for e in per) / n,
            "window": "steady (docs/stabilize.md §4), or the whole run where it has none",
            "summary": summary(good, SUMMARY_KEYS),
            "margins": summary(good, MARGIN_KEYS, LOWER_IS_WORSE) if controller.name != "hold" else {},
            "plants": per}
