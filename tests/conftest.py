"""Shared fixtures: small curved and flat meshes (gmsh-built, cached per session)."""

import numpy as np
import pytest

import ddg_shell as ds


@pytest.fixture(scope="session")
def cap_mesh():
    """Spherical cap, R = 1, polar angle 50 deg, ~100 vertices, with a boundary."""
    return ds.mesh.spherical_cap(R=1.0, theta=np.radians(50), h=0.15)


@pytest.fixture(scope="session")
def cylinder_patch_mesh():
    """Cylindrical patch, R = 1, 90 deg wide, length 1, ~100 vertices."""
    return ds.mesh.cylindrical_patch(R=1.0, angle=np.pi / 2, L=1.0, h=0.15)


@pytest.fixture(scope="session")
def plate_mesh():
    """Flat unit strip, ~80 vertices."""
    return ds.mesh.strip(L=1.0, b=0.6, h=0.12)


@pytest.fixture(scope="session")
def load_script():
    """``load_script("examples/01_cantilever.py")``: import a script of the repository by path.

    The module is registered in ``sys.modules`` (dataclasses and pickling look it up by name).
    """
    import importlib.util
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]

    def load(relative: str):
        path = root / relative
        name = "script_" + path.stem
        spec = importlib.util.spec_from_file_location(name, path)
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        spec.loader.exec_module(module)
        return module

    return load
