"""Two-state topology optimization of a tape-spring boom (spec chapter 5, appendix D).

* ``DesignField``: mirror-symmetric, filtered density on the central design slab.
* ``TapeBoom`` / ``TapeGeometry``: the tape spring and the constraints of its deployed and folded states.
* ``TwoStateProblem``: both equilibria per design and adjoint sensitivities of C and P = |M|^2/2.
* ``optimize`` (``topopt.mma``): MMA (nlopt) with a per-iteration record that resumes.
* ``run_sweep`` (``topopt.sweep``): the (V_f, d, |M|max) cells as Dask tasks.

nlopt and dask are optional (extra ``[topopt]``) and imported only where used.
"""

from .design import DesignField
from .problem import Evaluation, StateError, TwoStateProblem
from .tape import TapeBoom, TapeGeometry

__all__ = ["DesignField", "TapeBoom", "TapeGeometry", "TwoStateProblem", "Evaluation", "StateError",
           "optimize", "CellSpec", "run_cell", "run_sweep"]


def __getattr__(name):
    if name in ("optimize", "OptimizationResult"):
        from . import mma
        return getattr(mma, name)
    if name in ("CellSpec", "run_cell", "run_sweep"):
        from . import sweep
        return getattr(sweep, name)
    raise AttributeError(name)
