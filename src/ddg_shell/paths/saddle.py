"""Saddle certification and refinement at a climbing image.

* ``bottom_spectrum(K, k)``: the k algebraically smallest eigenvalues of a
  sparse symmetric matrix and its number of negative eigenvalues (inertia of
  an LDL^T factorization, Sylvester's law).  Shift-invert Lanczos about
  ``-s``, with ``s > 0`` grown until ``K + s I`` has no negative pivot, so
  every eigenvalue lies above the shift and the k nearest to it are the k
  lowest, however negative the lowest one is.
* ``certify_saddle(problem, q)``: ``|grad E|``, lowest Hessian eigenvalues
  and the Morse index; index 1 means a first-order saddle.
* ``refine_saddle(problem, q)``: Levenberg-Marquardt on ``|grad E|^2`` with
  the unshifted Hessian; it becomes Newton on ``grad E = 0`` near the
  stationary point the climbing image approximates, and converges there
  quadratically whatever the point's index.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from ..solvers.linear import get_linear_solver, pardiso_available

DENSE_LIMIT = 1500  # dense eigh below this size


def negative_eigenvalue_count(K: sp.spmatrix, linear_solver=None) -> int | None:
    """Number of negative eigenvalues of symmetric K from a factorization's inertia (None if unknown).

    Default solver: PARDISO (Bunch-Kaufman LDL^T, always reports its inertia)
    when installed, else SuperLU (reports it only without off-diagonal pivots).
    """
    if linear_solver is None:
        linear_solver = "pardiso" if pardiso_available() else "superlu"
    _, info = get_linear_solver(linear_solver).solve(sp.csr_matrix(K), np.ones(K.shape[0]))
    return info.get("negative_pivots")


def bottom_spectrum(K: sp.spmatrix, k: int = 6, linear_solver=None):
    """``(eigenvalues, n_negative)``: the k lowest eigenvalues of symmetric K (ascending) and its inertia count.

    ``n_negative`` is the factorization's negative-pivot count (or, for a
    dense solve, the count of negative eigenvalues).
    """
    K = sp.csr_matrix(K)
    n = K.shape[0]
    k = min(k, n)
    if n <= DENSE_LIMIT:
        w = np.linalg.eigvalsh(K.toarray())
        return w[:k], int(np.count_nonzero(w < 0))
    n_negative = negative_eigenvalue_count(K, linear_solver)
    if n_negative is None:  # this factorization does not report its inertia: plain Lanczos
        w = np.sort(spla.eigsh(K, k=k, which="SA", return_eigenvectors=False))
        return w, int(np.count_nonzero(w < 0))
    eye = sp.identity(n, format="csr")
    scale = float(np.abs(K.diagonal()).mean()) or 1.0
    shift = 1e-6 * scale
    while (count := negative_eigenvalue_count(K + shift * eye, linear_solver)) != 0:
        shift *= 4.0
        if count is None or shift > 1e3 * scale:
            raise RuntimeError("could not find a shift below the spectrum")
    w = spla.eigsh(K, k=k, sigma=-shift, which="LM", return_eigenvectors=False)
    return np.sort(w), n_negative


@dataclass
class SaddleCertificate:
    """Stationarity and Morse index at a point.

    Attributes
    ----------
    gradient_norm : |grad E| (force units).
    eigenvalues : lowest Hessian eigenvalues, ascending (force / length).
    n_negative : number of negative Hessian eigenvalues.
    energy : E at the point.
    subspace_eigenvalues, subspace_n_negative : the same for the Hessian
        restricted to a subspace (``B^T H B``, e.g. symmetric fields), when one was given.
    """

    gradient_norm: float
    eigenvalues: np.ndarray
    n_negative: int
    energy: float
    subspace_eigenvalues: np.ndarray | None = None
    subspace_n_negative: int | None = None

    @property
    def index1(self) -> bool:
        """Exactly one negative eigenvalue: a first-order saddle."""
        return self.n_negative == 1

    def describe(self) -> str:
        kind = "index-1 saddle" if self.index1 else f"index {self.n_negative} (NOT an index-1 saddle)"
        eigs = ", ".join(f"{w:.3e}" for w in self.eigenvalues[:4])
        text = f"{kind}: |grad E| = {self.gradient_norm:.2e}, lowest eigenvalues [{eigs}]"
        if self.subspace_n_negative is not None:
            text += f"; index {self.subspace_n_negative} within the subspace"
        return text


def certify_saddle(problem, q, n_eigs: int = 6, basis: sp.spmatrix | None = None,
                   linear_solver=None) -> SaddleCertificate:
    """Gradient norm, lowest eigenvalues and Morse index of ``problem.hessian(q)``.

    ``basis`` (n, m), optional, orthonormal columns spanning a subspace
    (e.g. ``cap_eversion.cyclic_basis``): the index of ``B^T H B`` is also
    reported (dense when m <= 1500).
    """
    q = np.asarray(q, dtype=np.float64)
    H = sp.csr_matrix(problem.hessian(q))
    w, n_negative = bottom_spectrum(H, n_eigs, linear_solver)
    cert = SaddleCertificate(float(np.linalg.norm(problem.gradient(q))), w, int(n_negative),
                             float(problem.energy(q)))
    if basis is not None:
        B = sp.csr_matrix(basis)
        cert.subspace_eigenvalues, cert.subspace_n_negative = bottom_spectrum(B.T @ H @ B, n_eigs, linear_solver)
    return cert


@dataclass
class RefineResult:
    """Outcome of ``refine_saddle``: refined unknowns, energies before/after, residual history."""

    q: np.ndarray
    energy_before: float
    energy_after: float
    residuals: list
    converged: bool

    @property
    def energy_change(self) -> float:
        return self.energy_after - self.energy_before


def refine_saddle(problem, q, *, tol: float = 1e-10, max_iter: int = 12, linear_solver=None) -> RefineResult:
    """Newton-type iterations on ``grad E(q) = 0`` from ``q`` (a climbing image), minimizing ``|grad E|^2``.

    Levenberg-Marquardt on ``1/2 |g|^2``: ``(H^2 + mu I) d = -H g`` with the
    unshifted Hessian H; ``mu`` shrinks tenfold after a step that lowers
    ``|g|`` and grows tenfold (up to 12 times per iteration) otherwise, so
    the iteration turns into plain Newton ``d = -H^-1 g`` (quadratic
    convergence) near a nondegenerate stationary point of any index.
    ``tol`` is on ``|grad E|`` (force units).
    """
    lin = get_linear_solver(linear_solver)
    q = np.array(q, dtype=np.float64)
    e0 = float(problem.energy(q))
    g = problem.gradient(q)
    residuals = [float(np.linalg.norm(g))]
    mu = None
    for _ in range(max_iter):
        if residuals[-1] <= tol:
            break
        H = sp.csr_matrix(problem.hessian(q))
        HH, Hg = (H @ H).tocsr(), H @ g
        eye = sp.identity(H.shape[0], format="csr")
        mu = 1e-8 * float(np.mean(H.diagonal() ** 2)) if mu is None else mu
        improved = False
        for _ in range(12):
            d, _ = lin.solve(HH + mu * eye, -Hg)
            g_try = problem.gradient(q + d)
            if np.all(np.isfinite(g_try)) and np.linalg.norm(g_try) < residuals[-1]:
                improved = True
                break
            mu *= 10.0
        if not improved:
            break
        q, g = q + d, g_try
        residuals.append(float(np.linalg.norm(g)))
        mu = mu / 10.0
    return RefineResult(q, e0, float(problem.energy(q)), residuals, residuals[-1] <= tol)
