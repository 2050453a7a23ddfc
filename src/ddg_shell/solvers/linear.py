"""Linear solvers for the reduced Newton system ``K dq = rhs`` behind one interface.

``LinearSolver.solve(K, rhs)`` returns ``(dq, info)`` where ``info`` is a dict
with at least ``"residual"`` (relative residual ``|K dq - rhs| / |rhs|``) and,
where the factorization tells, ``"negative_pivots"`` (the number of negative
eigenvalues of K by Sylvester's law of inertia).

* ``DirectSolver`` (default): SciPy SuperLU with a symmetric fill-reducing
  ordering (minimum degree on A^T + A) and diagonal pivoting preferred, so
  that when no off-diagonal pivot was needed the signs of U's diagonal give
  K's inertia.  Works for indefinite K.
* ``PardisoSolver``: Intel MKL PARDISO through ``pypardiso`` (extra ``[fast]``),
  symmetric-indefinite factorization (``mtype = -2``) of the upper triangle,
  2-5x faster than SuperLU on shell Hessians of ~40k DOFs (measured in
  ``benchmarks/``); it reports the inertia (``iparm[22]``).  ``AutoSolver``
  (the default) uses it above 10k DOFs when installed, SuperLU below.
* ``AMGCGSolver``: pyamg smoothed-aggregation preconditioned CG for large SPD
  systems (optional dependency ``pyamg``).  CG needs SPD matrices; for an
  indefinite K it reports failure (``info["converged"] = False``) and the
  Newton solver falls back to its shifted system.

Measured and rejected: CG preconditioned by the previous Newton iteration's
factorization (a frozen factor).  On the 12k-vertex cantilever a PARDISO
solve with a stored factor costs about a third of a factorization and CG
needed 9-25 iterations per Newton step: 6x slower than refactoring.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from ..errors import optional_import


class LinearSolver:
    """Interface: ``solve(K, rhs) -> (x, info)``."""

    name = "abstract"

    def solve(self, K: sp.spmatrix, rhs: np.ndarray):
        raise NotImplementedError


def _relative_residual(K, x, rhs) -> float:
    nr = np.linalg.norm(rhs)
    return float(np.linalg.norm(K @ x - rhs) / nr) if nr > 0 else 0.0


class DirectSolver(LinearSolver):
    """SciPy SuperLU (always available).  ``refine`` steps of iterative refinement if the residual is poor."""

    name = "superlu"

    def __init__(self, refine: int = 2, refine_tol: float = 1e-10):
        self.refine = refine
        self.refine_tol = refine_tol

    def factorize(self, K):
        return spla.splu(
            sp.csc_matrix(K), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.01,
            options={"SymmetricMode": True},
        )

    def solve(self, K, rhs):
        info = {"solver": self.name}
        try:
            lu = self.factorize(K)
        except RuntimeError as err:  # exactly singular
            info.update(converged=False, error=str(err), residual=np.inf)
            return np.full_like(rhs, np.nan), info
        x = lu.solve(rhs)
        res = _relative_residual(K, x, rhs)
        for _ in range(self.refine):
            if not res > self.refine_tol:
                break
            x = x + lu.solve(rhs - K @ x)
            res = _relative_residual(K, x, rhs)
        info["residual"] = res
        info["converged"] = bool(np.all(np.isfinite(x)))
        if np.array_equal(lu.perm_r, lu.perm_c):
            info["negative_pivots"] = int(np.count_nonzero(lu.U.diagonal() < 0))
        return x, info


class PardisoSolver(LinearSolver):
    """MKL PARDISO, real symmetric indefinite (Bunch-Kaufman pivoting), with iterative refinement.

    The symbolic analysis (fill-reducing ordering) is kept while the sparsity
    pattern of the matrix stays the same, as it does between Newton
    iterations: a repeat call runs only the numerical factorization and the
    solve (PARDISO phase 23 instead of 13; at 36k DOFs this saves the
    analysis, about 35 % of a solve).  The factor is held until the pattern
    changes or the solver is released (``release``, or garbage collection).
    """

    name = "pardiso"

    def __init__(self):
        pypardiso = optional_import("pypardiso", "fast", "the PARDISO linear solver (linear_solver=\"pardiso\")")
        self._solver = pypardiso.PyPardisoSolver(mtype=-2)
        self._solver.set_statistical_info_off()
        self._pattern = None  # (indptr, indices) of the analysed upper triangle

    def solve(self, K, rhs):
        upper = sp.triu(sp.csr_matrix(K), format="csr")
        upper.sort_indices()
        same = self._pattern is not None and np.array_equal(upper.indptr, self._pattern[0]) and \
            np.array_equal(upper.indices, self._pattern[1])
        self._solver._check_A(upper)
        self._solver.set_phase(23 if same else 13)
        b = np.asfortranarray(np.asarray(rhs, dtype=np.float64))
        x = np.ascontiguousarray(self._solver._call_pardiso(upper, b))
        self._pattern = (upper.indptr.copy(), upper.indices.copy())
        info = {"solver": self.name, "residual": _relative_residual(K, x, rhs),
                "negative_pivots": int(self._solver.iparm[22]),
                "converged": bool(np.all(np.isfinite(x))), "analysis_reused": same}
        return x, info

    def release(self) -> None:
        """Free PARDISO's memory (factor and analysis); the next solve starts afresh."""
        if self._pattern is not None:
            self._solver.free_memory(everything=True)
            self._pattern = None

    def __del__(self):
        try:
            self.release()
        except Exception:  # interpreter shutdown: MKL may already be gone
            pass


def pardiso_available() -> bool:
    try:
        import pypardiso  # noqa: F401
    except ImportError:
        return False
    return True


class AMGCGSolver(LinearSolver):
    """CG preconditioned by pyamg smoothed aggregation, with rigid-body-like near-null space.

    Parameters
    ----------
    tol : relative residual target.
    maxiter : CG iteration cap.
    """

    name = "amg-cg"

    def __init__(self, tol: float = 1e-10, maxiter: int = 2000):
        self.tol = tol
        self.maxiter = maxiter

    def solve(self, K, rhs):
        pyamg = optional_import("pyamg", "amg", "the AMG-CG linear solver (linear_solver=\"amg\")")
        K = sp.csr_matrix(K)
        n = K.shape[0]
        # near-null space: the three translations in vertex-major layout (when n is a multiple of 3)
        B = np.kron(np.ones((n // 3, 1)), np.eye(3)) if n % 3 == 0 else np.ones((n, 1))
        ml = pyamg.smoothed_aggregation_solver(K, B=B, strength="symmetric", max_coarse=500)
        residuals = []
        x, flag = spla.cg(K, rhs, rtol=self.tol, maxiter=self.maxiter, M=ml.aspreconditioner(),
                          callback=lambda xk: residuals.append(1))
        res = _relative_residual(K, x, rhs)
        return x, {"solver": self.name, "residual": res, "iterations": len(residuals),
                   "converged": flag == 0 and bool(np.all(np.isfinite(x)))}


class AutoSolver(LinearSolver):
    """SuperLU below ``threshold`` unknowns, PARDISO above (when installed).

    Measured on this 2-core machine (benchmarks/bench_linear.py, loaded by
    other jobs): at ~10k DOFs SuperLU and PARDISO are within 2x of each other
    either way (cantilever 0.36 vs 0.57 s, plate 0.78 vs 0.37 s) and PARDISO's
    threads cost the most when the cores are oversubscribed (5x slower than
    SuperLU on 2.5k DOFs); at ~40k DOFs PARDISO is 1.7x (cantilever), 3.5x
    (plate) and 5.3x (pinched cylinder) faster.  pyamg-CG is 10-100x slower on
    these thin-shell Hessians (hundreds of iterations) and is never the default.
    """

    name = "auto"

    def __init__(self, threshold: int = 10000):
        self.threshold = threshold
        self._direct = DirectSolver()
        self._pardiso = None

    def solve(self, K, rhs):
        if K.shape[0] < self.threshold or not pardiso_available():
            return self._direct.solve(K, rhs)
        if self._pardiso is None:
            self._pardiso = PardisoSolver()
        return self._pardiso.solve(K, rhs)


def get_linear_solver(solver=None) -> LinearSolver:
    """Pick a backend.

    ``None``/"auto": SuperLU for small systems, PARDISO above 10k DOFs when ``pypardiso``
    is installed (``AutoSolver``);
    "direct"/"superlu": SuperLU; "pardiso"; "amg"/"amg-cg": pyamg CG; or a LinearSolver instance.
    """
    if isinstance(solver, LinearSolver):
        return solver
    if solver in (None, "auto"):
        return AutoSolver()
    if solver in ("direct", "superlu"):
        return DirectSolver()
    if solver == "pardiso":
        return PardisoSolver()
    if solver in ("amg", "amg-cg"):
        return AMGCGSolver()
    raise ValueError(f"unknown linear solver {solver!r}; use 'auto', 'superlu', 'pardiso', 'amg' "
                     "or a LinearSolver")
