"""Exceptions raised by ddg_shell. All derive from ``ValueError`` for bad input."""


class DDGShellError(Exception):
    """Base class of ddg_shell's own errors."""


class MeshError(DDGShellError, ValueError):
    """The mesh is unusable: degenerate faces, non-manifold or inconsistently oriented edges, bad indices."""


class MaterialError(DDGShellError, ValueError):
    """Material parameters outside their admissible range."""


class ConstraintError(DDGShellError, ValueError):
    """A boundary condition refers to missing nodes or conflicts with another."""


class CheckpointError(DDGShellError, ValueError):
    """A checkpoint or saved result cannot be used: truncated or corrupt; the message names the file."""


class CheckpointMismatch(CheckpointError):
    """A checkpoint was written for another problem (mesh, material, forms, constraints or settings differ)."""
