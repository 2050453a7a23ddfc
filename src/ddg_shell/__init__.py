"""ddg_shell: discrete Kirchhoff-Love shells on triangle meshes."""

from . import mesh
from .errors import ConstraintError, DDGShellError, MaterialError, MeshError
from .mesh import ShellMesh

__all__ = ["mesh", "ShellMesh", "DDGShellError", "MeshError", "MaterialError", "ConstraintError"]
__version__ = "0.1.0"
