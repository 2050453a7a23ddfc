"""Dynamics: modal analysis at an equilibrium and implicit time integration.

* ``modes`` (``modal.py``): the lowest natural frequencies ``K q = omega^2 M q``
  on the constrained space, certified by the factorization's inertia;
* ``integrate`` (``integrators.py``): Newmark, generalized-alpha and the
  energy-conserving midpoint rule, each step a ``ds.solve`` of a step
  potential; ``Rayleigh`` damping; energy bookkeeping (``energy.py``) per step.

Mass matrices come from ``ddg_shell.operators`` (``mass_matrix``).
"""

from .energy import EnergyLog
from .integrators import Rayleigh, Trajectory, integrate
from .modal import ModalResult, modes

__all__ = ["modes", "ModalResult", "integrate", "Trajectory", "Rayleigh", "EnergyLog"]
