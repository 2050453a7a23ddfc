"""The energy as a function of the free unknowns ``q`` (``x = x0 + P q``), and stability read-outs.

``ReducedProblem`` is what methods that do not care about shells need (path
finding, optimizers, eigen-analysis): ``energy(q)``, ``gradient(q)``,
``hessian(q)`` on the reduced space, plus the maps between ``q`` and positions.

``lowest_spectrum`` is the one routine for the bottom of a symmetric
matrix's spectrum (stability of equilibria, Morse index of saddles, buckling
modes): the k lowest eigenpairs, the number of negative eigenvalues and which
method certified them, optionally on the complement of a deflated subspace
(a symmetry's zero mode).  It works in the default install: PARDISO's
inertia when ``pypardiso`` is installed, else SuperLU's, else (SuperLU
pivoted off the diagonal) a Cholesky-certified lower bound of the spectrum.
``lowest_eigenvalues`` returns its eigenvalues (and vectors) as arrays.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from ..constraints import ConstraintMap
from .linear import Factor, factorize, pardiso_available


class ReducedProblem:
    """Energy of ``forms`` restricted to the affine space of ``constraints``.

    Parameters
    ----------
    forms : Form
    constraints : as for ``solve`` (None, a constraint, a list or a ConstraintMap).

    The prescribed part ``x0`` is read once at construction; call
    ``refresh()`` after changing a constraint parameter (e.g. an angle).
    """

    def __init__(self, forms, constraints=None):
        self.forms = forms
        self.cmap = ConstraintMap.of(forms.n_vertices, constraints)
        self.refresh()

    def refresh(self):
        """Re-read the prescribed positions from the constraints."""
        self.x0 = self.cmap.x0()

    @property
    def n(self) -> int:
        """Number of free unknowns."""
        return self.cmap.n_q

    def positions(self, q) -> np.ndarray:
        """(N, 3) positions of reduced unknowns q."""
        return self.cmap.positions(q, self.x0)

    def unknowns(self, x) -> np.ndarray:
        """Reduced unknowns closest to positions x."""
        return self.cmap.reduce_positions(x, self.x0)

    def energy(self, q) -> float:
        return self.forms.evaluate(self.positions(q), 0)[0]

    def gradient(self, q) -> np.ndarray:
        return self.cmap.reduce_vector(self.forms.evaluate(self.positions(q), 1)[1])

    def energy_gradient(self, q):
        e, g, _ = self.forms.evaluate(self.positions(q), 1)
        return e, self.cmap.reduce_vector(g)

    def hessian(self, q) -> sp.csr_matrix:
        return self.cmap.reduce_matrix(self.forms.evaluate(self.positions(q), 2)[2])


DENSE_LIMIT = 1500   # dense eigh at or below this size
LDL_LIMIT = 4000     # dense Bunch-Kaufman LDL^T count when no sparse factorization reports the inertia
ZERO_SHIFT = 1e-9    # default first shift and zero threshold, relative to the mean |diagonal|
SHIFT_GROWTH = 8.0   # factor by which a shift that is not below the spectrum is pushed down


@dataclass
class Spectrum:
    """The bottom of the spectrum of a symmetric matrix, with what certifies it.

    Attributes
    ----------
    eigenvalues : (k,) the k algebraically smallest eigenvalues, ascending (units of the matrix).
    vectors : (n, k) orthonormal eigenvectors (None unless asked for); on the
        complement of the deflated subspace when one was given.
    n_negative : number of eigenvalues below ``zero`` (the Morse index), None when not counted.
    zero : the threshold of ``n_negative``: ``-shift * mean|diag K|`` (eigenvalues in
        ``[zero, 0)`` are round-off zeros and are not counted).
    certificate : which method certified the count (or, when not counted, that the
        eigenvalues are the lowest): ``"dense eigh"``, ``"PARDISO inertia"``,
        ``"SuperLU inertia"``, ``"SuperLU Cholesky lower bound"`` (no eigenvalue below the
        shift), ``"LDL^T inertia (scipy.linalg.ldl)"`` or ``"Lanczos lower bound"`` (the
        Lanczos eigenvalues above a Cholesky-certified lower bound).
    shift : the shift of the shift-invert Lanczos (nan for dense).
    n_deflated : dimension of the deflated subspace (0: none).
    """

    eigenvalues: np.ndarray
    vectors: np.ndarray | None
    n_negative: int | None
    zero: float
    certificate: str
    shift: float
    n_deflated: int = 0


@dataclass
class _ShiftedFactor:
    """A factorization of ``K - sigma I`` that certifies ``below``, the number of eigenvalues of K under sigma.

    ``solve(b)``: ``(K - sigma I)^-1 b`` for b (n,) or (n, r) (on the complement
    of a deflated subspace: the inverse of the restricted operator, 0 on the subspace).
    ``factor``: the ``linear.Factor`` behind it (released when the spectrum is done).
    """

    sigma: float
    solve: Callable
    below: int
    method: str
    factor: Factor


# the certificate each factorization gives: PARDISO (Bunch-Kaufman LDL^T) always counts the eigenvalues below
# sigma; SuperLU with diagonal pivoting preferred does when it needed no off-diagonal pivot; unpivoted SuperLU
# with positive pivots is a Cholesky factorization, so sigma is a lower bound of the spectrum (Cholesky's
# backward error is small relative to ``sqrt(a_ii a_jj)`` whatever the pivots, so the test is reliable)
CERTIFICATES = {"pardiso": "PARDISO inertia", "superlu": "SuperLU inertia",
                "superlu-unpivoted": "SuperLU Cholesky lower bound"}


def _certifying_factor(K: sp.csr_matrix, sigma: float, backend: str) -> _ShiftedFactor | None:
    """``K - sigma I`` factored by the first of the backend's factorizations that reports its inertia; None if none.

    PARDISO; or SuperLU, then (when it pivoted off the diagonal or found the
    matrix singular) unpivoted SuperLU.  An indefinite matrix that needs
    off-diagonal pivots certifies nothing without PARDISO.
    """
    for method in ("pardiso",) if backend == "pardiso" else ("superlu", "superlu-unpivoted"):
        try:
            f = factorize(K, method, shift=sigma)
        except RuntimeError:  # exactly singular at this shift
            continue
        if f.inertia is not None:
            return _ShiftedFactor(sigma, f.solve, f.inertia.negative, CERTIFICATES[method], f)
        f.release()
    return None


def _deflated(f: _ShiftedFactor, D: np.ndarray) -> _ShiftedFactor | None:
    """The factor restricted to the complement of span(D) (D (n, m) orthonormal); None if that is singular at sigma.

    Haynsworth's inertia additivity on the bordered matrix ``[[A, D], [D^T, 0]]``
    (``A = K - sigma I``) gives ``below = below(A) + pos(S) - m`` with
    ``S = D^T A^-1 D``; the restricted inverse is
    ``b -> y - Z S^-1 D^T y``, ``y = A^-1 (I - D D^T) b``, ``Z = A^-1 D``.
    """
    Z = np.asarray(f.solve(D)).reshape(D.shape)
    S = 0.5 * (D.T @ Z + Z.T @ D)
    s = np.linalg.eigvalsh(S)
    if np.min(np.abs(s)) <= 1e-12 * np.max(np.abs(s)):
        f.factor.release()
        return None
    S_inv = np.linalg.inv(S)

    def solve(b):
        y = np.asarray(f.solve(b - D @ (D.T @ b))).reshape(np.shape(b))
        return y - Z @ (S_inv @ (D.T @ y))

    return _ShiftedFactor(f.sigma, solve, f.below + int(np.count_nonzero(s > 0)) - D.shape[1], f.method, f.factor)


def _shift_invert(f: _ShiftedFactor, n: int, k: int, tol: float, D: np.ndarray | None):
    """``(w, v)``: the k eigenpairs of K nearest ``f.sigma`` (ascending), by Lanczos on ``(K - sigma I)^-1``.

    On a deflated factor the operator vanishes on span(D), whose eigenvalues
    (infinitely far from sigma) are never among those found.
    """
    op = spla.LinearOperator((n, n), dtype=np.float64, matvec=lambda b: f.solve(np.asarray(b).ravel()))
    start = np.random.default_rng(0).standard_normal(n)  # deterministic: ARPACK's default is random
    if D is not None:
        start -= D @ (D.T @ start)
    nu, v = spla.eigsh(op, k=k, which="LM", tol=tol, maxiter=2000, v0=start)
    w = f.sigma + 1.0 / nu
    order = np.argsort(w)
    return w[order], v[:, order]


def _orthonormal_columns(deflate, n: int) -> np.ndarray | None:
    """Orthonormal basis (n, m) of the span of ``deflate`` ((n,) or (n, m), dense or sparse); None for None."""
    if deflate is None:
        return None
    D = deflate.toarray() if sp.issparse(deflate) else np.asarray(deflate, dtype=np.float64)
    D = D.reshape(n, -1) if D.ndim == 1 and D.shape[0] == n else D
    if D.ndim != 2 or D.shape[0] != n or D.shape[1] == 0 or not np.all(np.isfinite(D)):
        raise ValueError(f"deflate must be a finite (n,) or (n, m) array with n = {n} rows; got shape {D.shape}")
    Q, Rf = np.linalg.qr(D)
    r = np.abs(np.diag(Rf))
    if r.min() <= 1e-10 * max(r.max(), np.finfo(float).tiny):
        raise ValueError(f"deflate: the {D.shape[1]} columns are linearly dependent (or zero); pass a basis")
    return Q


def _dense_spectrum(K: sp.csr_matrix, k: int, D, zero: float, vectors: bool) -> Spectrum:
    """Dense ``eigh`` (of ``Q^T K Q``, Q an orthonormal basis of the complement of span(D), when deflating)."""
    A = K.toarray()
    m = 0 if D is None else D.shape[1]
    if D is not None:
        Q = np.linalg.qr(D, mode="complete")[0][:, m:]
        A = Q.T @ A @ Q
    if vectors:
        w, v = np.linalg.eigh(A)
        v = (Q @ v[:, :k]) if D is not None else v[:, :k]
    else:
        w, v = np.linalg.eigvalsh(A), None
    return Spectrum(w[:k], v, int(np.count_nonzero(w < zero)), zero, "dense eigh", float("nan"), m)


def _ldl_count(K: sp.csr_matrix, zero: float, D) -> int:
    """Eigenvalues of K (on the complement of span(D)) below ``zero``: inertia of a dense Bunch-Kaufman LDL^T.

    With D, of the bordered matrix ``[[K - zero I, D], [D^T, 0]]``, whose
    negative count is the restricted one plus m (Haynsworth).
    """
    A = K.toarray() - zero * np.eye(K.shape[0])
    m = 0 if D is None else D.shape[1]
    if D is not None:
        A = np.block([[A, D], [D.T, np.zeros((m, m))]])
    _, d, _ = sla.ldl(A, lower=True, hermitian=True)
    blocks = sla.eigvalsh_tridiagonal(np.diag(d).copy(), np.diag(d, -1).copy())  # 1x1 and 2x2 pivots
    return int(np.count_nonzero(blocks < 0)) - m


def _bottom_estimate(K: sp.csr_matrix) -> float | None:
    """Plain Lanczos estimate of K's lowest eigenvalue (matrix-vector products only); None if ARPACK gives none.

    A Ritz value, so never below the lowest eigenvalue; it places the next
    shift near the bottom when the first one was far above it.
    """
    start = np.random.default_rng(0).standard_normal(K.shape[0])
    try:
        return float(spla.eigsh(K, k=1, which="SA", tol=1e-3, maxiter=3000, v0=start, return_eigenvectors=False)[0])
    except spla.ArpackNoConvergence as err:
        return float(np.min(err.eigenvalues)) if len(err.eigenvalues) else None


def _factor_at(K, sigma: float, backend: str, D) -> _ShiftedFactor | None:
    """A certifying factorization of ``K - sigma I`` (deflated when D is given), or None."""
    f = _certifying_factor(K, sigma, backend)
    if f is None or D is None:
        return f
    return _deflated(f, D)


def _backend(linear_solver) -> str:
    if linear_solver in (None, "auto"):
        return "pardiso" if pardiso_available() else "superlu"
    if linear_solver in ("pardiso", "superlu", "direct"):
        return "superlu" if linear_solver == "direct" else linear_solver
    raise ValueError(f"lowest_spectrum: linear_solver must be 'auto', 'pardiso' or 'superlu'; got {linear_solver!r}")


def lowest_spectrum(K: sp.spmatrix, k: int = 6, *, vectors: bool = False, count: bool = False, deflate=None,
                    shift: float | None = None, tol: float = 0.0, linear_solver=None) -> Spectrum:
    """The k algebraically smallest eigenvalues of the symmetric matrix K, certified; optionally its Morse index.

    Parameters
    ----------
    K : (n, n) symmetric sparse matrix (e.g. a reduced Hessian, force / length).
    k : number of eigenvalues.
    vectors : also return the eigenvectors.
    count : also count the eigenvalues below ``zero = -shift * mean|diag K|`` (``n_negative``).
    deflate : (n,) or (n, m), optional: the spectrum of K restricted to the
        orthogonal complement of these columns (``Q^T K Q``), e.g. a symmetry's
        zero mode; eigenvectors lie in the complement.
    shift : first shift and zero threshold, relative to the mean |diagonal|
        (default ``ZERO_SHIFT`` = 1e-9).  For thin shells near a stability limit
        the diagonal is set by the membrane stiffness, (L/t)^2 times the bending
        modes of interest; a shift of 1e-6 of it maps all low modes to about the
        same 1/|shift| and Lanczos cannot separate them, 1e-9 does.
    tol : ARPACK's relative tolerance (0: machine precision).
    linear_solver : "pardiso", "superlu" or None (PARDISO when installed).

    Method: dense ``eigh`` for n <= ``DENSE_LIMIT``.  Above, shift-invert
    Lanczos about a shift sigma whose factorization of ``K - sigma I``
    certifies the number of eigenvalues below it: PARDISO's or SuperLU's
    inertia (Sylvester's law), or, when SuperLU pivots off the diagonal, an
    unpivoted factorization with positive pivots (a Cholesky factorization:
    sigma is a lower bound of the spectrum).  The k + below eigenpairs nearest
    sigma are accepted when exactly ``below`` of them lie under it (then they
    are the lowest); otherwise sigma moves just under a plain-Lanczos estimate
    of the bottom (once) and then down by ``SHIFT_GROWTH``, never
    past the Gershgorin bound, where ``K - sigma I`` is diagonally dominant and
    positive definite, so the search always ends.  The count comes from the
    inertia at ``zero`` when the factorization reports it, else from a dense
    LDL^T (n <= ``LDL_LIMIT``), else from the Lanczos eigenvalues themselves,
    computed (k doubled) until one lies above ``zero`` ("Lanczos lower bound":
    exact unless Lanczos skips an eigenvalue, which only an inertia would catch).
    With ``deflate`` the counts and the shift-invert operator are those of the
    restricted matrix (Haynsworth's inertia formula, a bordered solve).
    """
    K = sp.csr_matrix(K)
    n = K.shape[0]
    D = _orthonormal_columns(deflate, n)
    m = 0 if D is None else D.shape[1]
    k = min(k, n - m)
    scale = float(np.abs(K.diagonal()).mean()) or 1.0
    zero = -(ZERO_SHIFT if shift is None else shift) * scale
    if n <= DENSE_LIMIT:
        return _dense_spectrum(K, k, D, zero, vectors)
    backend = _backend(linear_solver)
    radius = np.asarray(abs(K).sum(axis=1)).ravel() - np.abs(K.diagonal())
    floor = float(np.min(K.diagonal() - radius))
    floor = min(floor - 1e-3 * (abs(floor) + scale), zero)  # K - floor I: diagonally dominant, positive diagonal
    n_negative, certificate, sigma, f = None, None, zero, None
    try:
        while True:
            f = _factor_at(K, sigma, backend, D)
            if f is not None:
                if count and sigma == zero:
                    n_negative, certificate = f.below, f.method
                if max(k, f.below + 1) <= n - m - 1:
                    w, v = _shift_invert(f, n, max(k, f.below + 1), tol, D)
                    if np.count_nonzero(w < sigma) == f.below:
                        break
            if sigma <= floor:
                raise RuntimeError(f"lowest_spectrum: no certified shift down to the Gershgorin bound {floor:.3e} "
                                   "(ARPACK did not converge?)")
            target, estimate = SHIFT_GROWTH * sigma, _bottom_estimate(K) if sigma == zero else None
            if estimate is not None:
                target = min(target, estimate - 1e-2 * abs(estimate) + zero)
            sigma = max(target, floor)
        if count and n_negative is None:
            if n <= LDL_LIMIT:
                n_negative, certificate = _ldl_count(K, zero, D), "LDL^T inertia (scipy.linalg.ldl)"
            else:
                while np.all(w < zero) and len(w) < n - m - 1:  # the count needs an eigenvalue above zero
                    w, v = _shift_invert(f, n, min(2 * len(w), n - m - 1), tol, D)
                n_negative, certificate = int(np.count_nonzero(w < zero)), "Lanczos lower bound"
    finally:
        if f is not None:
            f.factor.release()  # the analysis stays with the shared solver for the next matrix of this pattern
    return Spectrum(w[:k], v[:, :k] if vectors else None, n_negative, zero, certificate or f.method, sigma, m)


def lowest_eigenvalues(K: sp.spmatrix, k: int = 6, return_vectors: bool = False, shift: float | None = None,
                       tol: float = 0.0, deflate=None):
    """The ``k`` algebraically smallest eigenvalues of symmetric K (ascending), and (n, k) eigenvectors if asked.

    ``lowest_spectrum`` as arrays (see there for ``shift``, ``tol``, ``deflate``
    and how the result is certified).
    """
    s = lowest_spectrum(K, k, vectors=return_vectors, shift=shift, tol=tol, deflate=deflate)
    return (s.eigenvalues, s.vectors) if return_vectors else s.eigenvalues
