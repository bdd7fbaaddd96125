"""The effect vocabulary as data, read from :data:`platform_sim.effects.REGISTRY` alone.

``platform-sim effects`` prints it (text, ``--json`` or ``--markdown``), and the table of
``docs/effects.md`` is :func:`markdown_table`'s output, checked by ``tests/test_docs.py``.
"""

from __future__ import annotations

from . import markdown
from .effects import REGISTRY, EffectKind, ParamInfo

SYNTAX = "name[@where]:param=value,..."
"""How an effect is written on the command line (``simulate --effect``, ``render --effect``)."""


def _param(info: ParamInfo) -> dict:
    return {
        "name": info.name,
        "unit": info.unit,
        "lower": info.lower,
        "upper": info.upper,
        "lower_open": info.open_lower,
        "neutral": info.neutral,
        "typical": info.scale,
        "plausible": list(info.plausible) if info.plausible is not None else None,
        "magnitude": info.magnitude,
        "meaning": info.doc,
    }


def _entry(kind: EffectKind) -> dict:
    return {
        "name": kind.name,
        "where": list(kind.joints),
        "meaning": kind.doc,
        "params": [_param(p) for p in kind.params],
        # Only where a joint changes a parameter's unit or bounds (a force at the slide).
        "params_at": {joint: [_param(p) for p in ps] for joint, ps in kind.joint_params.items()},
    }


def describe() -> dict:
    """The vocabulary: ``{"syntax": str, "effects": [entry, ...]}`` in registry order.

    Each entry is ``{"name", "where": [joint, ...] ([] for no joint), "meaning",
    "params": [{"name", "unit", "lower", "upper", "lower_open", "neutral", "typical",
    "plausible", "magnitude", "meaning"}, ...], "params_at": {joint: [param, ...]}}``.
    ``typical`` is the registry's scale of the effect (its usual departure from
    ``neutral``), in the parameter's unit; ``plausible`` the [low, high] this rig can
    physically show (``diagnose`` reports no fitted value outside it as found);
    ``magnitude`` whether the effect vanishes at ``neutral`` of this parameter (False: it
    places or shapes the effect); ``params_at`` lists the joints where units or bounds differ.
    """
    return {"syntax": SYNTAX, "effects": [_entry(k) for k in REGISTRY.values()]}


def _interval(p: dict) -> str:
    return f"{'(' if p['lower_open'] else '['}{p['lower']:g}, {p['upper']:g}]"


def _plausible(p: dict) -> str:
    return f"[{p['plausible'][0]:g}, {p['plausible'][1]:g}]" if p["plausible"] is not None else "—"


def _unit(p: dict) -> str:
    return p["unit"] if p["unit"] not in ("", "-") else "1"


def _param_cells(entry: dict) -> list[tuple[str, dict]]:
    """(label, param) rows of an entry: its parameters, then those that differ at a joint."""
    rows = [("", p) for p in entry["params"]]
    for joint, params in entry["params_at"].items():
        rows += [(f" at `{joint}`", p) for p in params]
    return rows


def markdown_table() -> str:
    """The vocabulary as a Markdown table, one row per parameter (and per joint where
    its unit or bounds differ)."""
    rows = []
    for e in describe()["effects"]:
        where = ", ".join(f"`{j}`" for j in e["where"]) or "—"
        for k, (label, p) in enumerate(_param_cells(e)):
            first = k == 0
            rows.append((
                f"`{e['name']}`" if first else "", where if first else "", f"`{p['name']}`{label}", _unit(p),
                _interval(p), _plausible(p), f"{p['neutral']:g}" + ("" if p["magnitude"] else " (placement)"),
                f"{p['typical']:g}",
                f"{e['meaning']} ({p['meaning']})" if first else p["meaning"],
            ))
    header = ("effect", "where", "parameter", "unit", "bounds", "plausible", "neutral", "typical", "meaning")
    return "\n".join(markdown.table(header, rows))


def text() -> str:
    """The vocabulary as plain text, for a terminal."""
    out = [f"Effects, written {SYNTAX} (units SI; bounds inclusive unless '('):", ""]
    for e in describe()["effects"]:
        where = "@" + "|".join(e["where"]) if e["where"] else "(no joint)"
        out.append(f"{e['name']} {where}: {e['meaning']}")
        for label, p in _param_cells(e):
            out.append(
                f"    {p['name']}{label.replace('`', '')} [{_unit(p)}] in {_interval(p)}, plausible {_plausible(p)}, "
                f"neutral {p['neutral']:g}{'' if p['magnitude'] else ' (placement)'}, typical {p['typical']:g}: "
                f"{p['meaning']}"
            )
    return "\n".join(out)
