"""ddg_shell: discrete Kirchhoff-Love (Koiter) shells on triangle meshes.

Nodal positions are the only unknowns; the energy is a Neo-Hookean stretching
term plus a quadratic bending term of a mid-edge-normal second fundamental
form, with exact gradients and Hessians.  See README.md for a walk-through.
"""

from . import constraints, dynamics, mesh, operators, post, shell, solvers, symmetry
from .constraints import (Clamp, ConstraintMap, PrescribedRotation, RigidBlock, RigidTranslation, band_nodes,
                          reaction_forces, reaction_moment)
from .errors import ConstraintError, DDGShellError, MaterialError, MechanismWarning, MeshError
from .forms import Form, FormSum, NodalLoad, ShellEnergy, Springs
from .loads import BodyLoad, FollowerMoment, LineLoad, Pressure, solve_at_volume
from .materials import Material
from .mesh import ShellMesh
from .solvers import SolveResult, continuation, solve
from .symmetry import MirroredMesh, SymmetricShellEnergy, SymmetryPlane

__all__ = [
    "mesh", "constraints", "operators", "symmetry", "solvers", "post", "shell", "ShellMesh", "Material", "Form", "FormSum", "ShellEnergy", "NodalLoad",
    "Springs", "Pressure", "BodyLoad", "LineLoad", "FollowerMoment", "solve_at_volume", "loads", "Clamp", "RigidBlock", "RigidTranslation", "PrescribedRotation", "ConstraintMap", "band_nodes",
    "SymmetryPlane", "SymmetricShellEnergy", "MirroredMesh",
    "reaction_forces", "reaction_moment", "solve", "SolveResult", "continuation",
    "DDGShellError", "MeshError", "MaterialError", "ConstraintError", "MechanismWarning",
]
__version__ = "0.1.0"
