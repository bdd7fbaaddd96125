"""``platform-sim effects``: the effect vocabulary with parameters, units and bounds.

Everything printed comes from :data:`platform_sim.effects.REGISTRY` through
:mod:`platform_sim.vocabulary`; see docs/effects.md.
"""

from __future__ import annotations

import argparse
import json

from .. import vocabulary


def add_arguments(parser: argparse.ArgumentParser) -> None:
    out = parser.add_mutually_exclusive_group()
    out.add_argument("--json", action="store_true", help="print one JSON object instead of text")
    out.add_argument("--markdown", action="store_true", help="print the table of docs/effects.md")


def run(args: argparse.Namespace) -> int:
    if args.json:
        print(json.dumps(vocabulary.describe(), indent=2))
    elif args.markdown:
        print(vocabulary.markdown_table())
    else:
        print(vocabulary.text())
    return 0
