"""Follower end moment: a couple that turns with the end it loads (conservative, exact derivatives).

The end section is represented by two rows of nodes: its direction
``d(x) = mean(x[row_a]) - mean(x[row_b])``.  For a moment ``M`` about a fixed
unit axis ``k`` (``moment = M k``) the load's energy is ``-scale M theta(x)``, with
``theta`` the angle turned by ``d`` about ``k`` from its reference direction,
measured in the plane normal to ``k``::

    theta = atan2(d . e2, d . e1) + 2 pi m,    e1 = d(X) projected and normalized, e2 = k x e1

Its forces are ``scale M w_i (u e2 - v e1) / (u^2 + v^2)`` (``u, v = d . e1, d . e2``,
``w_i = 1/len(row_a)`` on row_a, ``-1/len(row_b)`` on row_b): equal and opposite
forces normal to the current ``d`` whose couple is ``scale M`` exactly, whatever
the rotation (``NodalLoad.couple`` keeps its forces fixed in space, so its moment
fades as the end turns).

Whole turns: ``atan2`` alone gives the principal angle, so past half a turn
the energy would jump by ``2 pi M``.  With ``root`` (nodes of a support) the
integer ``m`` is read from the material: along a chain of adjacent faces from
a face at the root to a face at row_a (the shortest path between face
centroids, fixed at construction) the face normals, projected normal to
``k``, turn by small steps whose sum unwraps the end's rotation; ``m`` is the
integer that brings ``theta`` nearest to it.  ``m`` is locally constant, so it
does not enter the derivatives.  This needs adjacent faces to differ by less
than half a turn about ``k`` and the path's normals not to lie along ``k``.
Without ``root`` ``theta`` is the principal value in (-pi, pi]: the load is
then conservative only while the end turns by less than half a turn.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import dijkstra

from ..constraints import node_indices, vector3
from ..forms import Form, _check_positions, load_scale
from ..mesh.shell_mesh import ShellMesh


def _face_path(mesh: ShellMesh, start_faces: np.ndarray, end_faces: np.ndarray) -> np.ndarray:
    """Faces of the shortest chain of edge-adjacent faces (by centroid distance) from ``start_faces`` to ``end_faces``."""
    centroid = mesh.X[mesh.faces].mean(axis=1)
    f, i = np.nonzero(mesh.adjacent_face >= 0)
    g = mesh.adjacent_face[f, i]
    graph = sp.csr_matrix((np.linalg.norm(centroid[f] - centroid[g], axis=1), (f, g)),
                          shape=(mesh.n_faces, mesh.n_faces))
    dist, pred, source = dijkstra(graph, directed=False, indices=start_faces, min_only=True,
                                  return_predecessors=True)
    reach = dist[end_faces]
    if not np.isfinite(reach).any():
        raise ValueError("FollowerMoment root: no chain of faces joins the root to row_a")
    face = int(end_faces[np.argmin(reach)])
    path = [face]
    while pred[face] >= 0:
        face = int(pred[face])
        path.append(face)
    return np.array(path[::-1], dtype=np.int64)


class FollowerMoment(Form):
    """Follower couple ``scale * moment`` (3,) on the end section given by ``row_a`` and ``row_b`` (module docstring).

    Parameters
    ----------
    mesh : ShellMesh
    row_a, row_b : node sets (indices or masks), disjoint; ``row_a`` the end edge, ``row_b`` a row behind it.
    moment : (3,) moment vector ``M k`` (fixed axis ``k``; force x length); its direction must not lie along the
        reference direction between the rows.
    root : node set, optional
        Nodes of a support, to count whole turns (module docstring); without it the end may turn less
        than half a turn.
    """

    def __init__(self, mesh: ShellMesh, row_a, row_b, moment, root=None):
        if not isinstance(mesh, ShellMesh):
            raise TypeError("mesh must be a ShellMesh")
        self.mesh = mesh
        self.n_vertices = mesh.n_vertices
        self.row_a = node_indices(row_a, mesh.n_vertices, "FollowerMoment row_a")
        self.row_b = node_indices(row_b, mesh.n_vertices, "FollowerMoment row_b")
        if np.intersect1d(self.row_a, self.row_b).size:
            raise ValueError("FollowerMoment: row_a and row_b must not share nodes")
        self.moment = vector3(moment, "FollowerMoment moment")
        magnitude = float(np.linalg.norm(self.moment))
        if magnitude == 0.0:
            raise ValueError("FollowerMoment moment must not be zero (it sets the axis; use scale = 0 for no load)")
        self.axis = self.moment / magnitude
        self.scale = 1.0
        self._nodes = np.concatenate([self.row_a, self.row_b])
        self._weights = np.concatenate([np.full(len(self.row_a), 1.0 / len(self.row_a)),
                                        np.full(len(self.row_b), -1.0 / len(self.row_b))])
        d0 = self._planar(self._direction(mesh.X))
        length = float(np.linalg.norm(d0))
        if length <= 1e-9 * float(np.ptp(mesh.X, axis=0).max()):
            raise ValueError("FollowerMoment: the direction between the rows lies along the moment axis")
        self._e1 = d0 / length
        self._e2 = np.cross(self.axis, self._e1)
        self.path = None
        if root is not None:
            root = node_indices(root, mesh.n_vertices, "FollowerMoment root")
            start = np.nonzero(np.isin(mesh.faces, root).any(axis=1))[0]
            end = np.nonzero(np.isin(mesh.faces, self.row_a).any(axis=1))[0]
            self.path = _face_path(mesh, start, end)
            self._path_normals0 = self._planar(mesh.face_normals()[self.path])
            self._turning0 = self._turning(self._path_normals0)

    def _direction(self, x):
        return self._weights @ x[self._nodes]

    def _planar(self, v):
        return v - np.multiply.outer(v @ self.axis, self.axis)

    def _signed_angle(self, u, v):
        """Signed angles about the axis from u to v (rows), in (-pi, pi]."""
        return np.arctan2(np.cross(u, v) @ self.axis, np.einsum("...i,...i->...", u, v))

    def _turning(self, normals):
        return float(self._signed_angle(normals[:-1], normals[1:]).sum())

    def angle(self, x) -> float:
        """Rotation ``theta`` (radians) of the end about the axis from the reference, whole turns included."""
        x = _check_positions(x, self.n_vertices)
        d = self._direction(x)
        theta = float(np.arctan2(d @ self._e2, d @ self._e1))
        if self.path is None:
            return theta
        normals = self._planar(self.mesh.face_normals(x)[self.path])
        estimate = (float(self._signed_angle(self._path_normals0[0], normals[0]))
                    + self._turning(normals) - self._turning0)
        return theta + 2.0 * np.pi * np.round((estimate - theta) / (2.0 * np.pi))

    def evaluate(self, x, order=2):
        x = _check_positions(x, self.n_vertices)
        M = load_scale(self.scale, "FollowerMoment.scale") * float(np.linalg.norm(self.moment))
        energy = -M * self.angle(x)
        grad = hess = None
        if order >= 1:
            d = self._direction(x)
            u, v = d @ self._e1, d @ self._e2
            rho2 = u * u + v * v
            dtheta = (u * self._e2 - v * self._e1) / rho2
            grad = np.zeros((self.n_vertices, 3))
            np.add.at(grad, self._nodes, -M * np.outer(self._weights, dtheta))
        if order >= 2:
            e1, e2 = self._e1, self._e2
            cross = np.outer(e1, e2) + np.outer(e2, e1)
            H_d = (2 * u * v * (np.outer(e1, e1) - np.outer(e2, e2)) + (v * v - u * u) * cross) / rho2**2
            n = len(self._nodes)
            blocks = -M * np.multiply.outer(np.outer(self._weights, self._weights), H_d)  # (n, n, 3, 3)
            dofs = 3 * self._nodes[:, None] + np.arange(3)                             # (n, 3)
            rows = np.broadcast_to(dofs[:, None, :, None], (n, n, 3, 3)).ravel()
            cols = np.broadcast_to(dofs[None, :, None, :], (n, n, 3, 3)).ravel()
            N3 = 3 * self.n_vertices
            hess = sp.csr_matrix((blocks.ravel(), (rows, cols)), shape=(N3, N3))
        return energy, grad, hess

    def external_force(self):
        """The follower forces at the reference configuration (their size is the load's, for the solvers)."""
        return -self.evaluate(self.mesh.X, 1)[1]
