"""Command line: ``ddg-shell demo`` and ``ddg-shell validate [SUITE] [--level quick|full] [--out DIR]``.

Validation suites live in the source tree's ``validation/`` folder (one
module per thesis chapter, each exposing ``run(level, out_dir) -> bool``);
they are found next to the installed package of an editable install.
"""

from __future__ import annotations

import argparse
import importlib.util
import logging
import sys
import time
from pathlib import Path

# suite name -> module file in validation/
SUITES = {
    "ch2": "ch2_verification.py",
    "ch3": "ch3_photoactive.py",
    "ch4": "ch4_tape_spring.py",
    "ch6": "ch6_neb.py",
    "stability": "stability.py",
}


def _validation_dir() -> Path:
    return Path(__file__).resolve().parents[2] / "validation"


def _load_suite(name: str):
    path = _validation_dir() / SUITES[name]
    if not path.exists():
        raise SystemExit(f"validation suite {name!r} not found at {path}; the suites ship with the source "
                         "tree: clone the repository and install it with `pip install -e .`")
    spec = importlib.util.spec_from_file_location(f"ddg_validation_{name}", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses and pickling look the module up by name
    spec.loader.exec_module(module)
    return module


def _cmd_demo(args) -> int:
    from .problems import cantilever_demo

    out = cantilever_demo(h=args.h)
    return 0 if out["converged"] and out["rel_error"] < 0.02 else 1


def _cmd_validate(args) -> int:
    level = "quick" if args.quick else args.level
    available = [name for name, module in SUITES.items() if (_validation_dir() / module).exists()]
    names = available if args.suite in (None, "all") else [args.suite]
    for name in names:
        if name not in SUITES:
            raise SystemExit(f"unknown suite {name!r}; available: {', '.join(SUITES)}")
    ok = True
    for name in names:
        t0 = time.perf_counter()
        print(f"== validate {name} (level {level}) -> {Path(args.out) / name}")
        passed = _load_suite(name).run(level=level, out_dir=Path(args.out))
        print(f"== {name}: {'PASS' if passed else 'FAIL'} in {time.perf_counter() - t0:.1f} s")
        ok &= bool(passed)
    return 0 if ok else 1


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="ddg-shell", description="Discrete Kirchhoff-Love shells")
    parser.add_argument("-v", "--verbose", action="store_true",
                        help="log solver progress (every Newton iteration and continuation step)")
    sub = parser.add_subparsers(dest="command", required=True)
    demo = sub.add_parser("demo", help="solve the spec's cantilever on a small mesh and compare with Euler-Bernoulli")
    demo.add_argument("--h", type=float, default=0.25, help="target edge length (default 0.25: ~250 vertices)")
    demo.set_defaults(func=_cmd_demo)
    val = sub.add_parser("validate", help="run validation suites and write their reports")
    val.add_argument("suite", nargs="?", default=None, help=f"one of {', '.join(SUITES)} or 'all' (default all)")
    val.add_argument("--level", choices=("quick", "full"), default="quick")
    val.add_argument("--quick", action="store_true", help="same as --level quick")
    val.add_argument("--out", default="reports", help="report folder (default ./reports)")
    val.set_defaults(func=_cmd_validate)
    args = parser.parse_args(argv)
    if args.verbose:
        logging.basicConfig(level=logging.DEBUG, format="%(asctime)s %(name)s: %(message)s")
        for noisy in ("numba", "matplotlib", "PIL"):
            logging.getLogger(noisy).setLevel(logging.WARNING)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
