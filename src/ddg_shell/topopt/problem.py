"""Two equilibria per design and the adjoint sensitivities through both (spec 5.2, eqs. 5.1-5.10).

For physical densities ``rho`` (``DesignField``) the shell energy is
``U(r, rho) = sum_e rho_e^p U_e(r)``.  Each state ``n`` solves the reduced
equilibrium ``P_n^T (grad U - f_n) = 0`` on its constraint map ``r = r0_n + P_n q``
(Newton, warm-started from the equilibria of the nearest design evaluated so far).

Warm starts: the folded state is not unique.  One design of the h = 2 mm
chain (V_f 0.9, d 1, |M| <= 3) has folded equilibria with |M| = 3.00, 3.06,
3.41 and 12.5 N mm, reached from the folded states of the |M| <= 3, 6, 9 and
unconstrained designs (12.5 also by folding it from flat).  Warm-started from
the *last* evaluation, a CCSA trial step that lands on another branch carries
that branch back to the outer iterate, so the inner iterations that shrink
towards it see a different |M| there than its own evaluation gave and never
become conservative (records stuck for 25 evaluations at one design, 3.6-7.6 %
above the bound).  Starting each solve from the nearest of the last
``HISTORY`` evaluated designs (2-norm in the design variables) makes the
responses continuous along the optimizer's path: a trial close to the outer
iterate starts from the outer iterate's own equilibria.

Sensitivities (``K_n = P_n^T H P_n``, the reduced Hessian at equilibrium;
``d(grad U)/d rho_e = (p / rho_e) g_e`` with ``g_e`` face e's gradient
contribution):

* compliance ``C = f . (r1 - R)``: ``K_1 lam = P_1^T f``,
  ``dC/drho_e = -(p/rho_e) (P_1 lam) . g_e``;
* folded moment ``M = sum_{i in left block} (r_i - c) x grad_i U`` and
  ``P = |M|^2 / 2``: with ``a_i = M x (r_i - c)`` on the block (``dP = a . d grad U``),
  ``K_2 mu = P_2^T H a``, ``dP/drho_e = (p/rho_e) (a - P_2 mu) . g_e``.

Both per-face contractions are ``ShellEnergy.face_directional_derivatives``;
the chain rule to the design variables is ``DesignField.pull_back``.  One
linear solve per state and design.  Finite-difference checks: tests/test_topopt.py.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..constraints import ConstraintMap
from ..solvers.continuation import continuation
from ..solvers.linear import get_linear_solver
from ..solvers.newton import solve
from .design import DesignField
from .tape import TapeBoom

_log = logging.getLogger(__name__)
FOLD_MAX_ITER = 120  # Newton iterations per fold-continuation step: the snap takes ~80 at h = 1 mm
HISTORY = 8  # evaluated designs whose equilibria are kept as warm starts (2 x 3 x n_vertices floats each)


@dataclass
class Evaluation:
    """Responses of one design (mJ, N mm) and their gradients with respect to the design variables."""

    C: float
    M: np.ndarray
    P: float
    volume: float
    dC: np.ndarray | None = None
    dP: np.ndarray | None = None
    dV: np.ndarray | None = None
    newton: tuple = (0, 0)
    refolded: bool = False
    time: float = 0.0
    timings: dict = field(default_factory=dict)

    @property
    def moment(self) -> float:
        """|M| (N mm)."""
        return float(np.linalg.norm(self.M))


class StateError(RuntimeError):
    """An equilibrium could not be found for a design."""


class TwoStateProblem:
    """Deployed and folded equilibria of a ``TapeBoom`` for designs of a ``DesignField``.

    Parameters
    ----------
    boom, design : the structure and its design field (same mesh).
    fold_step_deg : first step of the fold continuation (deg per end); it grows to 5 deg
        after three successes, halves on failure (floor 0.01 deg).
    newton : keyword arguments for ``solve`` (e.g. ``rtol``, ``max_iter``).
    verbose : print progress of the fold continuation.
    """

    def __init__(self, boom: TapeBoom, design: DesignField, fold_step_deg: float = 1.0, newton=None,
                 verbose: bool = False):
        if design.mesh is not boom.mesh:
            raise ValueError("design field and boom must share one mesh")
        self.boom, self.design = boom, design
        self.fold_step = math.radians(fold_step_deg)
        self.newton = dict(max_iter=25, linear_solver=get_linear_solver(None))
        self.newton.update(newton or {})
        # the adjoints' solver: the forward solves' one, so the analyses of both states' patterns are reused
        self.linear = get_linear_solver(self.newton.get("linear_solver"))
        self.verbose = verbose
        n = boom.mesh.n_vertices
        self.cmap1 = ConstraintMap(n, boom.deployed_constraints)
        self.cmap2 = ConstraintMap(n, boom.folded_constraints)
        self.x1: np.ndarray | None = None
        self.x2: np.ndarray | None = None
        self._factor2: np.ndarray | None = None  # energy factors of the design whose folded state is x2
        self._history: list = []  # (xi, x1, x2, factor2) of the last HISTORY designs solved

    # ------------------------------------------------------------------ states
    def warm_start(self, x_deployed=None, x_folded=None, xi=None) -> None:
        """Start the next solves from given equilibria; ``xi``: the design of ``x_folded`` (default: solid).

        Forgets the designs solved before.
        """
        self.x1 = None if x_deployed is None else np.asarray(x_deployed, dtype=np.float64)
        self.x2 = None if x_folded is None else np.asarray(x_folded, dtype=np.float64)
        self._history = []
        if self.x2 is not None:
            self._factor2 = (np.ones(self.boom.mesh.n_faces) if xi is None
                             else self.design.energy_factor(self.design.densities(xi)))
            if xi is not None and self.x1 is not None:
                self._history.append((np.asarray(xi, dtype=np.float64).copy(), self.x1, self.x2, self._factor2))

    def _nearest_warm_start(self, xi: np.ndarray) -> None:
        """Take ``x1``, ``x2`` from the solved design nearest to ``xi`` (no-op before the first solve)."""
        if self._history:
            j = int(np.argmin([np.linalg.norm(xi - h[0]) for h in self._history]))
            _, self.x1, self.x2, self._factor2 = self._history[j]

    def _apply(self, xi) -> np.ndarray:
        rho = self.design.densities(xi)
        self.boom.set_energy_factor(self.design.energy_factor(rho))
        return rho

    def fold_from_flat(self):
        """Rotation continuation of the folded state from the flat reference (current design)."""
        boom = self.boom
        options = dict(self.newton, max_iter=max(self.newton.get("max_iter", 50), FOLD_MAX_ITER))
        run = continuation(boom.set_fold_angle, boom.shell, self.cmap2, 0.0, math.radians(boom.geometry.fold_deg),
                           self.fold_step, max_step=math.radians(5.0), min_step=math.radians(0.01),
                           stations=False, keep_states=False, solve_options=options, verbose=self.verbose)
        if not run.completed:
            raise StateError(f"fold continuation stopped: {run.reason}")
        boom.set_fold_angle(math.radians(boom.geometry.fold_deg))
        self.x2 = run.final_state
        return run

    def solve_states(self, xi):
        """Equilibria of both states for design ``xi`` (warm starts); returns (deployed, folded) results."""
        xi = np.asarray(xi, dtype=np.float64)
        self._nearest_warm_start(xi)
        self._apply(xi)
        boom = self.boom
        res1 = solve(boom.deployed_forms, self.cmap1, x_init=self.x1, **self.newton)
        if not res1.converged:
            raise StateError(f"deployed state: {res1.reason}")
        self.x1 = res1.x
        refolded = False
        if self.x2 is None:
            self.fold_from_flat()
            refolded = True
        boom.set_fold_angle(math.radians(boom.geometry.fold_deg))
        res2 = solve(boom.shell, self.cmap2, x_init=self.x2, **self.newton)
        if not res2.converged and self._factor2 is not None:
            _log.info("folded state lost from the warm start (%s); design continuation", res2.reason)
            res2 = self._design_continuation(self.design.energy_factor(self.design.densities(xi)))
        if not res2.converged:
            _log.info("folded state lost (%s); refolding from flat", res2.reason)
            self.fold_from_flat()
            refolded = True
            res2 = solve(boom.shell, self.cmap2, x_init=self.x2, **self.newton)
            if not res2.converged:
                raise StateError(f"folded state: {res2.reason}")
        self.x2 = res2.x
        self._factor2 = boom.shell.density.copy()
        self._history = (self._history + [(xi.copy(), self.x1, self.x2, self._factor2)])[-HISTORY:]
        return res1, res2, refolded

    def _design_continuation(self, target: np.ndarray, depth: int = 6):
        """Folded equilibrium of ``target`` energy factors reached from the last converged design.

        The factors are blended linearly from the last design's (whose
        equilibrium is ``x2``) to ``target`` in steps that halve on a failed
        Newton solve (at most ``depth`` halvings); far cheaper than a new fold
        from the flat state when a large design step loses the warm start.
        """
        start, x, done, step = self._factor2, self.x2, 0.0, 0.5
        res = None
        while done < 1.0:
            t = min(1.0, done + step)
            self.boom.set_energy_factor(start + t * (target - start))
            res = solve(self.boom.shell, self.cmap2, x_init=x, **self.newton)
            if res.converged:
                x, done = res.x, t
                step = min(2.0 * step, 1.0)
            else:
                step *= 0.5
                if step < 0.5**depth:
                    break
        self.boom.set_energy_factor(target)
        return res

    # ------------------------------------------------------------------ responses
    def evaluate(self, xi, gradients: bool = True) -> Evaluation:
        """C, M, P, volume of design ``xi`` and (optionally) their gradients."""
        t0 = time.perf_counter()
        xi = np.asarray(xi, dtype=np.float64)
        res1, res2, refolded = self.solve_states(xi)
        t_states = time.perf_counter() - t0
        boom, design = self.boom, self.design
        M = boom.fold_moment(res2.x, res2.gradient)
        ev = Evaluation(C=boom.compliance(res1.x), M=M, P=0.5 * float(M @ M), volume=design.volume(xi),
                        newton=(res1.iterations, res2.iterations), refolded=refolded)
        if gradients:
            rho = design.densities(xi)
            log_d = design.energy_factor_log_derivative(rho)
            shell, N = boom.shell, boom.mesh.n_vertices
            # deployed: compliance adjoint
            K1 = self.cmap1.reduce_matrix(shell.hessian(res1.x))
            lam, _ = self.linear.solve(K1, self.cmap1.reduce_vector(boom.load.forces))
            v1 = -(self.cmap1.P @ lam).reshape(N, 3)
            ev.dC = design.pull_back(log_d * shell.face_directional_derivatives(res1.x, v1), xi)
            # folded: moment adjoint
            H2 = shell.hessian(res2.x)
            a = boom.moment_adjoint_source(res2.x, M)
            mu, _ = self.linear.solve(self.cmap2.reduce_matrix(H2), self.cmap2.reduce_vector(H2 @ a.ravel()))
            v2 = a - (self.cmap2.P @ mu).reshape(N, 3)
            ev.dP = design.pull_back(log_d * shell.face_directional_derivatives(res2.x, v2), xi)
            ev.dV = design.volume_gradient(xi)
        ev.time = time.perf_counter() - t0
        ev.timings = dict(states=t_states, adjoint=ev.time - t_states)
        return ev
