"""Convergence of the discrete bending energy depends on the triangulation pattern (measured, documented).

Clamped square plate (a = 1, t = 0.01, E = 1e7, nu = 0.3) under a centre force,
against Kirchhoff w = 0.00560 P a_eff^2 / D (Timoshenko & Woinowsky-Krieger,
Table 29), a_eff = a - 2 mean edges (clamp line mid-band).  Single-diagonal
grids and gmsh meshes converge; grids whose diagonals alternate lock the
twisting mode and stay ~25 % too stiff at every size (see
``ddg_shell.mesh.generators``).
"""

import numpy as np
import pytest

import ddg_shell as ds

A, T, E, NU, P = 1.0, 0.01, 1e7, 0.3, 1e-4


def centre_ratio(mesh: ds.ShellMesh) -> float:
    """w / w_Kirchhoff for the centred square ``mesh``."""
    material = ds.Material(E, NU, T)
    rim = ds.band_nodes(mesh, lambda X: np.max(np.abs(X[:, :2]), axis=1) > A / 2 - 1e-9)
    centre = int(np.argmin(np.linalg.norm(mesh.X[:, :2], axis=1)))
    res = ds.solve(ds.ShellEnergy(mesh, material) + ds.NodalLoad(mesh, [centre], (0, 0, -P)), ds.Clamp(mesh, rim))
    a_eff = A - 2.0 * mesh.mean_edge_length()
    return -(res.x[centre, 2] - mesh.X[centre, 2]) / (0.00560 * P * a_eff**2 / material.bending_stiffness)


def square(h: float, structured) -> ds.ShellMesh:
    mesh = ds.mesh.strip(A, A, h, structured=structured)
    return ds.ShellMesh(mesh.X - [A / 2, 0.0, 0.0], mesh.faces)


@pytest.mark.parametrize("structured", [False, True])
def test_clamped_square_plate_converges(structured):
    coarse, fine = (centre_ratio(square(h, structured)) for h in (1 / 16, 1 / 32))
    assert abs(fine - 1) < 0.035           # -3.0 % (single diagonal), -2.4 % (gmsh, h = 1/40)
    assert abs(fine - 1) < abs(coarse - 1)  # and the error falls with h


def test_alternating_diagonals_lock_twist():
    """The measured limitation: 25-27 % too stiff, not improving with refinement."""
    coarse, fine = (centre_ratio(square(h, "alternate")) for h in (1 / 16, 1 / 32))
    assert 0.70 < coarse < 0.78 and 0.70 < fine < 0.78
