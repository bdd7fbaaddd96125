"""Monte Carlo of the closed loop over the parameter intervals that ``diagnose`` reports.

``diagnosis.json`` (CONVENTIONS §8) lists the effects found, each parameter with its
value and standard error. Each of the N plants draws every parameter from a normal
distribution of that mean and standard deviation, clipped to the parameter's physical
bounds. The plants run in one batch (one rollout per control period) under one
controller, designed on the nominal model. Effects that act on a measurement (sensor
effects) are not part of the plant and are skipped.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from .. import effects as effects_mod
from ..errors import InputError


def read_intervals(path: str | Path) -> list[dict]:
    """The plant effects of a ``diagnosis.json``: [{"name", "where", "params": {p: (value, stderr)}}].

    Raises:
        InputError: an unreadable file, or one without the §8 ``effects`` list.
    """
    path = Path(path)
    try:
        doc = json.loads(path.read_text())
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
        raise InputError(f"{path}: cannot read the diagnosis ({exc.__class__.__name__})") from None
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


def summary(per_plant: list[dict], keys) -> dict:
    """5th, 50th, 95th percentile and the worst value of each metric over the plants."""
    out = {}
    for k in keys:
        x = np.array([m[k] for m in per_plant if m[k] is not None], dtype=float)
        if x.size:
            out[k] = {"p5": float(np.percentile(x, 5)), "p50": float(np.percentile(x, 50)),
                      "p95": float(np.percentile(x, 95)), "max": float(x.max())}
    return out
