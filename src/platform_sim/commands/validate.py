"""``platform-sim validate [--model {planar,spatial}] [--out DIR] [--quiet]``: the standard experiments on both models."""

from __future__ import annotations

from pathlib import Path

from .. import mechanism, validation, validation_report
from ..outputs import check_out_dir
from . import progress


def add_arguments(parser) -> None:
    parser.add_argument("--out", default="validate_out", metavar="DIR",
                        help="output folder for metrics.json, report.md and figures (default: %(default)s)")
    parser.add_argument("--model", choices=mechanism.NAMES, default="planar",
                        help="the mechanism: planar (default) or spatial (docs/conventions.md §10; "
                             "also writes each run's CSV)")
    parser.add_argument("--quiet", action="store_true", help="no progress lines on stderr")


def run(args) -> int:
    check_out_dir(args.out, "--out")
    say = progress("validate", args.quiet)
    if args.model != "planar":
        say(f"the {args.model} platform's standard runs on both models, then {Path(args.out) / 'metrics.json'}, "
            "report.md and the figures")
        passed, lines = mechanism.get(args.model).validate_into(args.out)
        print("\n".join(lines))
        return 0 if passed else 1
    report = validation.run(progress=say)
    say(f"writing {Path(args.out) / 'metrics.json'}, report.md and the figures")
    pictures, why_not = validation_report.write(report, args.out)
    if why_not:
        say(f"no mechanism pictures: {why_not}")
    print("\n".join(validation_report.summary_table(report)))
    print("\n" + validation_report.verdict(report, args.out, pictures, why_not))
    return 0 if report.passed else 1
