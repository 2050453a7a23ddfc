"""Equilibrium at a prescribed enclosed volume, the pressure its Lagrange multiplier (volume control).

Under pressure control an inflated membrane with a limit point (the
incompressible Neo-Hookean balloon at ``lambda = 7^(1/6)``) snaps: past the
peak pressure no nearby equilibrium exists.  Prescribing the volume instead
traces the whole curve.  The stationary points of

    L(x, p) = E(x) - p (V(x) - V*)

(``E`` the other forms, ``V`` the volume of a ``Pressure`` form's faces) are
the equilibria under the pressure ``p`` whose volume is ``V*``.  Newton on
``(q, p)`` solves the bordered, symmetric indefinite system

    [ K     -b ] [dq]   [-r]      K = P^T (H - p d2V) P,  b = P^T dV,
    [ -b^T   0 ] [dp] = [ c],     r = P^T (g - p dV),     c = V - V*,

which stays regular at the pressure's limit point (where ``K`` is
singular).  It is solved by bordering on one factorization of ``K``
(``K a = -r``, ``K w = b``, ``dp = -(c + b.a) / (b.w)``, ``dq = a + dp w``) with
one step of iterative refinement on the whole system; the unstable modes at
fixed volume are ``neg(K) - [b.w < 0]`` (the inertia of the bordered matrix
less its border's pair), where the factorization reports ``neg(K)``.  Converged means ``|r| <= max(rtol * |p b|,
floor)`` (``floor``: the round-off of ``K`` at the start, as in ``solve``) and
``|c| <= vtol * |V*|``.  Steps are full Newton steps, halved while the energy
is infinite (an inverted face); continuation in ``V*`` (small steps from a
converged state, a secant predictor) supplies starting points.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ..constraints import ConstraintMap
from ..solvers.linear import factorize
from ..solvers.newton import reference_positions
from .pressure import Pressure


@dataclass
class VolumeControlResult:
    """Outcome of ``solve_at_volume``: state ``x`` (N, 3), ``pressure`` (the multiplier, force / length^2),
    ``volume``, whether it ``converged`` and why it stopped, iterations, the reduced force residual and its
    tolerance, the volume error ``|V - V*|``, the unstable modes at fixed volume (None if the factorization
    does not tell) and the wall time (s)."""

    x: np.ndarray
    pressure: float
    volume: float
    converged: bool
    reason: str
    iterations: int
    residual: float
    tolerance: float
    volume_error: float
    unstable_modes: int | None
    time: float


def solve_at_volume(forms, pressure: Pressure, constraints, volume: float, *, x_init=None, p_init: float = 0.0,
                    rtol: float = 1e-8, vtol: float = 1e-10, max_iter: int = 30,
                    linear_solver=None) -> VolumeControlResult:
    """Equilibrium of ``forms`` (without the pressure) whose ``pressure.volume`` is ``volume``, and its pressure.

    ``pressure`` gives the loaded faces and the reference point of the volume (its ``p`` and
    ``scale`` are not used); ``constraints`` as for ``solve`` (they must leave no rigid mode free);
    ``x_init`` the starting state (default the reference), ``p_init`` the starting pressure;
    ``linear_solver`` as for ``solve`` (it factors ``K``).
    """
    if not isinstance(pressure, Pressure):
        raise TypeError("pressure must be a ddg_shell.Pressure (it defines the volume)")
    target = float(volume)
    if not np.isfinite(target):
        raise ValueError(f"volume must be finite; got {volume!r}")
    t0 = time.perf_counter()
    n = forms.n_vertices
    cmap = ConstraintMap.of(n, constraints)
    x0 = cmap.x0()
    start = reference_positions(forms) if x_init is None else np.asarray(x_init, dtype=np.float64)
    q = cmap.reduce_positions(start, x0)
    x = cmap.positions(q, x0)
    p = float(p_init)
    floor = None
    unstable = None
    rnorm = tol = np.inf
    c = np.inf
    for it in range(max_iter + 1):
        _, g, H = forms.evaluate(x, 2)
        V, dV, d2V = pressure.volume_derivatives(x, 2)
        b = cmap.reduce_vector(dV)
        r = cmap.reduce_vector(g) - p * b
        c = V - target
        K = cmap.reduce_matrix(H - p * d2V)
        if floor is None:
            ulp = np.finfo(float).eps * float(np.abs(x).max()) * np.where(
                np.random.default_rng(0).random(cmap.n_q) < 0.5, -1.0, 1.0)
            floor = float(np.linalg.norm(K @ ulp))
        rnorm = float(np.linalg.norm(r))
        tol = max(rtol * abs(p) * float(np.linalg.norm(b)), floor)
        if rnorm <= tol and abs(c) <= vtol * abs(target):
            return VolumeControlResult(x, p, V, True, "residual and volume error below tolerance", it, rnorm, tol,
                                       abs(c), unstable, time.perf_counter() - t0)
        if it == max_iter:
            break
        try:
            step, unstable = _bordered_step(K, b, r, c, linear_solver)
        except RuntimeError as err:  # an exactly singular K (SuperLU)
            return VolumeControlResult(x, p, V, False, f"linear solve failed ({err})", it, rnorm, tol, abs(c),
                                       unstable, time.perf_counter() - t0)
        if not np.all(np.isfinite(step)):
            return VolumeControlResult(x, p, V, False, "linear solve gave a non-finite step", it, rnorm, tol,
                                       abs(c), unstable, time.perf_counter() - t0)
        alpha = 1.0
        for _ in range(30):
            x_try = cmap.positions(q + alpha * step[:-1], x0)
            if np.isfinite(forms.evaluate(x_try, 0)[0]):
                break
            alpha *= 0.5
        else:
            return VolumeControlResult(x, p, V, False, "every step inverts faces", it, rnorm, tol, abs(c),
                                       unstable, time.perf_counter() - t0)
        q = q + alpha * step[:-1]
        p += alpha * step[-1]
        x = x_try
    return VolumeControlResult(x, p, V, False, f"no convergence in {max_iter} iterations (residual {rnorm:.3e} > "
                               f"{tol:.3e} or volume error {abs(c):.3e})", max_iter, rnorm, tol, abs(c), unstable,
                               time.perf_counter() - t0)


def _bordered_step(K, b, r, c, linear_solver):
    """``(dq, dp)`` of the bordered system (module docstring) and the unstable modes at fixed volume (or None)."""
    factor = factorize(K, linear_solver)
    try:
        def solve(rhs_q, rhs_c):
            a, w = factor.solve(np.column_stack([rhs_q, b])).T
            dp = -(rhs_c + b @ a) / (b @ w)
            return a + dp * w, dp, w

        dq, dp, w = solve(-r, c)
        res_q = -r - (K @ dq - b * dp)  # one refinement step on the whole system
        res_c = c + b @ dq
        ddq, ddp, _ = solve(res_q, res_c)
    finally:
        factor.release()
    inertia = factor.inertia
    unstable = None if inertia is None else int(inertia.negative) - int(b @ w < 0)
    return np.concatenate([dq + ddq, [dp + ddp]]), unstable
