"""Command line: ``ddg-shell demo``, ``ddg-shell validate [SUITE] [--level quick|full] [--out DIR]``, ``ddg-shell view``.

Validation suites are the modules of ``ddg_shell.validation`` (one per
thesis chapter, each exposing ``run(level, out_dir) -> SuiteResult``);
``validate`` runs them and writes the summary ``DIR/index.md`` (``post.index``).
They ship inside the package, so an installed wheel runs them too.

Input errors (a missing file, an unknown suite or field, a bad option value,
a mesh size that would make too many triangles) print one line
``ddg-shell: error: ...`` to stderr and exit with status 2, without a
traceback; a failed validation check exits with status 1.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from .errors import DDGShellError


class UsageError(Exception):
    """Bad command-line input: reported as one line on stderr, exit status 2."""


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (``prog: error: message``, exit 2) instead of usage + message."""

    def error(self, message):
        raise UsageError(f"{message} (see {self.prog} --help)")


@dataclass(frozen=True)
class Suite:
    """A validation suite: its module in ``ddg_shell.validation`` and rough run times (s) per level on 2 cores.

    Quick times measured on this machine on 2026-12-17 at load 2-4 (reports/quick/index.md); full times from the
    chapters' reports (ch4 and ch5 full runs were split over background processes).  ch3's full
    level has not been run end to end: its first sweep (flat disc, I = 0 -> 1, 12.7k vertices) alone
    took over 30 minutes on a shared core, so its figure is a lower estimate.
    """

    module: str
    quick_s: float
    full_s: float


SUITES = {
    "ch2": Suite("ch2_verification", 60, 3600),
    "ch3": Suite("ch3_photoactive", 1110, 14400),
    "ch4": Suite("ch4_tape_spring", 90, 7200),
    "ch5": Suite("ch5_topopt", 230, 7200),
    "ch6": Suite("ch6_neb", 140, 3600),
    "stability": Suite("stability", 20, 900),
    "dynamics": Suite("dynamics", 120, 1800),
}


def _load_suite(name: str):
    return importlib.import_module(f"ddg_shell.validation.{SUITES[name].module}")


def _cmd_demo(args) -> int:
    from .problems import cantilever_demo

    out = cantilever_demo(h=args.h)
    return 0 if out["converged"] and out["rel_error"] < 0.02 else 1


def _cmd_validate(args) -> int:
    from .post.index import collect, write_index

    level = "quick" if args.quick else args.level
    names = list(SUITES) if args.suite in (None, "all") else [args.suite]
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out {out}: exists and is not a folder")
    estimate = sum(getattr(SUITES[n], f"{level}_s") for n in names)
    print(f"== ddg-shell validate: {', '.join(names)} at level {level}, roughly {_duration(estimate)} on 2 cores; "
          f"reports in {out}")
    t_start, ok = time.perf_counter(), True
    for k, name in enumerate(names, 1):
        t0 = time.perf_counter()
        print(f"== [{k}/{len(names)}] {name} (level {level}) -> {out / name}", flush=True)
        result = _load_suite(name).run(level=level, out_dir=out)
        for check in result.checks:
            print(f"   {check.verdict:7s} {name}: {check.name}: {check.measured}", flush=True)
        print(f"== {name}: {'PASS' if result else 'FAIL'} in {time.perf_counter() - t0:.1f} s", flush=True)
        result.save(out / name / "result.json", level)
        ok &= bool(result)
        write_index(out, *collect(out, SUITES), time.perf_counter() - t_start)  # readable while it runs
    total = time.perf_counter() - t_start
    write_index(out, *collect(out, SUITES), total if args.suite in (None, "all") else None)
    print(f"== total {total:.0f} s: {'all suites pass' if ok else 'SOME CHECKS FAILED'}; summary in {out / 'index.md'}")
    return 0 if ok else 1


def _duration(seconds: float) -> str:
    return f"{seconds / 60:.0f} minutes" if seconds < 5400 else f"{seconds / 3600:.1f} hours"


def _cmd_view(args) -> int:
    from .post.view import render_vtu

    if not Path(args.file).is_file():
        raise UsageError(f"{args.file}: no such file")
    try:
        out = render_vtu(args.file, args.png, field=args.field)
    except (ValueError, OSError) as err:  # unreadable file, no triangles, unknown field, unwritable PNG
        raise UsageError(str(err)) from None
    print(f"wrote {out}")
    return 0


def _edge_length(text: str) -> float:
    """``--h`` of the demo: a mesh size in (0, 1] (the demo strip is 1 wide)."""
    try:
        h = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not 0 < h <= 1:
        raise argparse.ArgumentTypeError(f"must lie in (0, 1] (the demo strip is 10 x 1); got {text}")
    return h


def main(argv=None) -> int:
    """Run the command line ``argv`` (default ``sys.argv[1:]``); returns the exit status (0 ok, 1 failed, 2 bad input)."""
    try:
        return _main(argv)
    except (UsageError, DDGShellError) as err:
        print(f"ddg-shell: error: {err}", file=sys.stderr)
        return 2


def _main(argv) -> int:
    parser = _Parser(prog="ddg-shell", description="Discrete Kirchhoff-Love shells")
    parser.add_argument("-v", "--verbose", action="store_true",
                        help="log solver progress (every Newton iteration and continuation step)")
    sub = parser.add_subparsers(dest="command", required=True)
    demo = sub.add_parser("demo", help="solve the spec's cantilever on a small mesh and compare with Euler-Bernoulli")
    demo.add_argument("--h", type=_edge_length, default=0.25,
                      help="target edge length in (0, 1] (default 0.25: ~250 vertices)")
    demo.set_defaults(func=_cmd_demo)
    val = sub.add_parser("validate", help="run validation suites and write their reports")
    val.add_argument("suite", nargs="?", default=None, choices=[*SUITES, "all"],
                     help=f"one of {', '.join(SUITES)} or 'all' (default all)")
    val.add_argument("--level", choices=("quick", "full"), default="quick")
    val.add_argument("--quick", action="store_true", help="same as --level quick")
    val.add_argument("--out", default="reports", help="report folder (default ./reports)")
    val.set_defaults(func=_cmd_validate)
    view = sub.add_parser("view", help="render a VTU file (a deformed state) to PNG with matplotlib")
    view.add_argument("file", help="a .vtu file written by ddg_shell (or any triangle-mesh VTU)")
    view.add_argument("--png", default=None, help="output PNG (default: FILE with .png)")
    view.add_argument("--field", default=None, help="cell or point field to colour by (default: the first cell field)")
    view.set_defaults(func=_cmd_view)
    args = parser.parse_args(argv)
    if args.verbose:
        logging.basicConfig(level=logging.DEBUG, format="%(asctime)s %(name)s: %(message)s")
        for noisy in ("numba", "matplotlib", "PIL"):
            logging.getLogger(noisy).setLevel(logging.WARNING)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
