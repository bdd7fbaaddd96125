"""``platform-sim validate [--model {planar,spatial}] [--out DIR]``: the standard experiments on both models."""

from __future__ import annotations

from .. import mechanism, validation, validation_report
from ..outputs import check_out_dir


def add_arguments(parser) -> None:
    parser.add_argument("--out", default="validate_out", metavar="DIR",
                        help="output folder for metrics.json, report.md and figures (default: %(default)s)")
    parser.add_argument("--model", choices=mechanism.NAMES, default="planar",
                        help="the mechanism: planar (default) or spatial (docs/conventions.md §10; "
                             "also writes each run's CSV)")


def run(args) -> int:
    check_out_dir(args.out, "--out")
    if args.model != "planar":
        passed, lines = mechanism.get(args.model).validate_into(args.out)
        print("\n".join(lines))
        return 0 if passed else 1
    report = validation.run()
    pictures, why_not = validation_report.write(report, args.out)
    print("\n".join(validation_report.summary_table(report)))
    print("\n" + validation_report.verdict(report, args.out, pictures, why_not))
    return 0 if report.passed else 1
