"""The form layer of the shell energy: geometry, densities, assembler (see each module).

``ShellEnergy(mesh, material, law=...)`` takes any ``Density``: the built-ins
below or your own from a sympy expression (``density_from_expression``).
"""

from .codegen import density_from_expression, invariants
from .densities import (Density, incompressible_neo_hookean, linear_koiter, mooney_rivlin, neo_hookean,
                        saint_venant_kirchhoff)

__all__ = ["Density", "density_from_expression", "invariants", "neo_hookean", "saint_venant_kirchhoff",
           "mooney_rivlin", "incompressible_neo_hookean", "linear_koiter"]
