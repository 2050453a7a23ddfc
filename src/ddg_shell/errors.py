"""Exceptions raised by ddg_shell. All derive from ``ValueError`` for bad input."""


class DDGShellError(Exception):
    """Base class of ddg_shell's own errors."""


class MeshError(DDGShellError, ValueError):
    """The mesh is unusable: degenerate faces, non-manifold or inconsistently oriented edges, bad indices."""


class MaterialError(DDGShellError, ValueError):
    """Material parameters outside their admissible range."""


class ConstraintError(DDGShellError, ValueError):
    """A boundary condition refers to missing nodes or conflicts with another."""


class SettingError(DDGShellError, ValueError):
    """An option or environment setting names something that does not exist (e.g. an unknown ch5 cell key)."""


class MechanismWarning(UserWarning):
    """The constraints leave rigid-body modes free and the load does work on them (no equilibrium holds them)."""


class CheckpointError(DDGShellError, ValueError):
    """A checkpoint or saved result cannot be used: truncated or corrupt; the message names the file."""


class CheckpointMismatch(CheckpointError):
    """A checkpoint was written for another problem (mesh, material, forms, constraints or settings differ)."""


class MissingExtraError(DDGShellError, ImportError):
    """An optional dependency of a feature is not installed (the message names the pip extra)."""


def optional_import(module: str, extra: str, feature: str):
    """Import and return ``module`` (e.g. ``"pypardiso"``, ``"dask.distributed"``), an optional dependency.

    Raises ``MissingExtraError`` saying which ``feature`` needs it and how to
    install it: ``pip install "ddg_shell[<extra>]"``.
    """
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError as err:
        raise MissingExtraError(f"{feature} needs the optional package {module.split('.')[0]!r}, which is not "
                                f"installed: pip install \"ddg_shell[{extra}]\" (or pip install -e \".[{extra}]\" "
                                f"in a source checkout)") from err
