"""Invariances: rest state, rigid motions, null space of the Hessian at rest."""

import numpy as np
import pytest

import ddg_shell as ds
from ddg_shell.constraints import rotation_matrix


@pytest.mark.parametrize("mesh_name", ["cap_mesh", "cylinder_patch_mesh", "plate_mesh"])
def test_rest_state_has_zero_energy_and_force(request, mesh_name):
    mesh = request.getfixturevalue(mesh_name)
    shell = ds.ShellEnergy(mesh, ds.Material(E=100.0, nu=0.3, thickness=0.05))
    energy, grad, _ = shell.evaluate(mesh.X, 1)
    assert abs(energy) < 1e-14
    assert np.abs(grad).max() < 1e-12


@pytest.mark.parametrize("mesh_name", ["cap_mesh", "cylinder_patch_mesh"])
def test_rigid_motion_costs_nothing(request, mesh_name):
    mesh = request.getfixturevalue(mesh_name)
    shell = ds.ShellEnergy(mesh, ds.Material(E=100.0, nu=0.3, thickness=0.05))
    R = rotation_matrix([0.3, -1.0, 0.7], 1.1)
    x = mesh.X @ R.T + np.array([2.0, -1.0, 0.5])
    # reference scale: energy of a 1 % stretch
    stretched = shell.energy(mesh.X * 1.01)
    energy, grad, _ = shell.evaluate(x, 1)
    assert abs(energy) < 1e-12 * stretched
    assert np.abs(grad).max() < 1e-10 * np.abs(shell.gradient(mesh.X * 1.01)).max()


def test_hessian_at_rest_has_exactly_six_rigid_null_modes(cap_mesh):
    shell = ds.ShellEnergy(cap_mesh, ds.Material(E=1.0, nu=0.3, thickness=0.05))
    H = shell.hessian(cap_mesh.X).toarray()
    eig = np.linalg.eigvalsh(H)
    scale = eig[-1]
    n_zero = int(np.sum(np.abs(eig) < 1e-9 * scale))
    assert n_zero == 6
    assert eig[6] > 1e-7 * scale  # the seventh is a genuine stiffness
    assert eig[0] > -1e-9 * scale  # positive semi-definite at rest


def test_all_modes_agree_bit_for_bit_and_rest_gradient_is_zero(cap_mesh):
    """Energy and gradient do not depend on whether the Hessian is requested (one normal table)."""
    shell = ds.ShellEnergy(cap_mesh, ds.Material(E=1.0, nu=0.3, thickness=0.05))
    x = cap_mesh.X + 1e-2 * np.random.default_rng(3).standard_normal(cap_mesh.X.shape)
    e0, _, _ = shell.evaluate(x, 0)
    e1, g1, _ = shell.evaluate(x, 1)
    e2, g2, _ = shell.evaluate(x, 2)
    assert e0 == e1 == e2 and np.array_equal(g1, g2)
    for order in (1, 2):
        assert not np.any(shell.evaluate(cap_mesh.X, order)[1])
