"""Reading and writing `ShellMesh` (and deformed states) through meshio.

* `read_mesh` accepts any meshio-readable file whose surface cells are linear
  triangles; point and line cells (e.g. gmsh boundary entities) are ignored.
  A point field ``"chart"`` of shape (N, 2) (or (N, 3) with a zero last
  column, as gmsh files store vectors) is read back as ``ShellMesh.chart``.
* `write_mesh` writes the reference mesh, with its chart as point field
  ``"chart"`` (not for ``.msh``); the format follows the file extension.
* `write_vtu` writes a deformed configuration for ParaView with a
  ``"displacement"`` point field.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

from ..errors import MeshError
from .shell_mesh import ShellMesh

__all__ = ["read_mesh", "write_mesh", "write_vtu"]

_IGNORED_PREFIXES = ("vertex", "line")  # 0D and 1D cells: boundary/geometry markers


def read_mesh(path) -> ShellMesh:
    """Read a triangle surface mesh (any meshio format) as a `ShellMesh`.

    All ``"triangle"`` cell blocks are concatenated; vertices referenced by no
    triangle are dropped (with a warning) and the rest renumbered in order.

    Raises
    ------
    MeshError
        If the file has no triangle cells, or has other surface/volume cells
        (quads, quadratic triangles, polygons, tetrahedra, ...), or the
        triangles do not form a valid oriented shell mesh.
    """
    import meshio

    m = meshio.read(path)
    types = [block.type for block in m.cells]
    other = sorted({t for t in types if t != "triangle" and not t.startswith(_IGNORED_PREFIXES)})
    if "triangle" not in types or other:
        raise MeshError(
            f"{path}: a shell mesh needs linear 'triangle' cells only (besides vertex/line cells); "
            f"found cell types {sorted(set(types))}"
        )
    faces = np.vstack([block.data for block in m.cells if block.type == "triangle"]).astype(np.int64)
    X = np.asarray(m.points, dtype=np.float64)
    chart = _chart_from(m.point_data.get("chart"), len(X), path)
    used = np.unique(faces)
    if len(used) < len(X):
        warnings.warn(f"{path}: dropping {len(X) - len(used)} vertices not referenced by any triangle", stacklevel=2)
        renumber = np.full(len(X), -1, dtype=np.int64)
        renumber[used] = np.arange(len(used))
        X, faces = X[used], renumber[faces]
        chart = None if chart is None else chart[used]
    return ShellMesh(X, faces, chart=chart)


def _chart_from(data, n, path):
    """The (n, 2) chart stored in point field ``"chart"``, or None."""
    if data is None:
        return None
    data = np.asarray(data, dtype=np.float64)
    if data.shape == (n, 3) and np.all(data[:, 2] == 0):
        data = data[:, :2]
    if data.shape != (n, 2):
        warnings.warn(f"{path}: ignoring point field 'chart' of shape {data.shape} (expected ({n}, 2))", stacklevel=3)
        return None
    return data


def write_mesh(path, mesh: ShellMesh) -> None:
    """Write the reference mesh (positions, triangles, chart) in the format of ``path``'s extension.

    The chart, if any, is stored as the 3-component point field ``"chart"``
    (zero last column) where the format keeps point data (e.g. ``.vtu``,
    ``.vtk``); gmsh ``.msh`` files are written without it, so the chart is
    lost (meshio does not round-trip gmsh node data reliably).
    """
    import meshio

    gmsh_file = Path(path).suffix.lower() == ".msh"
    point_data, cell_data = {}, {}
    if mesh.chart is not None and not gmsh_file:
        point_data["chart"] = np.column_stack([mesh.chart, np.zeros(mesh.n_vertices)])
    if gmsh_file:  # meshio's gmsh writer wants physical/geometrical tags
        tags = np.ones(mesh.n_faces, dtype=np.int32)
        cell_data = {"gmsh:physical": [tags], "gmsh:geometrical": [tags]}
    meshio.Mesh(mesh.X, [("triangle", mesh.faces)], point_data=point_data, cell_data=cell_data).write(path)


def write_vtu(path, mesh: ShellMesh, x=None, point_data=None, cell_data=None) -> None:
    """Write a (deformed) configuration as a VTK ``.vtu`` file.

    Parameters
    ----------
    path : str or Path
        Output file (written as VTU whatever the extension).
    mesh : ShellMesh
    x : (N, 3) array_like, optional
        Deformed positions written as the points (default: the reference ``X``).
        A point field ``"displacement" = x - X`` is always added.
    point_data : dict of str -> (N, ...) array_like, optional
        Extra per-vertex fields; trailing dimensions beyond one are flattened
        (e.g. (N, 3, 3) -> (N, 9)).
    cell_data : dict of str -> (F, ...) array_like, optional
        Per-face fields, flattened the same way.
    """
    import meshio

    x = mesh.X if x is None else np.asarray(x, dtype=np.float64)
    if x.shape != mesh.X.shape:
        raise ValueError(f"x must have shape {mesh.X.shape} (the mesh's vertices); got {x.shape}")
    points = {"displacement": x - mesh.X}
    for name, value in _fields(point_data, mesh.n_vertices, "point", "vertex").items():
        if name in points:
            raise ValueError(f"point field name {name!r} is reserved (it is added automatically)")
        points[name] = value
    cells = {name: [v] for name, v in _fields(cell_data, mesh.n_faces, "cell", "face").items()}
    meshio.Mesh(x, [("triangle", mesh.faces)], point_data=points, cell_data=cells).write(path, file_format="vtu")


def _fields(data, n, kind, what):
    """Validate ``{name: array}`` with leading dimension ``n``; flatten to (n,) or (n, k)."""
    out = {}
    for name, value in (data or {}).items():
        if not isinstance(name, str) or not name:
            raise ValueError(f"{kind} field names must be non-empty strings; got {name!r}")
        arr = np.asarray(value)
        if arr.ndim == 0 or arr.shape[0] != n:
            raise ValueError(
                f"{kind} field {name!r} must have one entry per mesh {what} (shape ({n}, ...)); got shape {arr.shape}"
            )
        if not (np.issubdtype(arr.dtype, np.number) or arr.dtype == bool):
            raise ValueError(f"{kind} field {name!r} must be numeric; got dtype {arr.dtype}")
        arr = arr.astype(np.uint8) if arr.dtype == bool else arr
        out[name] = arr.reshape(n, -1) if arr.ndim > 2 else arr
    return out
