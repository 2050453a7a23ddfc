"""VTU output of a shell state with the standard fields every report writes (ParaView, ``ddg-shell view``).

Point field: ``displacement`` (x - X, length unit of the mesh).  Cell fields:
``stretching_energy_density`` and ``bending_energy_density`` (energy per
unit reference area: the face's stretching / bending energy over its
reference area), ``k1``, ``k2`` (principal curvatures, 1/length, ascending;
``ShellEnergy.principal_curvatures``' sign: a cylinder of radius R with
outward normals reads (-1/R, 0)), and ``density`` when the shell has a
non-uniform density (topology optimization).
"""

from __future__ import annotations

import numpy as np

from ..checkpoint import atomic_path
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
