"""The scikit-fem P1 mass operators on the reference surface (`ddg_shell.operators`)."""

from __future__ import annotations

import numpy as np
import pytest

import ddg_shell as ds
from ddg_shell import operators as op
from ddg_shell.errors import MeshError

REL = 1e-12


@pytest.fixture(scope="module", params=["cap", "cylinder"])
def curved(request):
    """A curved mesh moved off the origin, so that every first moment is of the size of the area."""
    if request.param == "cap":
        m = ds.mesh.spherical_cap(R=1.0, theta=np.pi / 3, h=0.12)
    else:
        m = ds.mesh.cylinder(R=1.0, L=2.0, h=0.2)
    return ds.ShellMesh(m.X + np.array([0.3, -0.7, 2.0]), m.faces)


def _face_moments(mesh, rho):
    """Closed forms on the piecewise flat surface: (int rho dA, int rho x dA, int rho x x^T dA)."""
    A = rho * mesh.face_areas()
    P = mesh.X[mesh.faces]  # (F, 3 corners, 3)
    centroid = P.mean(axis=1)
    # int over a triangle of x x^T = A/12 (sum_k P_k P_k^T + 9 c c^T)
    second = (np.einsum("fki,fkj->fij", P, P) + 9 * np.einsum("fi,fj->fij", centroid, centroid)) / 12
    return A.sum(), A @ centroid, np.einsum("f,fij->ij", A, second)


def test_mass_integrates_constants_linears_and_quadratics_exactly(curved):
    """1^T M 1 = area, 1^T M X = first moments, X^T M X = second moments (P1 x P1 is quadratic)."""
    rng = np.random.default_rng(0)
    rho = rng.uniform(0.5, 2.0, curved.n_faces)
    area, first, second = _face_moments(curved, rho)
    M = op.scalar_mass_matrix(curved, rho)
    one = np.ones(curved.n_vertices)
    assert abs(one @ M @ one - area) <= REL * area
    np.testing.assert_allclose(one @ M @ curved.X, first, rtol=REL)
    np.testing.assert_allclose(curved.X.T @ (M @ curved.X), second, rtol=REL)


def test_lumped_mass_is_the_row_sums(curved):
    """Lumped: the consistent mass's row sums, rho * area / 3 from each face to each of its vertices."""
    rho = np.linspace(1.0, 3.0, curved.n_faces)
    lumped = op.scalar_mass_matrix(curved, rho, lumped=True)
    expected = np.bincount(curved.faces.ravel(), np.repeat(rho * curved.face_areas() / 3, 3), curved.n_vertices)
    assert lumped.nnz == curved.n_vertices
    np.testing.assert_allclose(lumped.diagonal(), expected, rtol=REL)
    consistent = op.scalar_mass_matrix(curved, rho)
    np.testing.assert_allclose(np.asarray(consistent.sum(axis=1)).ravel(), expected, rtol=REL)


def test_per_face_density_matches_the_closed_form_element_matrix():
    """Second method: the textbook P1 element mass rho A / 12 [[2,1,1],[1,2,1],[1,1,2]] summed by hand."""
    mesh = ds.mesh.spherical_cap(R=2.0, theta=0.8, h=0.4)
    rho = np.random.default_rng(1).uniform(0.1, 5.0, mesh.n_faces)
    local = (np.ones((3, 3)) + np.eye(3)) / 12
    expected = np.zeros((mesh.n_vertices, mesh.n_vertices))
    np.add.at(expected, (mesh.faces[:, :, None], mesh.faces[:, None, :]),
              (rho * mesh.face_areas())[:, None, None] * local)
    M = op.scalar_mass_matrix(mesh, rho).toarray()
    np.testing.assert_allclose(M, expected, rtol=REL, atol=REL * np.abs(expected).max())


def test_mass_is_symmetric_positive_definite_and_block_diagonal(curved):
    """M = M^T, its smallest eigenvalue positive; the (3N, 3N) mass is M (x) I3 in DOFs 3 i + c."""
    if curved.n_vertices > 600:
        pytest.skip("dense eigenvalues on the small mesh only")
    M = op.scalar_mass_matrix(curved)
    assert abs(M - M.T).max() == 0
    eig = np.linalg.eigvalsh(M.toarray())
    assert eig[0] > 1e-3 * eig[-1]  # P1 mass on a shape-regular mesh: condition number O(10)
    M3 = op.mass_matrix(curved)
    assert M3.shape == (3 * curved.n_vertices,) * 2
    for c in range(3):
        assert abs(M3[c::3, c::3] - M).max() == 0
        assert M3[c::3, (c + 1) % 3::3].nnz == 0
    v = np.random.default_rng(2).standard_normal((curved.n_vertices, 3))
    np.testing.assert_allclose(v.ravel() @ M3 @ v.ravel(), np.einsum("ic,ic->", v, M @ v), rtol=REL)


def test_reference_layout_is_isometric(curved):
    """Each laid-out face keeps its reference edge lengths and area, counter-clockwise; the gather map is faces.ravel()."""
    layout = op.reference_layout(curved)
    p = layout.mesh.p[:, layout.mesh.t].T  # (F, 3, 2)
    P = curved.X[curved.faces]
    for i in range(3):
        j = (i + 1) % 3
        np.testing.assert_allclose(np.linalg.norm(p[:, j] - p[:, i], axis=1),
                                   np.linalg.norm(P[:, j] - P[:, i], axis=1), rtol=1e-13)
    e1, e2 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
    signed = 0.5 * (e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])
    np.testing.assert_allclose(signed, curved.face_areas(), rtol=1e-13)  # positively oriented, same area
    np.testing.assert_array_equal(layout.vertex, curved.faces.ravel())


@pytest.mark.parametrize("bad", [np.ones(3), -1.0, np.nan])
def test_bad_density_is_refused(bad):
    mesh = ds.mesh.disc(R=1.0, h=0.5)
    with pytest.raises(MeshError, match="areal_density"):
        op.scalar_mass_matrix(mesh, bad)
