"""Tests of the mesh generators (`ddg_shell.mesh.generators`) and meshio I/O."""

from __future__ import annotations

import math
import threading
import warnings
from dataclasses import dataclass
from typing import Callable

import meshio
import numpy as np
import pytest

from ddg_shell.errors import MeshError
from ddg_shell.mesh import (
    ShellMesh,
    cylinder,
    cylindrical_patch,
    disc,
    read_mesh,
    spherical_cap,
    strip,
    tape_spring,
    vertices_near,
    write_mesh,
    write_vtu,
)

TOL = 1e-12


@dataclass
class Case:
    """A generator call with its analytic geometry (all in the mesh's length units)."""

    make: Callable[[float, bool], ShellMesh]  # (h, structured) -> mesh
    h: float
    area: float
    chi: int
    normal: Callable[[np.ndarray], np.ndarray]  # expected (unnormalized) normal at points (k, 3)
    on_boundary: Callable[[ShellMesh], np.ndarray]  # (N,) bool: vertex lies on the analytic boundary
    geometry: Callable[[ShellMesh], None]  # extra assertions on positions / chart


def _chart_box(u0, u1, v0, v1, periodic_u=False):
    def on_boundary(m):
        u, v = m.chart.T
        tol = 1e-9 * max(u1 - u0, v1 - v0)
        sides = (np.abs(v - v0) < tol) | (np.abs(v - v1) < tol)
        if not periodic_u:
            sides |= (np.abs(u - u0) < tol) | (np.abs(u - u1) < tol)
        return sides

    return on_boundary


def _chart_radius(radius):
    return lambda m: np.abs(np.hypot(*m.chart.T) - radius) < 1e-9 * radius


# ---------------------------------------------------------------- geometries
L_S, B_S = 2.0, 1.0


def _strip_geometry(m):
    assert np.allclose(m.X[:, :2], m.chart, atol=0, rtol=0)
    assert np.all(m.X[:, 2] == 0)
    assert m.X[:, 0].min() == 0 and m.X[:, 0].max() == L_S
    assert m.X[:, 1].min() == -B_S / 2 and m.X[:, 1].max() == B_S / 2


R_D = 1.0


def _disc_geometry(m):
    assert np.all(m.X[:, 2] == 0)
    r = np.hypot(m.X[:, 0], m.X[:, 1])
    assert r.max() <= R_D * (1 + TOL)
    assert np.allclose(r[m.boundary_vertices], R_D, rtol=TOL, atol=0)
    assert np.any(np.all(m.X == 0, axis=1)), "the centre must be a vertex"


L_T, R_T, A_T = 2.0, 1.0, 2.0
BOTTOM_T = -R_T * (1 - math.cos(A_T / 2))


def _tape_geometry(m):
    x, y, z = m.X.T
    zc = R_T * math.cos(A_T / 2)  # centre of the cross-section arc
    assert np.allclose(np.hypot(y, z - zc), R_T, rtol=TOL, atol=0)
    assert np.allclose(x, m.chart[:, 0], rtol=0, atol=TOL)
    assert np.allclose(y, R_T * np.sin(m.chart[:, 1] / R_T), rtol=0, atol=TOL)
    rim = np.abs(np.abs(m.chart[:, 1]) - R_T * A_T / 2) < 1e-9
    assert np.allclose(z[rim], 0, atol=TOL) and rim.sum() > 0
    assert z.max() <= TOL
    assert BOTTOM_T - TOL <= z.min() <= BOTTOM_T + 0.1**2 / R_T  # within one sagitta of the bottom


R_C, TH_C = 1.0, 1.2
CENTRE_C = np.array([0.0, 0.0, -R_C * math.cos(TH_C)])


def _cap_geometry(m):
    d = np.linalg.norm(m.X - CENTRE_C, axis=1)
    assert np.allclose(d, R_C, rtol=TOL, atol=0)
    assert np.allclose(m.X[m.boundary_vertices, 2], 0, atol=TOL)
    apex = np.array([0, 0, R_C * (1 - math.cos(TH_C))])
    assert np.linalg.norm(m.X - apex, axis=1).min() < TOL, "the apex must be a vertex"
    polar = np.arccos(np.clip((m.X[:, 2] - CENTRE_C[2]) / R_C, -1, 1))
    assert np.allclose(np.hypot(*m.chart.T), R_C * polar, atol=1e-9)


R_Y, L_Y = 1.0, 3.0


def _cylinder_geometry(m):
    x, y, z = m.X.T
    assert np.allclose(np.hypot(x, z), R_Y, rtol=TOL, atol=0)
    assert y.min() == 0 and y.max() == L_Y
    assert np.all((m.chart[:, 0] >= 0) & (m.chart[:, 0] < 2 * math.pi * R_Y))
    by = m.X[m.boundary_vertices, 1]
    assert np.all((by == 0) | (by == L_Y)), "closed: only the end circles are boundary"
    # No duplicate vertices (the seam is merged).
    from scipy.spatial import cKDTree

    assert not cKDTree(m.X).query_pairs(1e-9 * R_Y)
    idx = vertices_near(m, [[0, L_Y / 2, R_Y], [0, L_Y / 2, -R_Y]], tol=1e-12)
    assert len(set(idx.tolist())) == 2


R_P, ANG_P, L_P = 1.0, 2.0, 3.0


def _patch_geometry(m):
    x, y, z = m.X.T
    assert np.allclose(np.hypot(x, z), R_P, rtol=TOL, atol=0)
    phi = np.arctan2(x, z)
    assert np.all(np.abs(phi) <= ANG_P / 2 + TOL)
    assert np.allclose(m.chart[:, 0], R_P * phi, atol=1e-9)
    assert y.min() == 0 and y.max() == L_P


CASES = {
    "strip": Case(
        lambda h, s: strip(L_S, B_S, h, structured=s), 0.1, L_S * B_S, 1,
        lambda p: np.tile([0.0, 0.0, 1.0], (len(p), 1)),
        _chart_box(0, L_S, -B_S / 2, B_S / 2), _strip_geometry,
    ),
    "disc": Case(
        lambda h, s: disc(R_D, h, structured=s), 0.1, math.pi * R_D**2, 1,
        lambda p: np.tile([0.0, 0.0, 1.0], (len(p), 1)),
        _chart_radius(R_D), _disc_geometry,
    ),
    "tape_spring": Case(
        lambda h, s: tape_spring(L_T, R_T, A_T, h, structured=s), 0.1, L_T * R_T * A_T, 1,
        # towards the arc's centre of curvature (concave side, +z at the bottom)
        lambda p: np.column_stack([0 * p[:, 0], -p[:, 1], R_T * math.cos(A_T / 2) - p[:, 2]]),
        _chart_box(-L_T / 2, L_T / 2, -R_T * A_T / 2, R_T * A_T / 2), _tape_geometry,
    ),
    "spherical_cap": Case(
        lambda h, s: spherical_cap(R_C, TH_C, h, structured=s), 0.1, 2 * math.pi * R_C**2 * (1 - math.cos(TH_C)), 1,
        lambda p: p - CENTRE_C,
        _chart_radius(R_C * TH_C), _cap_geometry,
    ),
    "cylinder": Case(
        lambda h, s: cylinder(R_Y, L_Y, h, structured=s), 0.2, 2 * math.pi * R_Y * L_Y, 0,
        lambda p: p * [1.0, 0.0, 1.0],
        _chart_box(0, 2 * math.pi * R_Y, 0, L_Y, periodic_u=True), _cylinder_geometry,
    ),
    "cylindrical_patch": Case(
        lambda h, s: cylindrical_patch(R_P, ANG_P, L_P, h, structured=s), 0.2, R_P * ANG_P * L_P, 1,
        lambda p: p * [1.0, 0.0, 1.0],
        _chart_box(-R_P * ANG_P / 2, R_P * ANG_P / 2, 0, L_P), _patch_geometry,
    ),
}


@pytest.fixture(scope="module")
def meshes():
    """Each case meshed once per (structured, h-refinement) combination."""
    cache = {}

    def get(name, structured, refine=1):
        key = (name, structured, refine)
        if key not in cache:
            case = CASES[name]
            cache[key] = case.make(case.h / refine, structured)
        return cache[key]

    return get


PARAMS = [pytest.param(n, s, id=f"{n}-{'structured' if s else 'unstructured'}") for n in CASES for s in (False, True)]


# ---------------------------------------------------------------- generators
@pytest.mark.parametrize("name, structured", PARAMS)
def test_generator_topology(meshes, name, structured):
    m, case = meshes(name, structured), CASES[name]
    assert isinstance(m, ShellMesh) and m.chart is not None and m.chart.shape == (m.n_vertices, 2)
    assert np.array_equal(np.unique(m.faces), np.arange(m.n_vertices)), "unreferenced or missing vertices"
    assert m.n_vertices - len(m.edges) + m.n_faces == case.chi
    # adjacent_face is -1 exactly on edges of the analytic boundary.
    on = case.on_boundary(m)
    assert on[m.boundary_edges].all(), "a boundary edge lies inside the domain"
    assert np.isin(np.nonzero(on)[0], m.boundary_vertices).all(), "an analytic-boundary vertex is interior"
    f, i = np.nonzero(m.adjacent_face >= 0)
    assert (m.adjacent_face[m.adjacent_face[f, i]] == f[:, None]).any(axis=1).all(), "adjacency not symmetric"
    assert ((m.opposite_vertex < 0) == (m.adjacent_face < 0)).all()


@pytest.mark.parametrize("name, structured", PARAMS)
def test_generator_geometry(meshes, name, structured):
    m, case = meshes(name, structured), CASES[name]
    case.geometry(m)
    centroids = m.X[m.faces].mean(axis=1)
    assert np.all(np.einsum("ij,ij->i", m.face_normals(), case.normal(centroids)) > 0), "orientation"
    assert abs(m.face_areas().sum() / case.area - 1) < 0.015
    assert 0.7 * case.h < m.mean_edge_length() < 1.3 * case.h


@pytest.mark.parametrize("name, structured", PARAMS)
def test_halving_h_quadruples_vertices(meshes, name, structured):
    ratio = meshes(name, structured, 2).n_vertices / meshes(name, structured).n_vertices
    assert 3.0 < ratio < 5.0


def test_structured_strip_is_a_regular_grid():
    m = strip(2.0, 1.0, 0.25, structured=True)
    assert m.n_vertices == 9 * 5 and m.n_faces == 2 * 8 * 4
    assert np.allclose(np.unique(m.edge_lengths().round(12)), [0.25, math.hypot(0.25, 0.25)])


@pytest.mark.parametrize("axis, load", [("x", [1.5, 1.0, 0.0]), ("z", [1.0, 0.0, 1.5])])
def test_cylinder_axes(axis, load):
    m = cylinder(1.0, 3.0, 0.3, axis=axis)
    k = "xyz".index(axis)
    radial = m.X[m.faces].mean(axis=1)
    radial[:, k] = 0
    assert np.all(np.einsum("ij,ij->i", m.face_normals(), radial) > 0)
    b = m.X[m.boundary_vertices, k]
    assert np.all((b == 0) | (b == 3.0))
    p = np.array([load, load])
    p[1, :] = [-c if j != k else c for j, c in enumerate(load)]
    vertices_near(m, p, tol=1e-12)


def test_cylinder_structured_load_points_with_odd_counts():
    m = cylinder(1.0, 1.1, 0.37, structured=True)  # ceil(1.1/0.37) = 3 rows: raised to 4
    vertices_near(m, [[0, 0.55, 1.0], [0, 0.55, -1.0]], tol=1e-12)


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda: strip(1.0, 1.0, -0.1), "h must be a positive"),
        (lambda: strip(1.0, 0.5, 0.6), "larger than"),
        (lambda: strip(0.0, 1.0, 0.1), "L must be a positive"),
        (lambda: disc(1.0, float("nan")), "h must be a positive"),
        (lambda: tape_spring(1.0, 1.0, 7.0, 0.1), "alpha must lie in"),
        (lambda: spherical_cap(1.0, math.pi, 0.1), "theta must lie in"),
        (lambda: cylinder(1.0, 1.0, 0.1, axis="w"), "axis must be"),
        (lambda: cylinder(0.1, 1.0, 0.3), "larger than"),
        (lambda: cylindrical_patch(1.0, 0.0, 1.0, 0.1), "angle must be a positive"),
    ],
)
def test_generator_argument_errors(call, match):
    with pytest.raises(ValueError, match=match):
        call()


def test_generator_off_main_thread():
    out = []
    t = threading.Thread(target=lambda: out.append(disc(1.0, 0.2)))
    t.start()
    t.join()
    assert len(out) == 1 and out[0].n_faces > 0


def test_generator_keeps_a_callers_gmsh_session():
    import gmsh

    if gmsh.isInitialized():
        pytest.skip("gmsh already initialized elsewhere")
    gmsh.initialize()
    try:
        gmsh.model.add("users_model")
        gmsh.option.setNumber("Mesh.Algorithm", 5)
        strip(1.0, 1.0, 0.2)
        assert gmsh.isInitialized() and gmsh.model.getCurrent() == "users_model"
        assert gmsh.option.getNumber("Mesh.Algorithm") == 5
    finally:
        gmsh.finalize()


def test_vertices_near():
    m = strip(1.0, 1.0, 0.5, structured=True)
    assert vertices_near(m, [0.0, -0.5, 0.0]) == int(np.argmin(np.linalg.norm(m.X - [0, -0.5, 0], axis=1)))
    idx = vertices_near(m, [[1.0, 0.5, 0.0], [0.49, 0.01, 0.0]])
    assert idx.shape == (2,) and np.allclose(m.X[idx[1]], [0.5, 0.0, 0.0])
    with pytest.raises(MeshError, match="no mesh vertex within"):
        vertices_near(m, [[0.49, 0.01, 0.0]], tol=1e-3)
    with pytest.raises(ValueError, match="shape"):
        vertices_near(m, [[0.0, 0.0]])


# ---------------------------------------------------------------------- I/O
@pytest.fixture(scope="module")
def small():
    return cylindrical_patch(1.0, 1.5, 1.0, 0.25)


@pytest.mark.parametrize("ext", ["vtu", "msh"])
def test_mesh_roundtrip(tmp_path, small, ext):
    path = tmp_path / f"m.{ext}"
    write_mesh(path, small)
    back = read_mesh(path)
    np.testing.assert_array_equal(back.X, small.X)
    np.testing.assert_array_equal(back.faces, small.faces)
    if ext == "vtu":
        np.testing.assert_array_equal(back.chart, small.chart)


def test_write_vtu_fields(tmp_path, small):
    n, f = small.n_vertices, small.n_faces
    x = small.X + [0.0, 0.0, 0.1]
    write_vtu(tmp_path / "d.vtu", small, x=x, point_data={"s": np.arange(n), "T": np.ones((n, 3, 3))},
              cell_data={"k": np.linspace(0, 1, f)})
    back = meshio.read(tmp_path / "d.vtu")
    np.testing.assert_allclose(back.points, x)
    np.testing.assert_allclose(back.point_data["displacement"], np.tile([0, 0, 0.1], (n, 1)), atol=1e-15)
    assert back.point_data["T"].shape == (n, 9)
    np.testing.assert_array_equal(back.point_data["s"], np.arange(n))
    np.testing.assert_allclose(back.cell_data["k"][0], np.linspace(0, 1, f))
    write_vtu(tmp_path / "ref.vtu", small)
    assert np.all(meshio.read(tmp_path / "ref.vtu").point_data["displacement"] == 0)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (lambda m: {"x": np.zeros((3, 3))}, "x must have shape"),
        (lambda m: {"point_data": {"a": np.zeros(2)}}, "point field 'a'"),
        (lambda m: {"cell_data": {"c": np.zeros((5, 2))}}, "cell field 'c'"),
        (lambda m: {"point_data": {"displacement": np.zeros((m.n_vertices, 3))}}, "reserved"),
    ],
)
def test_write_vtu_errors(tmp_path, small, kwargs, match):
    with pytest.raises(ValueError, match=match):
        write_vtu(tmp_path / "bad.vtu", small, **kwargs(small))


def test_read_mesh_rejects_quads(tmp_path):
    pts = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [2, 0, 0]], float)
    meshio.write_points_cells(tmp_path / "q.vtu", pts, [("quad", [[0, 1, 2, 3]]), ("triangle", [[1, 4, 2]])])
    with pytest.raises(MeshError, match="quad"):
        read_mesh(tmp_path / "q.vtu")
    meshio.write_points_cells(tmp_path / "l.vtu", pts, [("line", [[0, 1]])])
    with pytest.raises(MeshError, match="line"):
        read_mesh(tmp_path / "l.vtu")


def test_read_mesh_drops_unreferenced_vertices(tmp_path):
    pts = np.array([[0, 0, 0], [9, 9, 9], [1, 0, 0], [0, 1, 0]], float)
    meshio.write_points_cells(tmp_path / "u.vtu", pts, [("triangle", [[0, 2, 3]])])
    with pytest.warns(UserWarning, match="dropping 1 vertices"):
        m = read_mesh(tmp_path / "u.vtu")
    np.testing.assert_array_equal(m.X, pts[[0, 2, 3]])
    np.testing.assert_array_equal(m.faces, [[0, 1, 2]])


def test_read_mesh_reads_gmsh_files_with_boundary_cells(tmp_path):
    import gmsh

    path = str(tmp_path / "g.msh")
    gmsh.initialize()
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.model.occ.addRectangle(0, 0, 0, 1, 1)
        gmsh.model.occ.synchronize()
        gmsh.option.setNumber("Mesh.MeshSizeMax", 0.3)
        gmsh.model.mesh.generate(2)
        gmsh.write(path)
    finally:
        gmsh.finalize()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        m = read_mesh(path)
    assert abs(m.face_areas().sum() - 1.0) < 1e-12
    assert m.face_normals()[:, 2].min() > 0
