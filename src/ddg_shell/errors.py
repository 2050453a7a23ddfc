"""Exceptions raised by ddg_shell. All derive from ``ValueError`` for bad input."""


class DDGShellError(Exception):
    """Base class of ddg_shell's own errors."""


class MeshError(DDGShellError, ValueError):
    """The mesh is unusable: degenerate faces, non-manifold or inconsistently oriented edges, bad indices."""


class MaterialError(DDGShellError, ValueError):
    """Material parameters outside their admissible range."""


class ConstraintError(DDGShellError, ValueError):
    """A boundary condition refers to missing nodes or conflicts with another."""
