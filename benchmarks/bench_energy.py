"""Assembly throughput of the shell energy: energy, +gradient, +Hessian per face.

Usage: python benchmarks/bench_energy.py [--sizes 2000 20000 200000]

Prints CPU seconds and microseconds per face (best of repeats) and the peak
resident memory of the process (the sizes run in increasing order) on a curved,
randomly perturbed cylindrical patch, the first Hessian call (which builds
the sparsity pattern) separately from repeat calls, and the ratio to a
single-threaded C++ implementation of the same formulation on this machine
(0.13 / 1.0 / 23 us per face at 20k faces, from the issue).
"""

from __future__ import annotations

import argparse
import resource
import time

import numpy as np

import ddg_shell as ds

CPP_US_PER_FACE = {"energy": 0.13, "energy+grad": 1.0, "energy+grad+hess": 23.0}


def best_time(fun, repeats):
    """Best process CPU time over repeats (the kernels are single-threaded, so CPU time is the
    uncontended run time even when other processes share the cores)."""
    best = np.inf
    for _ in range(repeats):
        t0 = time.process_time()
        fun()
        best = min(best, time.process_time() - t0)
    return best


def mesh_with_faces(n_faces):
    # cylindrical patch of aspect 1: faces ~ 2 (A / h^2) * 1.15
    R, angle, L = 1.0, np.pi / 2, np.pi / 2
    h = np.sqrt(2.3 * R * angle * L / n_faces)
    return ds.mesh.cylindrical_patch(R, angle, L, h)


def main(argv=None):
    parser = argparse.ArgumentParser()
    parser.add_argument("--sizes", type=int, nargs="+", default=[2000, 20000, 200000])
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args(argv)
    mat = ds.Material(E=1.0, nu=0.3, thickness=0.01)
    print(f"{'faces':>8} {'mode':>18} {'seconds':>9} {'us/face':>8} {'C++ us/face':>11} {'C++/ours':>8}")
    for n in args.sizes:
        mesh = mesh_with_faces(n)
        shell = ds.ShellEnergy(mesh, mat)
        x = mesh.X + 1e-3 * np.random.default_rng(0).standard_normal(mesh.X.shape)
        F = mesh.n_faces
        t0 = time.process_time()
        shell.evaluate(x, 2)
        first = time.process_time() - t0
        for name, order in (("energy", 0), ("energy+grad", 1), ("energy+grad+hess", 2)):
            t = best_time(lambda: shell.evaluate(x, order), args.repeats)
            cpp = CPP_US_PER_FACE[name]
            print(f"{F:8d} {name:>18} {t:9.4f} {1e6 * t / F:8.3f} {cpp:11.2f} {cpp / (1e6 * t / F):8.2f}")
        print(f"{F:8d} {'first hess call':>18} {first:9.4f} {1e6 * first / F:8.3f}   (includes pattern build)")
        peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20  # KiB -> GiB; sizes run in increasing order
        print(f"{F:8d} {'peak memory':>18} {peak:9.2f} GiB (process, so far)")


if __name__ == "__main__":
    main()
