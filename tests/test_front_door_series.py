"""ParaView time series (post.PVDWriter) from continuation, NEB and the MMA history; ShellMesh.to_meshio/pyvista."""

import xml.etree.ElementTree as ET

import meshio
import numpy as np
import pytest

import ddg_shell as ds
from ddg_shell.paths import FIRE, NudgedElasticBand
from ddg_shell.post import PVDWriter


def read_pvd(path):
    """(timesteps, VTU paths) of a .pvd collection, parsed as XML."""
    root = ET.parse(path).getroot()
    assert root.tag == "VTKFile" and root.get("type") == "Collection"
    sets = root.find("Collection").findall("DataSet")
    return [float(d.get("timestep")) for d in sets], [path.parent / d.get("file") for d in sets]


@pytest.fixture(scope="module")
def cantilever():
    mesh = ds.mesh.strip(L=4.0, b=1.0, h=0.5)
    shell = ds.ShellEnergy(mesh, ds.Material(E=1.2e6, nu=0.0, thickness=0.1))
    root = ds.band_nodes(mesh, lambda X: np.isclose(X[:, 0], 0.0))
    tip = np.nonzero(np.isclose(mesh.X[:, 0], 4.0))[0]
    load = ds.NodalLoad.total(mesh, tip, (0.0, 0.0, -0.5))
    return mesh, shell, load, ds.Clamp(mesh, root)


def test_continuation_writes_one_collection(cantilever, tmp_path):
    mesh, shell, load, clamp = cantilever

    def set_load(v):
        load.scale = v

    with PVDWriter(tmp_path / "path.pvd") as writer:
        run = ds.continuation(set_load, shell + load, clamp, 0.0, 1.0, 0.25, writer=writer)
    assert run.completed
    times, files = read_pvd(tmp_path / "path.pvd")
    np.testing.assert_allclose(times, run.values)  # the load factor is the time: 0.25, 0.5, 0.75, 1
    assert [f.name for f in files] == ["0000.vtu", "0001.vtu", "0002.vtu", "0003.vtu"]
    for f, step in zip(files, run.steps):
        vtu = meshio.read(f)
        np.testing.assert_allclose(vtu.points, step.x, atol=1e-12)
        np.testing.assert_allclose(vtu.point_data["displacement"], step.x - mesh.X, atol=1e-12)
        area = shell.face_area
        assert np.isclose((vtu.cell_data["bending_energy_density"][0] * area).sum(), shell.bending_energy(step.x),
                          rtol=1e-10)
    # the tip deflection grows with the load (a physical sanity check of what was written)
    tip = np.isclose(mesh.X[:, 0], 4.0)
    w = [-meshio.read(f).point_data["displacement"][tip, 2].mean() for f in files]
    assert np.all(np.diff(w) > 0)


def test_pvd_writer_fields_and_refusals(cantilever, tmp_path):
    mesh, shell, _, _ = cantilever
    writer = PVDWriter(tmp_path / "m.pvd")
    writer.write(0.5, mesh, mesh.X, marker=np.arange(mesh.n_vertices), face_id=np.arange(mesh.n_faces))
    times, files = read_pvd(tmp_path / "m.pvd")  # readable before close: rewritten after every state
    assert times == [0.5]
    vtu = meshio.read(files[0])
    np.testing.assert_array_equal(vtu.point_data["marker"], np.arange(mesh.n_vertices))
    np.testing.assert_array_equal(vtu.cell_data["face_id"][0], np.arange(mesh.n_faces))
    assert "k1" not in vtu.cell_data  # a bare mesh has no energy fields
    writer.close()
    with pytest.raises(ValueError, match="closed"):
        writer.write(1.0, mesh, mesh.X)
    with pytest.raises(ValueError, match=r"\.pvd"):
        PVDWriter(tmp_path / "m.vtu")
    with pytest.raises(ValueError, match="finite"):
        PVDWriter(tmp_path / "n.pvd").write(float("nan"), mesh, mesh.X)
    with pytest.raises(ValueError, match="ShellEnergy"):
        PVDWriter(tmp_path / "n.pvd").write(0.0, "mesh", mesh.X)


def test_neb_band_as_series(cantilever, tmp_path):
    """The band's images at their normalized arc length: 0 and 1 at the ends, increasing, energies above E_0."""
    mesh, shell, load, clamp = cantilever
    load.scale = 1.0
    problem = ds.solvers.ReducedProblem(shell + load, clamp)
    q_end = problem.unknowns(ds.solve(shell + load, clamp).x)
    q0 = problem.unknowns(mesh.X)
    images = np.array([q0 + s * (q_end - q0) for s in np.linspace(0.0, 1.0, 5)])
    neb = NudgedElasticBand(problem, images, k_spring=1.0, climb=False)
    result = neb.relax(FIRE(dt=1e-3), tol=1e-30, max_iter=3, writer=PVDWriter(tmp_path / "band.pvd"))
    times, files = read_pvd(tmp_path / "band.pvd")
    s = result.arc_length()
    np.testing.assert_allclose(times, s / s[-1])
    assert times[0] == 0.0 and times[-1] == 1.0 and np.all(np.diff(times) > 0)
    for k, f in enumerate(files):
        vtu = meshio.read(f)
        np.testing.assert_allclose(vtu.points, problem.positions(result.images[k]), atol=1e-12)
        np.testing.assert_allclose(vtu.point_data["image_energy"], result.energies[k] - result.energies[0])


def test_to_meshio_and_pyvista(cantilever, tmp_path):
    mesh, shell, _, _ = cantilever
    x = mesh.X + np.array([0.0, 0.0, 0.1])
    m = mesh.to_meshio(x, point_data={"z": x[:, 2]}, cell_data={"area": mesh.face_areas()})
    np.testing.assert_array_equal(m.cells_dict["triangle"], mesh.faces)
    np.testing.assert_allclose(m.point_data["displacement"], x - mesh.X)
    np.testing.assert_allclose(m.cell_data["area"][0], mesh.face_areas())
    m.write(tmp_path / "m.vtu")
    np.testing.assert_allclose(meshio.read(tmp_path / "m.vtu").points, x)
    with pytest.raises(ValueError, match="reserved"):
        mesh.to_meshio(point_data={"displacement": x})
    pytest.importorskip("pyvista")
    grid = mesh.to_pyvista(x, cell_data={"area": mesh.face_areas()})
    assert grid.n_points == mesh.n_vertices and grid.n_cells == mesh.n_faces
    np.testing.assert_allclose(grid.cell_data["area"], mesh.face_areas())


@pytest.mark.slow  # 19 s: three evaluations of the tiny boom and one more for the reference
def test_mma_history_as_series(tmp_path):
    """One deployed state per evaluation at time = evaluation number; the first is the initial design's."""
    pytest.importorskip("nlopt")
    from ddg_shell.topopt import DesignField, TapeBoom, TapeGeometry, TwoStateProblem
    from ddg_shell.topopt.mma import MMASettings, optimize

    boom = TapeBoom(TapeGeometry(L=60.0, fold_deg=20.0), h=4.0)
    design = DesignField(boom.mesh, d=1.0)
    with PVDWriter(tmp_path / "history.pvd") as writer:
        result = optimize(TwoStateProblem(boom, design), 0.7, None, MMASettings(max_eval=3), progress=None,
                          writer=writer)
    times, files = read_pvd(tmp_path / "history.pvd")
    assert times == [1.0, 2.0, 3.0] == [float(r["eval"]) for r in result.records]
    first = TwoStateProblem(boom, design)
    first.evaluate(design.initial(0.7), gradients=False)
    vtu = meshio.read(files[0])
    np.testing.assert_allclose(vtu.points, first.x1, atol=1e-8 * np.abs(first.x1).max())
    np.testing.assert_allclose(vtu.cell_data["density"][0], boom.shell.density, rtol=1e-12)  # initial design's
