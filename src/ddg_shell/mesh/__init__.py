"""Meshes: the `ShellMesh` container, gmsh-based generators and meshio I/O."""

from .generators import cylinder, cylindrical_patch, disc, spherical_cap, strip, tape_spring, vertices_near
from .io import read_mesh, write_mesh, write_vtu
from .shell_mesh import MeshQualityWarning, ShellMesh

__all__ = [
    "ShellMesh",
    "MeshQualityWarning",
    "strip",
    "disc",
    "tape_spring",
    "spherical_cap",
    "cylinder",
    "cylindrical_patch",
    "vertices_near",
    "read_mesh",
    "write_mesh",
    "write_vtu",
]
