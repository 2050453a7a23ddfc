"""Bad input raises a clear, documented error; failed solves keep their last good state."""

import numpy as np
import pytest

import ddg_shell as ds

SQUARE = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0.0]])


def test_degenerate_face():
    X = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0], [0, 1, 0.0]])
    with pytest.raises(ds.MeshError, match="zero area"):
        ds.ShellMesh(X, [[0, 1, 2], [0, 2, 3]])


def test_repeated_vertex_and_bad_index():
    with pytest.raises(ds.MeshError, match="repeat a vertex"):
        ds.ShellMesh(SQUARE, [[0, 1, 1]])
    with pytest.raises(ds.MeshError, match="outside"):
        ds.ShellMesh(SQUARE, [[0, 1, 7]])


def test_non_manifold_edge():
    X = np.vstack([SQUARE, [[0.5, 0.5, 1.0], [0.5, 0.5, -1.0]]])
    faces = [[0, 1, 2], [1, 0, 4], [0, 1, 5]]  # edge (0, 1) shared by three faces
    with pytest.raises(ds.MeshError, match="non-manifold"):
        ds.ShellMesh(X, faces)


def test_inconsistent_orientation():
    with pytest.raises(ds.MeshError, match="inconsistently oriented"):
        ds.ShellMesh(SQUARE, [[0, 1, 2], [0, 2, 3][::-1]])


def test_non_finite_positions():
    X = SQUARE.copy()
    X[2, 1] = np.nan
    with pytest.raises(ds.MeshError, match="not finite at vertices \\[2\\]"):
        ds.ShellMesh(X, [[0, 1, 2], [0, 2, 3]])
    mesh = ds.ShellMesh(SQUARE, [[0, 1, 2], [0, 2, 3]])
    shell = ds.ShellEnergy(mesh, ds.Material(1.0, 0.3, 0.1))
    x = SQUARE.copy()
    x[1, 0] = np.inf
    with pytest.raises(ValueError, match="not finite at vertices \\[1\\]"):
        shell.energy(x)
    with pytest.raises(ValueError, match="shape"):
        shell.energy(np.zeros((3, 3)))


@pytest.mark.parametrize("kwargs, match", [
    (dict(E=1.0, nu=0.5, thickness=0.1), "Poisson"),
    (dict(E=1.0, nu=-1.0, thickness=0.1), "Poisson"),
    (dict(E=0.0, nu=0.3, thickness=0.1), "Young"),
    (dict(E=-2.0, nu=0.3, thickness=0.1), "Young"),
    (dict(E=1.0, nu=0.3, thickness=0.0), "thickness"),
    (dict(E=1.0, nu=np.nan, thickness=0.1), "finite"),
])
def test_material_ranges(kwargs, match):
    with pytest.raises(ds.MaterialError, match=match):
        ds.Material(**kwargs)


def test_per_face_thickness_must_be_positive(plate_mesh):
    t = np.full(plate_mesh.n_faces, 0.1)
    t[3] = -1
    with pytest.raises(ds.MaterialError, match="faces \\[3\\]"):
        ds.ShellEnergy(plate_mesh, ds.Material(1.0, 0.3, 0.1), thickness=t)


def test_constraints_on_missing_or_shared_nodes(plate_mesh):
    with pytest.raises(ds.ConstraintError, match="do not exist"):
        ds.Clamp(plate_mesh, [0, plate_mesh.n_vertices + 5])
    with pytest.raises(ds.ConstraintError, match="claimed by two"):
        ds.ConstraintMap(plate_mesh.n_vertices, [ds.Clamp(plate_mesh, [0, 1]), ds.Clamp(plate_mesh, [1, 2])])
    with pytest.raises(ds.ConstraintError, match="do not exist"):
        ds.NodalLoad(plate_mesh, [-1], (0, 0, 1))


def test_failed_solve_returns_last_good_state(plate_mesh):
    mesh = plate_mesh
    shell = ds.ShellEnergy(mesh, ds.Material(1.0e3, 0.3, 0.01))
    root = ds.band_nodes(mesh, lambda X: np.isclose(X[:, 0], 0.0))
    tip = np.nonzero(np.isclose(mesh.X[:, 0], 1.0))[0]
    load = ds.NodalLoad.total(mesh, tip, (0, 0, -1.0))
    result = ds.solve(shell + load, ds.Clamp(mesh, root), max_iter=2)
    assert not result.converged
    assert "2 iterations" in result.reason
    assert np.all(np.isfinite(result.x)) and np.isfinite(result.energy)
    assert result.energy <= (shell + load).energy(mesh.X)


def test_inverted_state_has_infinite_energy(plate_mesh):
    shell = ds.ShellEnergy(plate_mesh, ds.Material(1.0, 0.3, 0.1))
    f = plate_mesh.faces[0]
    x = plate_mesh.X.copy()
    x[f[2]] = x[f[0]] + (x[f[1]] - x[f[0]]) * 0.5  # collapse face 0
    assert shell.energy(x) == np.inf
    result = ds.solve(shell, None, x_init=x)
    assert not result.converged and "infinite energy" in result.reason
