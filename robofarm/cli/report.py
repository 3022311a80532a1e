"""``robofarm report`` and ``robofarm recheck``: what runs found, and whether their best
robots hold up when run again."""

from __future__ import annotations

import argparse
import sys

from robofarm.cli.common import (
    Subparsers,
    UsageError,
    add_db,
    existing_run,
    positive_int,
    print_json,
    sessions_for,
    wants_bar,
)


def cmd_recheck(args: argparse.Namespace) -> int:
    sessions = sessions_for(args.db, create=False)
    existing_run(sessions, args.run, args.db)  # before loading the simulator
    from robofarm.experiments.recheck import recheck, recheck_text

    report = recheck(sessions, args.run, top=args.top, preset=args.preset, progress=wants_bar(args))
    if args.json:
        print_json(report)
    else:
        print(recheck_text(report))
    return 0


def cmd_reproduction(args: argparse.Namespace) -> int:
    from robofarm.analysis.reproduction_report import write_reproduction
    from robofarm.analysis.reproduction_text import REPRODUCE_COMMANDS

    if args.study is None:
        raise UsageError("--reproduction: needs --study (the study of the paper's 2 x 2 design)")
    if args.runs is not None or args.by is not None:
        raise UsageError("--reproduction: tests a whole study; --runs and --by do not apply")
    written = write_reproduction(
        url=args.db,
        study_id=args.study,
        out=args.out,
        force=args.force,
        commands=REPRODUCE_COMMANDS,
    )
    tally = ", ".join(f"{n} {verdict}" for verdict, n in sorted(written.verdicts.items()))
    figures = len(written.files) - 1
    print(
        f"wrote {written.files[0]} and {figures} figure{'' if figures == 1 else 's'}: the "
        f"paper's {sum(written.verdicts.values())} claims, {tally}"
    )
    return 0


def cmd_report(args: argparse.Namespace) -> int:
    from robofarm.analysis import format_run_ids, parse_run_ids, write_report

    if args.reproduction:
        return cmd_reproduction(args)

    run_ids = None if args.runs is None else parse_run_ids(args.runs)
    by = None if args.by is None else [key.strip() for key in args.by.split(",") if key.strip()]
    report = write_report(
        url=args.db,
        out=args.out,
        run_ids=run_ids,
        study_id=args.study,
        by=by,
        band=args.band,
        force=args.force,
    )
    figures = sum(
        1 for p in report.files if p.suffix == ".svg" and p.name not in ("figure.svg", "budget.svg")
    )
    line = (
        f"wrote {report.out / 'summary.md'}, generations.csv, {figures} "
        f"SVG figures and the paper's four panels as figure.pdf, .png and .svg: "
        f"{report.runs} runs in {report.conditions} conditions"
    )
    if any(p.name == "posthoc.csv" for p in report.files):
        line += "; the paper's Table 1 (post-hoc learning) in summary.md and posthoc.csv"
    if any(p.name == "budget.svg" for p in report.files):
        line += "; the learning-budget study in summary.md and budget.pdf, .png and .svg"
    if report.in_progress:
        line += f" (still in progress: {format_run_ids(report.in_progress)})"
    if report.robots is not None:
        line += f"; the best robots at 0, 10 and 100 % of the search in {report.robots.name}"
    print(line)
    if report.robots_note is not None:
        sys.stderr.write(f"robofarm report: robots.png not drawn: {report.robots_note}\n")
    return 0


def add_parsers(sub: Subparsers) -> None:
    """``recheck`` and ``report``."""
    from robofarm.worker.presets import PRESETS

    presets = sorted(PRESETS)
    check = sub.add_parser(
        "recheck",
        help="run a run's best robots again with their learned controllers: under its own "
        "physics (must give the recorded fitness back) and under a reference preset",
    )
    check.add_argument("run", type=positive_int, help="run id")
    check.add_argument("--top", type=positive_int, default=10, help="how many (default 10)")
    check.add_argument(
        "--preset",
        choices=presets,
        default="paper",
        help="the reference physics (default %(default)s)",
    )
    check.add_argument("--json", action="store_true", help="print one JSON object")
    add_db(check)
    check.set_defaults(func=cmd_recheck)

    report = sub.add_parser(
        "report", help="compare the runs' conditions: summary.md, generations.csv, SVG figures"
    )
    report.add_argument("--runs", help="run ids like 1,2,5-9 (default: every run)")
    report.add_argument("--study", type=positive_int, help="a study's runs (with --runs: of it)")
    report.add_argument(
        "--by",
        metavar="KEY[,KEY]",
        help="config keys that make the conditions (default: the studies' factors, else "
        "the keys that differ, budget keys aside)",
    )
    report.add_argument(
        "--band",
        choices=["std", "ci"],
        default="std",
        help="the figure's spread: standard deviation (the paper's; default %(default)s) or "
        "95 %% CI",
    )
    report.add_argument("--out", default="report", help="directory to write (default report/)")
    report.add_argument(
        "--force",
        action="store_true",
        help="write into a non-empty --out (only the report's own files are replaced)",
    )
    report.add_argument(
        "--reproduction",
        action="store_true",
        help="instead of the report, test the paper's claims on --study: reproduction.md "
        "and its figures in --out (docs/reproduction.md is written so)",
    )
    add_db(report)
    report.set_defaults(func=cmd_report)
