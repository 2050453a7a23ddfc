"""Dynamics: modal analysis at an equilibrium and implicit time integration.

``modes`` (``modal.py``): the lowest natural frequencies ``K q = omega^2 M q``
on the constrained space, certified by the factorization's inertia.
Mass matrices come from ``ddg_shell.operators`` (``mass_matrix``).
"""

from .modal import ModalResult, modes

__all__ = ["modes", "ModalResult"]
