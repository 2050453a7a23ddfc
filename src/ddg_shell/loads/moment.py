"""Follower end moment: a couple that turns with the end it loads (conservative, exact derivatives).

The end section is a band of faces (``end_nodes``: every face with its three
vertices in the set) and its orientation the band's area vector
``S(x) = sum_f (x_b - x_a) x (x_c - x_a) / 2``, a quadratic function of the
positions that depends on the band's boundary only.  For a moment ``M``
about a fixed unit axis ``k`` (``moment = M k``) the load's energy is
``-scale M theta(x)``, with ``theta`` the angle turned by ``S`` about ``k`` from its
reference direction, in the plane normal to ``k``::

    theta = atan2(S . e2, S . e1) + 2 pi m,    e1 = S(X) projected and normalized, e2 = k x e1

Its forces, ``-scale M dtheta/dx``, are a couple of line loads along the band's
boundary (equal and opposite on its two long sides for a band across a
strip, spread by edge length) whose moment about ``k`` is ``scale M`` whatever
the rotation: they turn with the band (``NodalLoad.couple`` keeps its forces
fixed in space, so its moment fades as the end turns).  The Hessian is
``J^T d2theta/dS2 J`` plus the term of ``dtheta/dS . d2S/dx2`` (constant
blocks ``-+[w]x / 2`` along each face's edges), symmetrized to the last bit.

Whole turns: ``atan2`` alone gives the principal angle, so past half a turn
the energy would jump by ``2 pi M``.  With ``root`` (nodes of a support) the
integer ``m`` is read from the material: along a chain of adjacent faces from
a face at the root to a face of the band (the shortest path between face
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
from .pressure import _skew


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
    """Follower couple ``scale * moment`` (3,) on the band of faces spanned by ``end_nodes`` (module docstring).

    Parameters
    ----------
    mesh : ShellMesh
    end_nodes : node set (indices or mask) of the end band, e.g. ``band_nodes`` of the loaded edge (two rows).
    moment : (3,) moment vector ``M k`` (fixed axis ``k``; force x length); the band's normal must not lie
        along it.
    root : node set, optional
        Nodes of a support, to count whole turns (module docstring); without it the end may turn less
        than half a turn.
    """

    def __init__(self, mesh: ShellMesh, end_nodes, moment, root=None):
        if not isinstance(mesh, ShellMesh):
            raise TypeError("mesh must be a ShellMesh")
        self.mesh = mesh
        self.n_vertices = mesh.n_vertices
        end_nodes = node_indices(end_nodes, mesh.n_vertices, "FollowerMoment end_nodes")
        self.band_faces = np.nonzero(np.isin(mesh.faces, end_nodes).all(axis=1))[0]
        if self.band_faces.size == 0:
            raise ValueError("FollowerMoment: no face has all three vertices in end_nodes (give a band two rows "
                             "wide, e.g. band_nodes)")
        self.moment = vector3(moment, "FollowerMoment moment")
        magnitude = float(np.linalg.norm(self.moment))
        if magnitude == 0.0:
            raise ValueError("FollowerMoment moment must not be zero (it sets the axis; use scale = 0 for no load)")
        self.axis = self.moment / magnitude
        self.scale = 1.0
        self._nodes, local = np.unique(mesh.faces[self.band_faces], return_inverse=True)
        self._local = local.reshape(-1, 3)
        S0 = self._planar(self.area_vector(mesh.X))
        length = float(np.linalg.norm(S0))
        if length <= 1e-9 * float(np.linalg.norm(self.area_vector(mesh.X))):
            raise ValueError("FollowerMoment: the end band's normal lies along the moment axis")
        self._e1 = S0 / length
        self._e2 = np.cross(self.axis, self._e1)
        self.path = None
        if root is not None:
            root = node_indices(root, mesh.n_vertices, "FollowerMoment root")
            start = np.nonzero(np.isin(mesh.faces, root).any(axis=1))[0]
            self.path = _face_path(mesh, start, self.band_faces)
            self._path_normals0 = self._planar(mesh.face_normals()[self.path])
            self._turning0 = self._turning(self._path_normals0)

    def area_vector(self, x) -> np.ndarray:
        """(3,) area vector ``S`` of the end band at positions x (length^2)."""
        tri = self.mesh.faces[self.band_faces]
        return 0.5 * np.cross(x[tri[:, 1]] - x[tri[:, 0]], x[tri[:, 2]] - x[tri[:, 0]]).sum(axis=0)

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
        S = self.area_vector(x)
        theta = float(np.arctan2(S @ self._e2, S @ self._e1))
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
            e1, e2 = self._e1, self._e2
            S = self.area_vector(x)
            u, v = S @ e1, S @ e2
            rho2 = u * u + v * v
            w = (u * e2 - v * e1) / rho2                       # dtheta/dS
            n = len(self._nodes)
            y = x[self._nodes]
            loc = self._local
            # dS/dx_i = [z_i]x / 2, z_i = sum over the faces at i of (x_prev - x_next)
            z = np.zeros((n, 3))
            for a in range(3):
                np.add.at(z, loc[:, a], y[loc[:, (a + 2) % 3]] - y[loc[:, (a + 1) % 3]])
            J = 0.5 * _skew(z)                                 # (n, 3, 3): dS/dx_i
            dtheta = np.einsum("k,ikj->ij", w, J)              # (n, 3): J_i^T w
            grad = np.zeros((self.n_vertices, 3))
            grad[self._nodes] = -M * dtheta
        if order >= 2:
            cross = np.outer(e1, e2) + np.outer(e2, e1)
            H_S = (2 * u * v * (np.outer(e1, e1) - np.outer(e2, e2)) + (v * v - u * u) * cross) / rho2**2
            Jf = J.transpose(1, 0, 2).reshape(3, 3 * n)        # dS/dx over the band's DOFs
            local_h = Jf.T @ H_S @ Jf
            Wx = 0.5 * _skew(w)
            blocks = np.zeros((n, 3, n, 3))
            for a in range(3):                                 # w . d2S: -[w]x/2 on (a, next), +[w]x/2 on (next, a)
                i, j = loc[:, a], loc[:, (a + 1) % 3]
                np.add.at(blocks, (i, slice(None), j), -Wx)
                np.add.at(blocks, (j, slice(None), i), Wx)
            local_h = local_h + blocks.reshape(3 * n, 3 * n)
            local_h = -M * 0.5 * (local_h + local_h.T)
            dofs = (3 * self._nodes[:, None] + np.arange(3)).ravel()
            N3 = 3 * self.n_vertices
            hess = sp.csr_matrix((local_h.ravel(), (np.repeat(dofs, len(dofs)), np.tile(dofs, len(dofs)))),
                                 shape=(N3, N3))
        return energy, grad, hess

    def external_force(self):
        """The follower forces at the reference configuration (their size is the load's, for the solvers)."""
        return -self.evaluate(self.mesh.X, 1)[1]
