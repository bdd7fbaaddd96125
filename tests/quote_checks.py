"""The check rules of the quotes convention (TEAM.md), for the tests that regenerate quotes."""

from __future__ import annotations


def passes(check: str, quoted: float, value: float) -> bool:
    """The convention's rules: rel:X, abs:X, le:B, ge:B, eq."""
    kind, _, arg = check.partition(":")
    if kind == "rel":
        return abs(value - quoted) <= float(arg) * abs(quoted)
    if kind == "abs":
        return abs(value - quoted) <= float(arg)
    if kind == "le":
        return value <= float(arg)
    if kind == "ge":
        return value >= float(arg)
    if kind == "eq":
        return value == quoted
    raise ValueError(f"unknown check {check!r}")
