"""``platform-sim validate [--out DIR] [--quiet]``: the standard experiments on both models."""

from __future__ import annotations

from pathlib import Path

from .. import validation, validation_report
from ..outputs import check_out_dir
from . import progress


def add_arguments(parser) -> None:
    parser.add_argument("--out", default="validate_out", metavar="DIR",
                        help="output folder for metrics.json, report.md and figures (default: %(default)s)")
    parser.add_argument("--quiet", action="store_true", help="no progress lines on stderr")


def run(args) -> int:
    check_out_dir(args.out, "--out")
    say = progress("validate", args.quiet)
    report = validation.run(progress=say)
    say(f"writing {Path(args.out) / 'metrics.json'}, report.md and the figures")
    pictures, why_not = validation_report.write(report, args.out)
    if why_not:
        say(f"no mechanism pictures: {why_not}")
    print("\n".join(validation_report.summary_table(report)))
    verdict = "PASS" if report.passed else "FAIL"
    print(f"\n{verdict}: wrote {Path(args.out) / 'metrics.json'}, report.md, {len(validation_report.FIGURES)} figures"
          + (f" and {len(pictures)} mechanism pictures" if pictures else f" (no mechanism pictures: {why_not})"))
    return 0 if report.passed else 1
