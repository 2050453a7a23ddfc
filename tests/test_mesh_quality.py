"""Bad meshes: each works with a warning or fails with an error naming the place."""

import warnings

import numpy as np
import pytest

import ddg_shell as ds
from ddg_shell.mesh import MeshQualityWarning


def _grid(n=4):
    x, y = np.meshgrid(np.linspace(0, 1, n + 1), np.linspace(0, 1, n + 1), indexing="ij")
    X = np.column_stack([x.ravel(), y.ravel(), np.zeros(x.size)])
    idx = np.arange(X.shape[0]).reshape(n + 1, n + 1)
    faces = []
    for i in range(n):
        for j in range(n):
            a, b, c, d = idx[i, j], idx[i + 1, j], idx[i + 1, j + 1], idx[i, j + 1]
            faces += [[a, b, c], [a, c, d]]
    return X, np.array(faces)


def test_sliver_warns_with_face_index():
    X, faces = _grid()
    X = X.copy()
    X[6, 1] += 0.24  # squash faces around vertex 6 toward a 1 degree angle
    with pytest.warns(MeshQualityWarning, match="slivers"):
        mesh = ds.ShellMesh(X, faces)
    assert mesh.min_angles().min() < 5
    shell = ds.ShellEnergy(mesh, ds.Material(1.0, 0.3, 0.01))
    assert np.isfinite(shell.energy(mesh.X + 0.01))  # still usable


def test_unreferenced_vertex_warns_and_can_be_removed():
    X, faces = _grid()
    X = np.vstack([X, [[5.0, 5.0, 0.0]]])
    with pytest.warns(MeshQualityWarning, match=f"vertices \\[{len(X) - 1}\\]"):
        mesh = ds.ShellMesh(X, faces)
    clean = mesh.without_unreferenced()
    assert clean.n_vertices == len(X) - 1 and clean.unreferenced_vertices().size == 0


def test_duplicate_vertices_warn_and_merge():
    X, faces = _grid(2)
    # cut the mesh along x = 0.5 by duplicating the vertices of that line for the right half
    line = np.nonzero(np.isclose(X[:, 0], 0.5))[0]
    copies = np.arange(len(X), len(X) + len(line))
    X2 = np.vstack([X, X[line]])
    faces2 = faces.copy()
    right = X[faces].mean(axis=1)[:, 0] > 0.5
    for v, c in zip(line, copies):
        faces2[right & np.isin(faces2, v).any(1)] = np.where(faces2[right & np.isin(faces2, v).any(1)] == v, c,
                                                             faces2[right & np.isin(faces2, v).any(1)])
    with pytest.warns(MeshQualityWarning, match="coincide"):
        cracked = ds.ShellMesh(X2, faces2)
    assert len(cracked.boundary_edges) > len(ds.ShellMesh(X, faces).boundary_edges)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        merged = cracked.merge_duplicate_vertices()
    assert merged.n_vertices == len(X)
    assert len(merged.boundary_edges) == len(ds.ShellMesh(X, faces).boundary_edges)


def test_flipped_face_names_the_face():
    X, faces = _grid()
    faces = faces.copy()
    faces[5] = faces[5][::-1]
    with pytest.raises(ds.MeshError, match="faces \\[.*5.*\\]"):
        ds.ShellMesh(X, faces)


def test_hole_and_graded_mesh_work():
    X, faces = _grid(6)
    centre = X[faces].mean(axis=1)
    hole = np.linalg.norm(centre[:, :2] - 0.5, axis=1) < 0.2
    with pytest.warns(MeshQualityWarning, match="belong to no face"):
        mesh = ds.ShellMesh(X, faces[~hole]).without_unreferenced()
    assert mesh.n_faces < len(faces)
    shell = ds.ShellEnergy(mesh, ds.Material(1.0, 0.3, 0.01))
    assert abs(shell.energy(mesh.X)) < 1e-15
    graded = X.copy()
    graded[:, 0] = graded[:, 0] ** 3  # cells shrink 30x toward x = 0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MeshQualityWarning)
        gmesh = ds.ShellMesh(graded, faces)
    shell = ds.ShellEnergy(gmesh, ds.Material(1.0, 0.3, 0.01))
    rng = np.random.default_rng(0)
    x = gmesh.X + 1e-3 * rng.standard_normal(gmesh.X.shape)
    assert np.isfinite(shell.energy(x))


@pytest.mark.parametrize("height, refused", [(2e-4, False), (2e-6, True)])
def test_needle_faces_below_the_energy_resolution_are_refused(height, refused):
    """A needle of relative area 2A/l^2 = height: 1e-4 is usable (a sliver warning), 1e-6 is refused
    (a rigid rotation would cost ~1e-3 of a 1 % stretch in round-off)."""
    X = np.array([[0, 0, 0], [1, 0, 0], [0.5, height, 0.0], [0.5, -0.8, 0.0]]) + 1.0
    faces = [[0, 1, 2], [0, 3, 1]]
    if refused:
        with pytest.raises(ds.MeshError, match="relative area"):
            ds.ShellMesh(X, faces)
        return
    with pytest.warns(MeshQualityWarning, match="slivers"):
        mesh = ds.ShellMesh(X, faces)
    shell = ds.ShellEnergy(mesh, ds.Material(1.0, 0.3, 0.01))
    R = np.array([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]])
    stretched = mesh.X * np.array([1.01, 1.0, 1.0])
    assert shell.energy(mesh.X @ R.T) <= 1e-9 * shell.energy(stretched)
