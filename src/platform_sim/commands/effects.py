"""``platform-sim effects``: the effect vocabulary with parameters, units and bounds.

Everything listed comes from :data:`platform_sim.effects.REGISTRY` through
:mod:`platform_sim.vocabulary`; see docs/effects.md. ``--check`` runs every effect of the
registry, each at every joint it takes, in MuJoCo against the analytic model on the
standard experiments (:mod:`platform_sim.effect_crossval`), naming each case on stderr
as it starts (not with ``--quiet``), and exits 1 if one disagrees beyond its tolerance.
"""

from __future__ import annotations

import argparse
import json

from .. import vocabulary
from ..errors import CheckFailed, InputError
from . import progress


def add_arguments(parser: argparse.ArgumentParser) -> None:
    form = parser.add_mutually_exclusive_group()
    form.add_argument("--json", action="store_true", help="print one JSON object instead of text")
    form.add_argument("--markdown", action="store_true", help="print the table of docs/effects.md")
    parser.add_argument("--check", action="store_true",
                        help="cross-validate every effect of the registry (§7, §7b), each at every joint it "
                             "takes, MuJoCo against analytic, on the standard experiments")
    parser.add_argument("--quiet", action="store_true", help="no progress lines on stderr during --check")


def run(args: argparse.Namespace) -> int:
    if args.check and args.markdown:
        raise InputError("platform-sim effects: --check prints its own table; use it alone or with --json")
    if args.check:
        return _check(args.json, args.quiet)
    if args.json:
        print(json.dumps(vocabulary.describe(), indent=2))
    elif args.markdown:
        print(vocabulary.markdown_table())
    else:
        print(vocabulary.text())
    return 0


def _check(as_json: bool, quiet: bool = False) -> int:
    from .. import effect_crossval as crossval

    results = crossval.run(progress("effects --check", quiet))
    summary = crossval.summary(results)
    if as_json:
        print(json.dumps({"cases": [{**r._asdict(), "pass": r.passed} for r in results], "summary": summary}, indent=2))
    else:
        print("| effect | max abs dev [°] | tolerance [°] | largest effect on θ [°] | result |")
        print("|---|---|---|---|---|")
        for r in results:
            print(f"| {r.spec} | {r.dev_deg:.2g} | {r.tolerance_deg:g} | {r.size_deg:.2g} | {'pass' if r.passed else 'FAIL'} |")
        print()
        print(crossval.summary_line(summary))
    failed = [r.spec for r in results if not r.passed]
    if failed:
        raise CheckFailed(f"{len(failed)} effect(s) disagree beyond tolerance: {', '.join(failed)}")
    return 0
