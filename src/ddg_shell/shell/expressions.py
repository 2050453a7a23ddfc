"""The shipped densities written as sympy expressions (built and cached by ``codegen``; see ``densities``).

Each entry gives ``(W_s, W_b)`` in the invariants of ``C = A^-1 a`` and
``K = A^-1 (b - b*)``; ``lam`` is the plane-stress constant
``E nu / (1 - nu^2)`` of ``Material``.  The incompressible membranes are
condensed exactly under plane stress (``lambda_3^2 = 1 / det C``):

* Mooney-Rivlin ``c10 (I1 - 3) + c01 (I2 - 3)`` with ``I1 = tr C + 1/det C``,
  ``I2 = det C + tr C / det C``;
* incompressible Neo-Hookean: ``c01 = 0``, ``c10 = mu / 2``;

and bend like an incompressible plate (nu = 1/2: ``lam = 2 mu``, with
``mu = 2 (c10 + c01)`` for Mooney-Rivlin).
"""

from __future__ import annotations

from functools import lru_cache

from .codegen import density_from_expression, invariants


def _quadratic_bending(v, mu, lam):
    """``lam/2 (tr K)^2 + mu tr K^2`` (spec eq. 2.6)."""
    return lam / 2 * v.trK**2 + mu * v.trK2


def expressions(name: str):
    """``(W_s, W_b)`` sympy expressions of the shipped density ``name``."""
    import sympy

    v = invariants()
    if name == "neo_hookean":  # spec eq. 2.5: tr g - 2 - ln det g, J = sqrt(det g)
        return (v.mu / 2 * (v.trC - 2 - sympy.log(v.detC)) + v.lam / 2 * (sympy.sqrt(v.detC) - 1) ** 2,
                _quadratic_bending(v, v.mu, v.lam))
    if name == "saint_venant_kirchhoff":  # Green strain E = (C - I)/2: tr E = (tr C - 2)/2, tr E^2 = tr (C - I)^2 / 4
        tr_E = (v.trC - 2) / 2
        tr_E2 = (v.trC2 - 2 * v.trC + 2) / 4
        return v.lam / 2 * tr_E**2 + v.mu * tr_E2, _quadratic_bending(v, v.mu, v.lam)
    if name == "mooney_rivlin":
        c10, c01 = sympy.symbols("c10 c01")
        mu = 2 * (c10 + c01)
        return (c10 * (v.trC + 1 / v.detC - 3) + c01 * (v.detC + v.trC / v.detC - 3),
                _quadratic_bending(v, mu, 2 * mu))
    if name == "incompressible_neo_hookean":
        return v.mu / 2 * (v.trC + 1 / v.detC - 3), _quadratic_bending(v, v.mu, 2 * v.mu)
    raise ValueError(f"no shipped density {name!r}")


@lru_cache(maxsize=None)
def build(name: str):
    """The compiled ``Density`` of the shipped expression ``name`` (once per process; on disk across processes)."""
    return density_from_expression(*expressions(name), name=name)
