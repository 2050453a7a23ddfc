"""Newton-Raphson equilibrium on the reduced system ``P^T H P dq = -P^T g``.

Globalization and safeguards
----------------------------
* Backtracking (Armijo) line search on the total energy; a trial state with an
  infinite energy (an inverted face, a folded-over neighbour) is rejected, so
  the returned state is always the last accepted, finite one.
* Energy differences below round-off (``1e-12`` of the energy's magnitude) are
  not trusted near convergence: there a full step is accepted when it halves
  the residual.
* Indefinite reduced Hessian (past a buckling point): when the SuperLU
  factorization reports negative pivots, or the Newton step is not a descent
  direction, the system is shifted, ``K + mu I`` with ``mu`` starting at
  ``1e-6`` of the mean diagonal and growing tenfold until the shifted matrix
  has no negative pivots and gives a descent step (modified Newton).  Near a
  stable minimum K is positive definite and the iteration is plain Newton,
  which converges quadratically.
* Convergence: ``|P^T g|_2 <= max(atol, rtol * force_scale)`` with the force
  scale, by default, the larger of ``|P^T f_ext|`` and the initial residual;
  or, once the residual is below ``stagnation_rtol * force_scale`` or ten times
  its round-off floor ``|K dx_ulp|`` (``dx_ulp`` random of size eps |x|), when a
  Newton step no longer halves it (its round-off floor: stiff thin shells
  cannot reach ``rtol = 1e-8`` in double precision); or when the Newton
  decrement ``-dq . r`` is below ``1e-14`` of the energy's magnitude (scale-free:
  the round-off floor of a thin shell's residual sits far above ``rtol`` times
  a load that scales with t^3).
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from ..constraints import ConstraintMap, reaction_forces, reaction_moment
from .linear import get_linear_solver

_log = logging.getLogger(__name__)


@dataclass
class SolveResult:
    """Outcome of a Newton solve.

    Attributes
    ----------
    x : (N, 3) final (last accepted) positions.
    q : reduced unknowns of x.
    converged : whether the residual criterion was met.
    reason : why the iteration stopped.
    iterations : Newton iterations taken.
    residual_history : reduced residual norm |P^T g| at each iterate (first = initial state).
    energy : total energy at x.
    gradient : (N, 3) total-energy gradient at x (reactions at constrained nodes).
    time : wall time in seconds.
    negative_pivots : negative eigenvalue count of the last unshifted reduced Hessian (None if unknown).
    tolerance : the residual tolerance used.
    linear_residual : relative residual of the last linear solve.
    timings : seconds spent in "assembly" (energy, gradient, Hessian), "reduce" (P^T H P),
        "linear" (factorization + solve) and "line_search" (trial energies).
    """

    x: np.ndarray
    q: np.ndarray
    converged: bool
    reason: str
    iterations: int
    residual_history: list = field(default_factory=list)
    energy: float = np.nan
    gradient: np.ndarray | None = None
    time: float = 0.0
    negative_pivots: int | None = None
    tolerance: float = 0.0
    linear_residual: float = 0.0
    timings: dict = field(default_factory=dict)

    def reactions(self, nodes) -> np.ndarray:
        """(k, 3) support forces on the shell at ``nodes``."""
        return reaction_forces(self.gradient, nodes)

    def reaction_moment(self, nodes, point) -> np.ndarray:
        """(3,) moment of the reactions at ``nodes`` about ``point``."""
        return reaction_moment(self.x, self.gradient, nodes, point)

    def __repr__(self):
        state = "converged" if self.converged else "NOT converged"
        res = self.residual_history[-1] if self.residual_history else np.nan
        return (f"SolveResult({state}: {self.reason}; {self.iterations} iterations, "
                f"|r| = {res:.3e}, E = {self.energy:.6e}, {self.time:.2f} s)")


def reference_positions(forms) -> np.ndarray:
    """Reference positions of the first member form that has a mesh."""
    for form in getattr(forms, "forms", [forms]):
        mesh = getattr(form, "mesh", None)
        if mesh is not None:
            return mesh.X.copy()
    raise ValueError("no form carries a mesh; pass x_init")


def solve(forms, constraints=None, x_init=None, *, rtol: float = 1e-8, atol: float = 0.0,
          force_scale: float | None = None, max_iter: int = 50, linear_solver=None,
          max_line_search: int = 30, stagnation_rtol: float = 1e-5, decrement_rtol: float = 1e-14,
          plain: bool = False, verbose: bool = False) -> SolveResult:
    """Find an equilibrium (a stationary point, normally a minimum) of ``forms`` under ``constraints``.

    Parameters
    ----------
    forms : Form
        Total energy (e.g. ``ShellEnergy + NodalLoad``).
    constraints : constraint, list of constraints, ConstraintMap or None
    x_init : (N, 3), optional
        Initial guess (default: the reference configuration); its constrained
        DOFs are replaced by their prescribed values.
    rtol, atol, force_scale : convergence ``|P^T g| <= max(atol, rtol * force_scale)``.
    decrement_rtol : converged when the Newton decrement ``-dq . r`` (the energy the
        quadratic model still expects to gain) is below ``decrement_rtol`` times
        ``|E_internal| + |W_external|``: further steps cannot change the energy beyond round-off.
    stagnation_rtol : below ``stagnation_rtol * force_scale``, or below ten times the
        residual's round-off floor ``|K dx_ulp|`` (``dx_ulp`` a random step of size
        eps |x|: positions are only known that well) with a Newton decrement below
        1e-8 of the energy's magnitude, a residual that stops decreasing (halving per
        Newton step, or a failed line search) is at its floor: converged.
    max_iter : Newton iteration cap.
    linear_solver : None, "direct", "amg" or a LinearSolver.
    plain : pure Newton-Raphson: full steps (halved only where the energy would be
        infinite), no line search and no shift on an
        indefinite Hessian, so it converges to the nearest stationary point,
        stable or not (a diagnostic: it follows unstable branches that the
        default, energy-decreasing iteration leaves).
    verbose : print one line per iteration.
    """
    t_start = time.perf_counter()
    n = forms.n_vertices
    cmap = ConstraintMap.of(n, constraints)
    lin = get_linear_solver(linear_solver)
    x0 = cmap.x0()
    x_start = reference_positions(forms) if x_init is None else np.asarray(x_init, dtype=np.float64)
    q = cmap.reduce_positions(x_start, x0)
    x = cmap.positions(q, x0)
    timings = dict(assembly=0.0, reduce=0.0, linear=0.0, line_search=0.0)

    def timed(key, fun, *args):
        t0 = time.perf_counter()
        out = fun(*args)
        timings[key] += time.perf_counter() - t0
        return out

    energy, grad, hess = timed("assembly", forms.evaluate, x, 2)
    history = []

    def result(converged, reason, it, neg=None, lin_res=0.0):
        return SolveResult(x=x, q=q, converged=converged, reason=reason, iterations=it,
                           residual_history=history, energy=energy, gradient=grad,
                           time=time.perf_counter() - t_start, negative_pivots=neg, tolerance=tol,
                           linear_residual=lin_res, timings=timings)

    tol = 0.0
    if not np.isfinite(energy):
        return result(False, "initial state has infinite energy (inverted or degenerate faces)", 0)
    f_ext = cmap.reduce_vector(forms.external_force())
    r = cmap.reduce_vector(grad)
    rnorm = float(np.linalg.norm(r))
    history.append(rnorm)
    scale = force_scale if force_scale is not None else max(float(np.linalg.norm(f_ext)), rnorm)
    tol = max(atol, rtol * scale)
    f_ext_full = forms.external_force().ravel()
    x_ref = x.copy()  # loads count their work from the reference (the start, for meshless forms)
    if x_init is not None:
        try:
            x_ref = reference_positions(forms)
        except ValueError:
            pass

    def energy_magnitude():
        """|E_internal| + |W_external|: the size of the numbers the total energy is made of."""
        work = abs(float(f_ext_full @ (x - x_ref).ravel()))
        return abs(energy + work) + work

    neg = None
    lin_res = 0.0
    signs = np.where(np.random.default_rng(0).random(cmap.n_q) < 0.5, -1.0, 1.0)
    for it in range(max_iter + 1):
        if rnorm <= tol:
            return result(True, "residual below tolerance", it, neg, lin_res)
        if it == max_iter:
            break
        K = timed("reduce", cmap.reduce_matrix, hess)
        # round-off floor of the residual: positions are known to eps |x|, so the gradient to |K dx_ulp|
        ulp_step = np.finfo(float).eps * float(np.abs(x).max()) * signs[: K.shape[0]]
        residual_floor = float(np.linalg.norm(K @ ulp_step))
        dq, info = timed("linear", lin.solve, K, -r)
        neg = info.get("negative_pivots")
        lin_res = info.get("residual", 0.0)
        shift = 0.0
        diag_mean = float(np.abs(K.diagonal()).mean()) or 1.0
        if plain and not (info.get("converged", True) and np.all(np.isfinite(dq))):
            return result(False, "linear solve failed", it, neg, lin_res)
        while not plain and not _acceptable_direction(dq, r, info, shift):
            shift = 1e-6 * diag_mean if shift == 0.0 else 10.0 * shift
            if shift > 1e6 * diag_mean:
                return result(False, "no descent direction even with a large shift", it, neg, lin_res)
            dq, info = timed("linear", lin.solve, K + shift * sp.identity(K.shape[0], format="csr"), -r)
        slope = float(dq @ r)
        e_magnitude = energy_magnitude()
        if not plain and shift == 0.0 and -slope <= decrement_rtol * e_magnitude:
            return result(True, "Newton decrement below the energy's round-off", it, neg, lin_res)
        e_roundoff = 1e-12 * e_magnitude
        alpha = 1.0
        accepted = False
        for _ in range(max_line_search):
            q_try = q + alpha * dq
            x_try = cmap.positions(q_try, x0)
            e_try = timed("line_search", forms.evaluate, x_try, 0)[0]
            if np.isfinite(e_try):
                if plain or e_try <= energy + 1e-4 * alpha * slope + e_roundoff:
                    accepted = True
                elif alpha == 1.0 and abs(e_try - energy) <= 1e3 * e_roundoff:
                    g_try = cmap.reduce_vector(timed("line_search", forms.evaluate, x_try, 1)[1])
                    accepted = np.linalg.norm(g_try) <= 0.5 * rnorm
                if accepted:
                    break
            alpha *= 0.5
        # at the floor: small against the load, or within 10x the round-off floor while the
        # Newton model expects no energy gain worth having (guards against stiff-direction noise
        # hiding a soft-direction residual)
        at_roundoff = rnorm <= stagnation_rtol * scale or (
            rnorm <= 10.0 * residual_floor and abs(slope) <= 1e-8 * e_magnitude)
        if not accepted:
            if at_roundoff:
                return result(True, "residual at its round-off floor (line search stagnated)", it, neg, lin_res)
            return result(False, "line search failed to decrease the energy", it, neg, lin_res)
        q, x = q_try, x_try
        energy, grad, hess = timed("assembly", forms.evaluate, x, 2)
        r = cmap.reduce_vector(grad)
        previous, rnorm = rnorm, float(np.linalg.norm(r))
        history.append(rnorm)
        if at_roundoff and rnorm > 0.5 * previous:
            return result(True, "residual at its round-off floor (stagnated)", it + 1, neg, lin_res)
        message = (f"newton {it + 1:3d}: |r| = {rnorm:.3e} (tol {tol:.1e}), E = {energy:.10e}, "
                   f"step {alpha:.3g}, shift {shift:.1e}, neg. pivots {neg}")
        _log.debug(message)
        if verbose:
            print("  " + message)
    return result(False, f"no convergence in {max_iter} iterations", max_iter, neg, lin_res)


def _acceptable_direction(dq, r, info, shift) -> bool:
    if not info.get("converged", True) or not np.all(np.isfinite(dq)):
        return False
    if info.get("negative_pivots", 0):
        return False
    return float(dq @ r) < 0.0
