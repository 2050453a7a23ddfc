"""Closed sphere meshes: a geodesic icosphere (no gmsh needed)."""

from __future__ import annotations

import math

import numpy as np

from ..errors import MeshError
from .generators import _check_face_count, _check_h, _check_positive, _shell
from .shell_mesh import ShellMesh

_ICOSAHEDRON_EDGE_ANGLE = math.atan(2.0)  # central angle of an icosahedron edge (1.1071 rad)


def _icosahedron():
    """(12, 3) unit vertices and (20, 3) faces with outward normals."""
    t = (1.0 + math.sqrt(5.0)) / 2.0
    V = np.array([[-1, t, 0], [1, t, 0], [-1, -t, 0], [1, -t, 0], [0, -1, t], [0, 1, t], [0, -1, -t], [0, 1, -t],
                  [t, 0, -1], [t, 0, 1], [-t, 0, -1], [-t, 0, 1]], dtype=np.float64)
    F = np.array([[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9], [5, 11, 4], [11, 10, 2],
                  [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8], [3, 8, 9], [4, 9, 5],
                  [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1]])
    return V / np.linalg.norm(V, axis=1, keepdims=True), F


def sphere(R: float, h: float) -> ShellMesh:
    """Closed sphere of radius ``R`` centred at the origin: an icosahedron with each face cut into ``k^2``
    triangles (``k = ceil(1.107 R / h)``, the edge's arc over ``h``), projected radially.

    ``10 k^2 + 2`` vertices and ``20 k^2`` faces, edges about ``h`` (0.8-1.2 h: the projection
    stretches the middle of each icosahedron face).  The 12 icosahedron vertices (valence 5), among them
    ``(0, 0, +-R)`` after the rotation described below, are mesh vertices.  The icosahedron is turned so that
    a vertex sits at each pole ``(0, 0, +-R)`` and one at ``(R sin(atan 2), 0, R cos(atan 2))``; for even ``k``
    the midpoints of the ten icosahedron edges that cross the equator are vertices on ``z = 0``
    (``loads.sphere_supports`` needs them).  Normals point outward; no chart.
    """
    _check_positive(R=R)
    _check_h(h, R, "sphere radius")
    _check_face_count(4.0 * math.pi * R * R, h)
    k = max(1, math.ceil(_ICOSAHEDRON_EDGE_ANGLE * R / h))
    V, F = _icosahedron()
    V = V @ _pole_rotation(V[0], V[5]).T
    i, j = np.meshgrid(np.arange(k + 1), np.arange(k + 1), indexing="ij")
    keep = i + j <= k
    i, j = i[keep], j[keep]
    local = {(a, b): n for n, (a, b) in enumerate(zip(i.tolist(), j.tolist()))}
    tris = []
    for a in range(k):
        for b in range(k - a):
            tris.append((local[a, b], local[a + 1, b], local[a, b + 1]))
            if a + b < k - 1:
                tris.append((local[a + 1, b], local[a + 1, b + 1], local[a, b + 1]))
    tris = np.array(tris)
    A, B, C = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
    points = (A[:, None] + (i / k)[None, :, None] * (B - A)[:, None] + (j / k)[None, :, None] * (C - A)[:, None])
    points = points.reshape(-1, 3)
    faces = (np.arange(len(F))[:, None, None] * len(i) + tris[None]).reshape(-1, 3)
    points /= np.linalg.norm(points, axis=1, keepdims=True)
    _, first, inverse = np.unique(np.round(points * 1e9) + 0.0, axis=0, return_index=True, return_inverse=True)
    if len(first) != 10 * k * k + 2:
        raise MeshError(f"icosphere: merged {len(first)} vertices, expected {10 * k * k + 2}")
    return _shell(R * points[first], inverse.ravel()[faces], None)


def _pole_rotation(top, neighbour):
    """Rotation taking ``top`` to +z and ``neighbour`` into the half plane y = 0, x > 0."""
    ez = top / np.linalg.norm(top)
    ex = neighbour - (neighbour @ ez) * ez
    ex /= np.linalg.norm(ex)
    return np.array([ex, np.cross(ez, ex), ez])
