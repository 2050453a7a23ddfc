"""Staggered (frozen-``b*``) fixed point: the non-variational reading of the light coupling.

Each pass freezes the spontaneous curvature at the current illumination
``c = m . n`` (``PhotoactiveShell.freeze``), solves the shell to equilibrium
with Newton, re-reads ``c`` on the new normals and relaxes
``c <- c + omega (c_new - c)``; it stops when ``max |c_new - c| <= tol``.
Its solutions are equilibria of the elastic energy at a consistent, *frozen*
``b*``; they differ from the stationary points of the coupled energy that
``PhotoactiveShell`` minimizes by default (see ``model``), and are kept for
comparison.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..solvers.newton import solve
from .model import PhotoactiveShell


@dataclass
class StaggeredResult:
    """Outcome: positions, whether ``max |dc| <= tol`` was reached, passes, and the history of ``max |dc|``."""

    x: np.ndarray
    converged: bool
    passes: int
    newton_iterations: int
    history: list = field(default_factory=list)


def solve_staggered(model: PhotoactiveShell, forms, constraints, x_init, *, tol: float = 1e-6,
                    relaxation: float = 1.0, max_passes: int = 200, solve_options=None) -> StaggeredResult:
    """Iterate frozen-``b*`` Newton solves to a fixed point (module docstring).

    ``forms`` must contain ``model``; the model's coupling is restored on return.
    """
    saved = model.coupling
    model.coupling = "frozen"
    x = np.asarray(x_init, dtype=np.float64).copy()
    c = model.illumination(x)
    history, iterations = [], 0
    try:
        for k in range(1, max_passes + 1):
            model.freeze(c=c)
            res = solve(forms, constraints, x_init=x, **(solve_options or {}))
            iterations += res.iterations
            if not res.converged:
                return StaggeredResult(x, False, k, iterations, history)
            x = res.x
            c_new = model.illumination(x)
            change = float(np.abs(c_new - c).max())
            history.append(change)
            c = c + relaxation * (c_new - c)
            if change <= tol:
                return StaggeredResult(x, True, k, iterations, history)
        return StaggeredResult(x, False, max_passes, iterations, history)
    finally:
        model.coupling = saved
