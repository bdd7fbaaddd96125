"""``platform-sim diagnose PATH... [--out DIR]``: find the effects that explain measured data."""

from __future__ import annotations

import sys
from pathlib import Path

from .. import data
from ..diagnose import MARGIN, MAX_SAMPLES, check_time_budget, diagnose
from ..diagnose import report
from ..errors import InputError
from ..outputs import check_out_dir


def add_arguments(parser) -> None:
    parser.add_argument("paths", nargs="+", metavar="PATH",
                        help="measurement CSV files (docs/conventions.md §6) or folders of them")
    parser.add_argument("--out", default="diagnose_out", metavar="DIR",
                        help="output folder for diagnosis.json, report.md, figures and platform_updated.xml; "
                             "an earlier diagnosis's files there are replaced (default: %(default)s)")
    parser.add_argument("--margin", type=float, default=MARGIN, metavar="DBIC",
                        help="BIC decrease a candidate must reach to be added (default: %(default)g)")
    parser.add_argument("--max-effects", type=int, default=4, metavar="N",
                        help="most effects to add; 0 tries none (default: %(default)s)")
    parser.add_argument("--time-budget", default=None, metavar="SECONDS",
                        help="seconds the diagnosis may take: once spent, it stops where it is and writes what it "
                             "has, marked unfinished (\"complete\": false), the verdict saying what was not done "
                             "(default: no limit, so that the same data give the same diagnosis on any machine)")
    parser.add_argument("--no-render", action="store_true", help="skip the picture of the mechanism")
    parser.add_argument("--quiet", action="store_true", help="print only the result, not the progress")


def run(args) -> int:
    if not (args.margin > 0 and args.margin < float("inf")):
        raise InputError(f"--margin must be a positive number, got {args.margin!r}")
    if args.max_effects < 0:
        raise InputError(f"--max-effects must be >= 0, got {args.max_effects}")
    time_budget = None if args.time_budget is None else check_time_budget(args.time_budget)
    check_out_dir(args.out, "--out")
    measurements = data.read_dataset(args.paths, max_samples=MAX_SAMPLES)

    def progress(msg: str) -> None:
        if not args.quiet:
            print(msg, file=sys.stderr, flush=True)

    d = diagnose(measurements, margin=args.margin, max_effects=args.max_effects, progress=progress,
                 time_budget=time_budget)
    report.write(d, args.out, render=not args.no_render)
    print("\n".join(report.summary_lines(d)))
    print(f"wrote {Path(args.out) / 'diagnosis.json'}, report.md, figures and platform_updated.xml")
    return 0
