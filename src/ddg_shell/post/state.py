"""VTU output of a shell state with the standard fields every report writes (ParaView, ``ddg-shell view``).

Point field: ``displacement`` (x - X, length unit of the mesh).  Cell fields:
``stretching_energy_density`` and ``bending_energy_density`` (energy per
unit reference area: the face's stretching / bending energy over its
reference area), ``k1``, ``k2`` (principal curvatures, 1/length, ascending;
``ShellEnergy.principal_curvatures``' sign: a cylinder of radius R with
outward normals reads (-1/R, 0)), and ``density`` when the shell has a
non-uniform density (topology optimization).

``PVDWriter`` writes a series of states (a continuation path, an NEB band, an optimization history) as
one ParaView ``.pvd`` collection with a time per state.
"""

from __future__ import annotations

import numpy as np

from ..checkpoint import atomic_path, atomic_write_text
from ..mesh.io import write_vtu


def state_fields(shell, x: np.ndarray) -> dict:
    """The standard per-face fields of ``shell`` (a ShellEnergy) at positions ``x`` (N, 3): name -> (F,) array."""
    energies = shell.face_energies(x)
    k = shell.principal_curvatures(x)
    fields = {"stretching_energy_density": energies[:, 0] / shell.face_area,
              "bending_energy_density": energies[:, 1] / shell.face_area, "k1": k[:, 0], "k2": k[:, 1]}
    if not np.all(shell.density == 1.0):
        fields["density"] = shell.density
    return fields


def write_state(path, shell, x: np.ndarray, point_data: dict | None = None, cell_data: dict | None = None) -> None:
    """Write state ``x`` (N, 3) of ``shell`` to ``path`` as VTU with the standard fields plus any extra ones.

    ``point_data`` / ``cell_data``: extra per-vertex / per-face fields (name -> array); a name that repeats a
    standard field replaces it.  Written atomically (a temporary file renamed over ``path``).
    """
    cells = state_fields(shell, x)
    cells.update(cell_data or {})
    with atomic_path(path) as tmp:
        write_vtu(tmp, shell.mesh, x, point_data=point_data, cell_data=cells)


def shell_of(target):
    """The ShellEnergy in ``target`` (a ShellEnergy or a sum of forms holding one), else its ShellMesh.

    ``target`` may also be a ShellMesh (returned as it is); anything else is a ValueError.
    """
    from ..forms import FormSum, ShellEnergy
    from ..mesh.shell_mesh import ShellMesh

    if isinstance(target, (ShellEnergy, ShellMesh)):
        return target
    if isinstance(target, FormSum):
        try:
            return target.find(ShellEnergy)
        except LookupError:
            meshes = [f.mesh for f in target.forms if isinstance(getattr(f, "mesh", None), ShellMesh)]
            if meshes:
                return meshes[0]
    raise ValueError(f"need a ShellEnergy, a sum of forms with a mesh or a ShellMesh; got {type(target).__name__}")


class PVDWriter:
    """A ParaView time series: one VTU per state and a ``.pvd`` collection naming them with their time.

    ``PVDWriter("path/run.pvd")`` writes the states to ``path/run/0000.vtu``, ``0001.vtu``, ... and the
    collection ``path/run.pvd`` (VTU paths relative to it, ``timestep`` = the ``t`` of each ``write``: a
    load, an angle, an arc length, an evaluation number).  ``write(t, shell_or_mesh, x, **fields)`` writes
    state ``x`` (N, 3): with a ShellEnergy (or a sum of forms holding one) the standard fields of
    ``write_state``, with a ShellMesh only the displacement; ``fields`` are extra arrays, cell fields when
    their length is the number of faces, else point fields (per vertex).  The ``.pvd`` is rewritten
    atomically after every state, so an interrupted run leaves a collection of the states written so far;
    ``close()`` (or leaving a ``with`` block) writes it a last time and ends the series.
    """

    def __init__(self, path):
        from pathlib import Path

        self.path = Path(path)
        if self.path.suffix != ".pvd":
            raise ValueError(f"a PVD collection's name ends in .pvd; got {self.path}")
        self.folder = self.path.with_suffix("")
        self.entries: list[tuple[float, str]] = []  # (time, VTU path relative to the .pvd)
        self.closed = False

    def write(self, t: float, shell_or_mesh, x: np.ndarray, **fields) -> None:
        """Append state ``x`` (N, 3) at time ``t`` (class docstring)."""
        if self.closed:
            raise ValueError(f"{self.path}: the collection is closed")
        if not np.isfinite(t):
            raise ValueError(f"time must be finite; got {t}")
        target = shell_of(shell_or_mesh)
        mesh = getattr(target, "mesh", target)
        cells = {k: v for k, v in fields.items() if len(v) == mesh.n_faces}
        points = {k: v for k, v in fields.items() if k not in cells}
        name = f"{self.folder.name}/{len(self.entries):04d}.vtu"
        if mesh is target:
            with atomic_path(self.path.parent / name) as tmp:
                write_vtu(tmp, mesh, x, point_data=points, cell_data=cells)
        else:
            write_state(self.path.parent / name, target, x, point_data=points, cell_data=cells)
        self.entries.append((float(t), name))
        self._write_collection()

    def close(self) -> None:
        """Write the ``.pvd`` a last time; later writes are refused."""
        if not self.closed:
            self._write_collection()
            self.closed = True

    def _write_collection(self) -> None:
        from xml.sax.saxutils import quoteattr

        rows = "".join(f'    <DataSet timestep="{t!r}" group="" part="0" file={quoteattr(f)}/>\n'
                       for t, f in self.entries)
        atomic_write_text(self.path, '<?xml version="1.0"?>\n<VTKFile type="Collection" version="0.1" '
                                     f'byte_order="LittleEndian">\n  <Collection>\n{rows}  </Collection>\n</VTKFile>\n')

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()
