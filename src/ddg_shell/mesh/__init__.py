"""Meshes: the `ShellMesh` container, gmsh-based generators and meshio I/O."""

from .generators import (annulus, cylinder, cylindrical_patch, disc, graded_cylinder, sector, spherical_cap, strip,
                         tape_spring, vertices_near)
from .io import read_mesh, write_mesh, write_vtu
from .shell_mesh import MeshQualityWarning, ShellMesh
from .sphere import sphere
from .tags import Tag

__all__ = [
    "ShellMesh",
    "MeshQualityWarning",
    "Tag",
    "strip",
    "disc",
    "tape_spring",
    "spherical_cap",
    "cylinder",
    "cylindrical_patch",
    "sphere",
    "annulus",
    "sector",
    "graded_cylinder",
    "vertices_near",
    "read_mesh",
    "write_mesh",
    "write_vtu",
]
