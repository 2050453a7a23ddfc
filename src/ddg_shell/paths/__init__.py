"""Minimum energy paths: nudged elastic band with climbing image, FIRE and Quick-Min, saddle checks.

Independent of shells: everything acts on an object with ``energy(q)`` and
``gradient(q)`` over free unknowns ``q`` (``hessian(q)`` for the saddle
certificate), such as ``ddg_shell.solvers.ReducedProblem``.

* ``interpolation``: initial bands (linear, eq. 6.4; vertex-biased, eq. 6.5).
* ``forces``: improved tangent and the NEB force (eqs. 6.1-6.3), climbing image.
* ``optimizers``: ``FIRE``, ``QuickMin`` (adaptive time step) and ``minimize``.
* ``neb``: ``NudgedElasticBand.relax`` with progress lines and ``.npz`` checkpoints.
* ``saddle``: ``certify_saddle`` (|grad E|, lowest eigenvalues, Morse index), ``refine_saddle`` (Newton).
"""

from .forces import arc_length, improved_tangents, neb_forces
from .interpolation import interpolate, radial_bias
from .neb import NEBResult, NudgedElasticBand
from .optimizers import FIRE, MinimizeResult, QuickMin, estimate_max_curvature, make_optimizer, minimize
from .saddle import RefineResult, SaddleCertificate, certify_saddle, refine_saddle

__all__ = [
    "NudgedElasticBand", "NEBResult", "FIRE", "QuickMin", "make_optimizer", "minimize", "MinimizeResult",
    "estimate_max_curvature", "interpolate", "radial_bias", "neb_forces", "improved_tangents", "arc_length",
    "certify_saddle", "SaddleCertificate", "refine_saddle", "RefineResult",
]
