"""Argument types the commands share: finite numbers and ``NAME=VALUE`` pairs.

argparse turns their ``ArgumentTypeError`` into the one-line usage error of the CLI.
"""

from __future__ import annotations

import argparse
import math
from typing import Callable


def finite_number(unit: str = "") -> Callable[[str], float]:
    """A type that reads a finite float; ``unit`` (e.g. ``" of degrees"``) goes into its message."""

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a number{unit}, got {text!r}") from None
        if not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"expected a finite number{unit}, got {text!r}")
        return value

    return parse


def name_value(text: str) -> tuple[str, float]:
    """``NAME=VALUE`` as (name, float); what the value may be is the caller's to check."""
    name, sep, value = text.partition("=")
    if not sep or not name.strip():
        raise argparse.ArgumentTypeError(f"expected NAME=VALUE, got {text!r}")
    try:
        return name.strip(), float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number after {name.strip()}=, got {value!r}") from None
