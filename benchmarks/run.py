"""Regression guard: one screen of the key speed figures.

Usage: python benchmarks/run.py [--quick]

--quick (under ~2 minutes): assembly throughput at 20k faces, the linear
backends on a 10k-DOF cantilever Hessian, and one Newton solve of the spec's
cantilever at ~3k vertices with its phase split.  Without --quick: the
sizes of the individual benchmarks' defaults.
"""

from __future__ import annotations

import argparse
import platform
import time

import bench_energy
import bench_linear
import bench_newton


def main(argv=None):
    parser = argparse.ArgumentParser()
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args(argv)
    t0 = time.perf_counter()
    print(f"machine: {platform.processor() or platform.machine()}, python {platform.python_version()}")
    print("\n== assembly")
    bench_energy.main(["--sizes", "20000"] if args.quick else [])
    print("\n== linear solvers")
    bench_linear.main(["--sizes", "10000", "--cases", "cantilever"] if args.quick else [])
    print("\n== Newton, cantilever")
    bench_newton.main(["--h", "0.0625"] if args.quick else [])
    print(f"\ntotal {time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
