"""Linear solvers on reduced shell Hessians: time and accuracy per backend and size.

Usage: python benchmarks/bench_linear.py [--sizes 10000 40000 160000] [--cases cantilever plate cylinder]

For each case (the spec's cantilever: thin and bending dominated; the clamped
plate; the pinched cylinder) and each target DOF count, the reduced Hessian
at a slightly deformed state is solved by every available backend: SciPy
SuperLU (minimum-degree ordering on A^T + A), MKL PARDISO (pypardiso,
symmetric indefinite), and pyamg smoothed aggregation + CG to 1e-10 (with the
iteration count).  UMFPACK (scikit-umfpack) and CHOLMOD (scikit-sparse) do not
build on this machine (no SuiteSparse headers), so they are reported as
unavailable.  Times are wall seconds; ratios are relative to SuperLU in the
same run.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from ddg_shell import problems
from ddg_shell.solvers import ReducedProblem
from ddg_shell.solvers.linear import AMGCGSolver, DirectSolver, PardisoSolver, pardiso_available

# mesh size h giving roughly n DOFs: n ~ 3 * c / h^2
_AREA = {"cantilever": 10.0 * 1.0, "plate": np.pi, "cylinder": 2 * np.pi * 300.0 * 600.0}
_BUILD = {"cantilever": problems.cantilever, "plate": problems.clamped_plate, "cylinder": problems.pinched_cylinder}


def reduced_system(case: str, n_dofs: int):
    h = np.sqrt(3 * 1.15 * _AREA[case] / n_dofs)
    problem = _BUILD[case](h)
    reduced = ReducedProblem(problem.forms, problem.constraints)
    q = reduced.unknowns(problem.mesh.X)
    rng = np.random.default_rng(0)
    q = q + 1e-6 * np.sqrt(_AREA[case]) * rng.standard_normal(q.shape)
    K = reduced.hessian(q)
    return K, reduced.gradient(q), problem.mesh.n_vertices


def backends():
    out = [("superlu", DirectSolver())]
    if pardiso_available():
        out.append(("pardiso", PardisoSolver()))
    out.append(("amg-cg", AMGCGSolver(tol=1e-10, maxiter=3000)))
    return out


def main(argv=None):
    parser = argparse.ArgumentParser()
    parser.add_argument("--sizes", type=int, nargs="+", default=[10000, 40000, 160000])
    parser.add_argument("--cases", nargs="+", default=["cantilever", "plate", "cylinder"])
    args = parser.parse_args(argv)
    print("UMFPACK (scikit-umfpack) and CHOLMOD (scikit-sparse): not installable here (no SuiteSparse headers)")
    print(f"{'case':>10} {'dofs':>8} {'nnz':>9} {'backend':>8} {'seconds':>8} {'vs SuperLU':>10} "
          f"{'rel. residual':>13} {'its':>5}")
    for case in args.cases:
        for n in args.sizes:
            K, rhs, _ = reduced_system(case, n)
            base = None
            for name, solver in backends():
                t0 = time.perf_counter()
                _, info = solver.solve(K, -rhs)
                t = time.perf_counter() - t0
                base = t if base is None else base
                print(f"{case:>10} {K.shape[0]:8d} {K.nnz:9d} {name:>8} {t:8.2f} {base / t:10.2f} "
                      f"{info['residual']:13.1e} {info.get('iterations', ''):>5}")


if __name__ == "__main__":
    main()
