"""``ddg-shell view FILE.vtu --png out.png``: a quick matplotlib picture of a VTU state (no ParaView needed)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .plots import surface_plot


def render_vtu(path, png=None, field: str | None = None, view: tuple[float, float] = (25.0, -60.0)) -> Path:
    """Render the triangles of the VTU file ``path`` to ``png`` (default: same name, ``.png``); returns the PNG path.

    Faces are coloured by ``field``: a cell field, or a point field (averaged
    over each face's vertices); vector fields by their magnitude.  The
    default is the first cell field, else the displacement magnitude.  The
    surface is drawn at its stored (deformed) positions.
    """
    from ..mesh.io import read_meshio

    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such file")
    m = read_meshio(path)  # MeshError naming the file if unreadable or truncated
    tris = [block.data for block in m.cells if block.type == "triangle"]
    if not tris:
        raise ValueError(f"{path}: no triangle cells to draw")
    faces = np.vstack(tris)
    x = np.asarray(m.points, float)
    cells = {name: np.concatenate([np.asarray(v) for v, block in zip(blocks, m.cells) if block.type == "triangle"])
             for name, blocks in m.cell_data.items()}
    points = {name: np.asarray(v) for name, v in m.point_data.items()}
    if field is None:
        field = next(iter(cells), "displacement" if "displacement" in points else None)
    if field is None:
        values, label = np.zeros(len(faces)), "(no field)"
    elif field in cells:
        values, label = _scalar(cells[field]), field
    elif field in points:
        values, label = _scalar(points[field])[faces].mean(axis=1), field
    else:
        raise ValueError(f"{path}: no field {field!r}; cell fields {sorted(cells)}, point fields {sorted(points)}")
    png = path.with_suffix(".png") if png is None else Path(png)
    surface_plot(png, x, faces, values, label=label, title=path.name, view=view)
    return png


def _scalar(values: np.ndarray) -> np.ndarray:
    """A per-entry scalar: the array itself, or the row norm of a vector / tensor field."""
    values = np.asarray(values, float)
    return values if values.ndim == 1 else np.linalg.norm(values.reshape(len(values), -1), axis=1)
