"""Physics checks: pure bending into a cylinder, curvature read-outs, cantilever under Newton."""

import numpy as np
import pytest

import ddg_shell as ds


def _bend_into_cylinder(X, rho):
    """Isometric map of the flat strip (x, y, 0) onto a cylinder of radius rho (axis along y)."""
    phi = X[:, 0] / rho
    return np.column_stack([rho * np.sin(phi), X[:, 1], rho * (1 - np.cos(phi))])


def test_bending_energy_of_a_strip_rolled_into_a_cylinder():
    """W_bend -> D / (2 rho^2) * area as the mesh refines; W_stretch negligible (nu = 0.3)."""
    L, b, rho = 1.0, 0.5, 0.8
    mat = ds.Material(E=1.0e3, nu=0.3, thickness=0.01)
    exact = mat.bending_stiffness / (2 * rho**2) * L * b
    errors, stretch_ratio = [], []
    for h in (0.1, 0.05, 0.025):
        mesh = ds.mesh.strip(L, b, h)
        shell = ds.ShellEnergy(mesh, mat)
        es, eb = shell.energy_parts(_bend_into_cylinder(mesh.X, rho))
        errors.append(abs(eb / exact - 1))
        stretch_ratio.append(es / eb)
    assert errors[2] < errors[0]
    assert errors[2] < 0.05  # boundary edges carry no bending: an O(h) deficit
    # straight edges are chords of the arc: strain ~ (h/rho)^2/24, so W_s/W_b ~ h^4
    assert stretch_ratio[2] < 1e-3
    assert stretch_ratio[0] / stretch_ratio[2] > 64


def test_cylinder_and_sphere_read_curvature_minus_one_over_R():
    """Outward normals: principal curvatures -1/R (positive = bending toward the normal)."""
    R = 2.0
    # structured cylinder: every interior face reads (-1/R, 0) to round-off
    patch = ds.mesh.cylindrical_patch(R=R, angle=np.pi / 2, L=2.0, h=0.1, structured=True)
    shell = ds.ShellEnergy(patch, ds.Material(1.0, 0.3, 0.01))
    interior = (patch.adjacent_face >= 0).all(axis=1)
    k = shell.principal_curvatures(patch.X)[interior]
    np.testing.assert_allclose(k[:, 0], -1 / R, rtol=1e-10)
    np.testing.assert_allclose(k[:, 1], 0.0, atol=1e-10)
    # unstructured meshes: per-face values scatter, their area-weighted means do not
    for mesh, expected in (
        (ds.mesh.cylindrical_patch(R=R, angle=np.pi / 2, L=2.0, h=0.1), (-1 / R, 0.0)),
        (ds.mesh.spherical_cap(R=R, theta=np.radians(60), h=0.1), (-1 / R, -1 / R)),
    ):
        shell = ds.ShellEnergy(mesh, ds.Material(1.0, 0.3, 0.01))
        interior = (mesh.adjacent_face >= 0).all(axis=1)
        k = shell.principal_curvatures(mesh.X)[interior]
        w = shell.face_area[interior] / shell.face_area[interior].sum()
        mean_curvature = w @ k.sum(axis=1) / 2
        assert mean_curvature == pytest.approx(sum(expected) / 2, rel=0.01)
        trace = np.trace(shell.curvature_tensors(mesh.X)[interior], axis1=1, axis2=2)
        assert w @ trace == pytest.approx(sum(expected), rel=0.01)


def _convergence_order(history):
    """Observed order from the last three residuals, dropping a tail that stagnated at round-off."""
    e = list(history)
    while len(e) > 3 and e[-1] > 0.5 * e[-2]:
        e.pop()
    e0, e1, e2 = e[-3:]
    return np.log(e2 / e1) / np.log(e1 / e0)


def test_cantilever_tip_deflection_and_quadratic_newton():
    """Spec 2.4: L = 10, b = 1, t = 0.1, E = 1.2e6, nu = 0, P = 0.1, band clamp; ~250 vertices."""
    L, b, t, E, P = 10.0, 1.0, 0.1, 1.2e6, 0.1
    mesh = ds.mesh.strip(L, b, h=0.25)
    assert 200 <= mesh.n_vertices <= 300
    w_band = 2 * mesh.mean_edge_length()
    band = ds.band_nodes(mesh, lambda X: np.isclose(X[:, 0], 0.0), width=w_band)
    tip = np.nonzero(np.isclose(mesh.X[:, 0], L))[0]
    shell = ds.ShellEnergy(mesh, ds.Material(E, 0.0, t))
    result = ds.solve(shell + ds.NodalLoad.total(mesh, tip, (0, 0, -P)), ds.Clamp(mesh, band))
    assert result.converged
    w_ref = P * (L - w_band) ** 3 / (3 * E * b * t**3 / 12)
    w_tip = -result.x[tip, 2].mean()
    assert w_tip / w_ref == pytest.approx(1.0, abs=0.02)
    assert _convergence_order(result.residual_history) > 1.8
    # reactions balance the load; the clamp moment is P times the deformed lever arm
    assert result.reactions(band).sum(axis=0) == pytest.approx([0, 0, P], abs=1e-9)
    M = result.reaction_moment(band, [0, 0, 0])
    arm = result.x[tip, 0].mean()
    assert M[1] == pytest.approx(-P * arm, rel=1e-6)


def test_folded_edges_are_detected(plate_mesh):
    shell = ds.ShellEnergy(plate_mesh, ds.Material(1.0, 0.3, 0.01))
    assert len(shell.folded_edges(plate_mesh.X)) == 0
    x = plate_mesh.X.copy()
    fold = x[:, 0] > 0.5
    x[fold, 2] = -(x[fold, 0] - 0.5) * 3.0  # bend the right part down by ~72 deg: no fold past 90
    x[fold, 0] = 0.5 + (x[fold, 0] - 0.5) * 0.3
    assert len(shell.folded_edges(x)) == 0
    x2 = plate_mesh.X.copy()
    x2[fold, 0] = 0.5 - (x2[fold, 0] - 0.5) * 0.5  # fold the right part back over the left
    x2[fold, 2] = 0.01
    pairs = shell.folded_edges(x2)
    assert len(pairs) > 0
    assert np.all(plate_mesh.adjacent_face[pairs[:, 0]] .max(axis=1) >= 0)
