"""Assembly throughput of the shell energy: energy, +gradient, +Hessian per face.

Usage: python benchmarks/bench_energy.py [--sizes 2000 20000 200000] [--law mooney_rivlin]
       [--compare-fused REV]

Prints CPU seconds and microseconds per face (best of repeats) and the peak
resident memory of the process (the sizes run in increasing order) on a curved,
randomly perturbed cylindrical patch, the first Hessian call (which builds
the sparsity pattern) separately from repeat calls, and the ratio to an
external measurement of the C++ library libshell (evouga/libshell commit
6072d9e, g++ -O3 -march=native, one thread, this machine, 200k faces, issue 20):
0.20 / 0.75 / 14.8 us per face for E / E+g / E+g+H, plus 7.5 us per face for
Eigen's ``setFromTriplets`` to get a sparse matrix (ours returns one, so the
Hessian ratio is given against both).

``--law NAME`` times a density of ``ddg_shell.shell`` (e.g. a generated one:
``mooney_rivlin``) against the built-in Neo-Hookean, alternating, and prints
the ratio.  ``--compare-fused REV`` times the built-in against the fused
single-kernel implementation of git revision REV (``shell_kernel.py``, which
the form layer replaced in issue 18), alternating, and prints the ratio.
Run both with ``NUMBA_NUM_THREADS=1``.
"""

from __future__ import annotations

import argparse
import importlib.util
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import ddg_shell as ds

LIBSHELL_US_PER_FACE = {"energy": 0.20, "energy+grad": 0.75, "energy+grad+hess": 14.8}  # external, see above
LIBSHELL_SPARSE_BUILD_US = 7.5  # setFromTriplets, us per face


def best_time(fun, repeats):
    """Best process CPU time over repeats (the kernels are single-threaded, so CPU time is the
    uncontended run time even when other processes share the cores)."""
    best = np.inf
    for _ in range(repeats):
        t0 = time.process_time()
        fun()
        best = min(best, time.process_time() - t0)
    return best


def fused_kernel(rev):
    """``shell_kernel`` of the fused implementation at git revision ``rev``, imported from a temporary file."""
    root = Path(__file__).resolve().parents[1]
    source = subprocess.run(["git", "show", f"{rev}:src/ddg_shell/shell_kernel.py"], cwd=root, check=True,
                            capture_output=True, text=True).stdout
    folder = Path(tempfile.gettempdir()) / f"ddg_shell_fused_{rev}"  # a fixed place: numba caches it
    folder.mkdir(exist_ok=True)
    path = folder / "fused_shell_kernel.py"
    source = source.replace("from .materials import", "from ddg_shell.materials import")
    if not path.exists() or path.read_text() != source:
        path.write_text(source)
    spec = importlib.util.spec_from_file_location("fused_shell_kernel", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module.shell_kernel


def fused_evaluator(shell, kernel):
    """``order -> None``: one evaluation of ``shell`` by the fused kernel (same outputs as ``shell.evaluate``)."""
    mesh, mat, pattern = shell.mesh, shell.material, shell.pattern
    empty = np.empty((0, 2)), np.empty((0, 3)), np.empty((0, 18))

    def run(x, order):
        grad = np.zeros((shell.n_vertices, 3))
        data = np.zeros(pattern.nnz if order >= 2 else 0)
        kernel(x, mesh.faces, mesh.opposite_vertex, mesh.adjacent_face, shell._ref_edges, shell.reference_metric,
               shell.ainv, shell.bstar, shell._k_stretch, shell._k_bend, mat.mu, mat.lam, order, grad, data,
               pattern.block_pos, pattern.row_stride, *empty)
        if order >= 2:
            pattern.matrix(data)

    return run


def compare(label, ours, theirs, x, F, repeats):
    """Time ``ours`` and ``theirs`` (``(x, order) -> ...``) alternately per order; print both and the ratio."""
    for name, order in (("energy", 0), ("energy+grad", 1), ("energy+grad+hess", 2)):
        best = [np.inf, np.inf]
        for _ in range(repeats):
            for k, fun in enumerate((ours, theirs)):
                best[k] = min(best[k], best_time(lambda: fun(x, order), 1))
        print(f"{F:8d} {name:>18} {1e6 * best[0] / F:8.3f} {1e6 * best[1] / F:8.3f} {best[0] / best[1]:8.3f}"
              f"   ({label})")


def mesh_with_faces(n_faces):
    # cylindrical patch of aspect 1: faces ~ 2 (A / h^2) * 1.15
    R, angle, L = 1.0, np.pi / 2, np.pi / 2
    h = np.sqrt(2.3 * R * angle * L / n_faces)
    return ds.mesh.cylindrical_patch(R, angle, L, h)


def patch(n, mat):
    """(mesh, built-in shell, perturbed state, faces) of the ~n-face benchmark patch."""
    mesh = mesh_with_faces(n)
    x = mesh.X + 1e-3 * np.random.default_rng(0).standard_normal(mesh.X.shape)
    return mesh, ds.ShellEnergy(mesh, mat), x, mesh.n_faces


def main(argv=None):
    parser = argparse.ArgumentParser()
    parser.add_argument("--sizes", type=int, nargs="+", default=[20000, 200000, 1000000])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--law", help="a density of ddg_shell.shell to compare with the built-in")
    parser.add_argument("--compare-fused", metavar="REV", help="git revision of the fused kernel to compare with")
    args = parser.parse_args(argv)
    mat = ds.Material(E=1.0, nu=0.3, thickness=0.01)
    if args.law or args.compare_fused:
        return main_compare(args, mat)
    print(f"{'faces':>8} {'mode':>18} {'seconds':>9} {'us/face':>8} {'libshell':>8} {'libshell/ours':>13}")
    for n in args.sizes:
        mesh, shell, x, F = patch(n, mat)
        t0 = time.process_time()
        shell.evaluate(x, 2)
        first = time.process_time() - t0
        for name, order in (("energy", 0), ("energy+grad", 1), ("energy+grad+hess", 2)):
            t = best_time(lambda: shell.evaluate(x, order), args.repeats)
            ref, ours = LIBSHELL_US_PER_FACE[name], 1e6 * t / F
            line = f"{F:8d} {name:>18} {t:9.4f} {ours:8.3f} {ref:8.2f} {ref / ours:13.2f}"
            if order == 2:
                line += f"  ({(ref + LIBSHELL_SPARSE_BUILD_US) / ours:.2f} with libshell's sparse build)"
            print(line)
        print(f"{F:8d} {'first hess call':>18} {first:9.4f} {1e6 * first / F:8.3f}   (includes pattern build)")
        peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20  # KiB -> GiB; sizes run in increasing order
        print(f"{F:8d} {'peak memory':>18} {peak:9.2f} GiB (process, so far)")


def main_compare(args, mat):
    """The ``--law`` / ``--compare-fused`` comparisons (us/face: ours, the other, ratio ours / other)."""
    fused = fused_kernel(args.compare_fused) if args.compare_fused else None
    print(f"{'faces':>8} {'mode':>18} {'ours':>8} {'other':>8} {'ratio':>8}")
    for n in args.sizes:
        mesh, builtin, x, F = patch(n, mat)
        if fused is not None:
            old = fused_evaluator(builtin, fused)
            old(x, 2)
            builtin.evaluate(x, 2)
            compare(f"form layer / fused {args.compare_fused}", builtin.evaluate, old, x, F, args.repeats)
        if args.law:
            law = (ds.shell.mooney_rivlin(c10=0.2 * mat.mu, c01=0.3 * mat.mu) if args.law == "mooney_rivlin"
                   else getattr(ds.shell, args.law)())
            other = ds.ShellEnergy(mesh, mat, law=law)
            other.evaluate(x, 2)
            compare(f"{args.law} / neo_hookean", other.evaluate, builtin.evaluate, x, F, args.repeats)


if __name__ == "__main__":
    main()
