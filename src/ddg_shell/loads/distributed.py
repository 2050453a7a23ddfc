"""Dead distributed loads with consistent P1 weights: per reference area (gravity) and per reference length.

Both are ``NodalLoad``s (energy ``-scale sum_i f_i . (x_i - X_i)``, ``scale``
the load factor) whose nodal forces are the exact P1 integrals of a load that
is constant on each face or edge:

* ``BodyLoad``: ``f_i = sum_{faces e at i} A_e q_e / 3`` (the consistent and the
  area-lumped P1 load vectors agree for a load constant per face);
* ``LineLoad``: ``f_i = sum_{edges k at i} l_k w_k / 2`` along the given edges.

Areas and lengths are those of the reference mesh, so the total force is the
load times the discrete area (length) exactly.
"""

from __future__ import annotations

import numpy as np

from ..constraints import node_indices
from ..forms import NodalLoad
from ..mesh.shell_mesh import ShellMesh
from .pressure import _face_subset


def _per_item(values, n: int, what: str) -> np.ndarray:
    """(n, 3) rows from one 3-vector or one row per item; finite."""
    v = np.asarray(values, dtype=np.float64)
    if v.shape not in ((3,), (n, 3)):
        raise ValueError(f"{what} must be one 3-vector or one row per item, shape (3,) or ({n}, 3); got {v.shape}")
    if not np.all(np.isfinite(v)):
        raise ValueError(f"{what} is not finite")
    return np.broadcast_to(v, (n, 3))


def _gather(n_vertices: int, items: np.ndarray, share: np.ndarray) -> np.ndarray:
    """(N, 3) sum over items (k, m vertices each) of ``share`` (k, 3) at each of the item's vertices."""
    out = np.zeros((n_vertices, 3))
    for c in range(3):
        out[:, c] = np.bincount(items.ravel(), weights=np.repeat(share[:, c], items.shape[1]), minlength=n_vertices)
    return out


class BodyLoad(NodalLoad):
    """Dead load per reference area ``force_per_area`` (3,), or one row per loaded face, on ``faces`` (default all).

    Gravity on a shell of thickness t and mass density rho: ``force_per_area = rho t g``
    (force / length^2).  ``total_force`` is the integral, ``sum_e A_e q_e`` (force).
    """

    def __init__(self, mesh: ShellMesh, force_per_area, faces=None):
        faces = _face_subset(mesh, faces)
        q = _per_item(force_per_area, len(faces), "BodyLoad force_per_area")
        areas = mesh.face_areas()[faces]
        share = areas[:, None] * q / 3.0
        super().__init__(mesh, np.arange(mesh.n_vertices), _gather(mesh.n_vertices, mesh.faces[faces], share))
        self.total_force = (areas[:, None] * q).sum(axis=0)


def edges_of(mesh: ShellMesh, edges_or_nodes) -> np.ndarray:
    """(k, 2) vertex pairs: an (k, 2) integer array as given, or the boundary edges with both ends in a node set.

    A node set (indices or mask, ``constraints.node_indices``) selects boundary edges only: an interior
    edge between two boundary nodes (a corner triangle's) would count the line twice.
    """
    arr = np.asarray(edges_or_nodes)
    if arr.ndim == 2 and arr.shape[1] == 2 and arr.dtype != bool:
        if not np.issubdtype(arr.dtype, np.integer):
            raise ValueError(f"edges must hold integer vertex indices; got dtype {arr.dtype}")
        if arr.size == 0 or arr.min() < 0 or arr.max() >= mesh.n_vertices:
            raise ValueError(f"edges must be a non-empty (k, 2) array of vertex indices in 0 .. {mesh.n_vertices - 1}")
        if np.any(arr[:, 0] == arr[:, 1]):
            raise ValueError("an edge must join two different vertices")
        return arr.astype(np.int64)
    nodes = node_indices(edges_or_nodes, mesh.n_vertices, "LineLoad nodes")
    inside = np.zeros(mesh.n_vertices, dtype=bool)
    inside[nodes] = True
    boundary = mesh.boundary_edges
    chosen = boundary[inside[boundary].all(axis=1)]
    if len(chosen) == 0:
        raise ValueError("LineLoad: no boundary edge has both ends in the given nodes (pass the edges as a (k, 2) "
                         "array for a line inside the mesh)")
    return chosen


class LineLoad(NodalLoad):
    """Dead load per reference length ``force_per_length`` (3,), or one row per edge, along a line of edges.

    ``edges_or_nodes``: a (k, 2) array of vertex pairs, or a node set whose boundary
    edges are loaded (``edges_of``).  ``edges`` keeps the loaded edges, ``total_force`` the
    integral ``sum_k l_k w_k`` (force).
    """

    def __init__(self, mesh: ShellMesh, edges_or_nodes, force_per_length):
        self.edges = edges_of(mesh, edges_or_nodes)
        w = _per_item(force_per_length, len(self.edges), "LineLoad force_per_length")
        lengths = np.linalg.norm(mesh.X[self.edges[:, 1]] - mesh.X[self.edges[:, 0]], axis=1)
        share = lengths[:, None] * w / 2.0
        super().__init__(mesh, np.arange(mesh.n_vertices), _gather(mesh.n_vertices, self.edges, share))
        self.total_force = (lengths[:, None] * w).sum(axis=0)
