"""Mirror-symmetry planes: the constraint on positions and the bending across the plane (ghost faces).

A model of one half (quarter, octant) of a mirror-symmetric shell needs two
things on each symmetry plane ``(x - p) . m = 0``:

* positions: nodes on the plane stay on it (``SymmetryPlane`` is a
  constraint of ``ConstraintMap``'s protocol: their normal coordinate is
  fixed at the plane's, the in-plane ones are free);
* bending: an edge on the plane is a boundary edge of the half model, where
  the mid-edge normal would be the face's own normal (no bending, a hinge).
  In the whole shell the face across that edge is the mirror image of the
  face itself, so ``SymmetricShellEnergy(mesh, material, [planes])`` supplies a *ghost
  face* there: the edge's two vertices and the mirror image ``S x_i + c`` of
  the face's own third vertex (``S = I - 2 m m^T``, ``c = 2 (p . m) m``).
  Ghost faces carry no energy of their own; their normals enter the
  mid-edge normals of the real faces.  The shell's energy is that of the
  extended positions ``x_ext = A x + c_ext`` (``GhostLayer``), so its gradient
  is ``A^T g_ext`` and its Hessian ``A^T H_ext A``, exact.

This is the discrete energy of the whole mirrored mesh, divided by the number
of copies, on every mirror-symmetric state.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from .constraints import node_indices, vector3
from .errors import ConstraintError
from .forms import _EMPTY2, _EMPTY3, _EMPTY18, ShellEnergy, _check_positions
from .materials import Material
from .mesh.shell_mesh import ShellMesh
from .shell.densities import Density


class SymmetryPlane:
    """Mirror symmetry of the shell in the plane through ``point`` with normal ``normal``.

    Parameters
    ----------
    mesh : ShellMesh
    nodes : array of int or boolean mask
        The vertices on the plane (``constraints.node_indices``); they must lie
        on it (to 1e-9 of the mesh size).  Edges with both ends in ``nodes``
        that are boundary edges get a ghost face in a ``SymmetricShellEnergy``.
    normal : (3,) the plane's normal (any length, not zero).
    point : (3,) a point of the plane (length units).

    As a constraint, it fixes the normal coordinate of ``nodes`` at the
    plane's and leaves the in-plane motion free.  For a coordinate plane
    (``normal`` along an axis) that is one fixed component per node (a
    selection, like ``Clamp(..., components=(axis,))``); for an oblique plane
    each node gets two in-plane unknowns.  Another constraint must not claim
    the same DOFs: a support on a coordinate plane keeps only its other
    components (``off_planes(planes, clamp)`` splits a clamp that way).
    """

    def __init__(self, mesh: ShellMesh, nodes, normal, point):
        self.mesh = mesh
        self.nodes = node_indices(nodes, mesh.n_vertices, "SymmetryPlane nodes")
        m = vector3(normal, "SymmetryPlane normal")
        if not np.linalg.norm(m) > 0:
            raise ConstraintError("SymmetryPlane normal must be non-zero")
        self.normal = m / np.linalg.norm(m)
        self.point = vector3(point, "SymmetryPlane point")
        scale = max(float(np.ptp(mesh.X, axis=0).max()), np.finfo(float).tiny)
        distance = np.abs((mesh.X[self.nodes] - self.point) @ self.normal)
        if distance.max() > 1e-9 * scale:
            bad = self.nodes[distance > 1e-9 * scale]
            raise ConstraintError(f"SymmetryPlane nodes {bad[:10].tolist()} are not on the plane (distance up to "
                                  f"{distance.max():.3g}, mesh size {scale:.3g})")
        axis = np.nonzero(np.abs(self.normal) == 1.0)[0]
        self.axis = int(axis[0]) if axis.size else None  # coordinate plane: the fixed component
        self.reflection = np.eye(3) - 2.0 * np.outer(self.normal, self.normal)
        self.offset = 2.0 * (self.point @ self.normal) * self.normal

    def reflect(self, x: np.ndarray) -> np.ndarray:
        """Mirror images ``S x + c`` of points x (k, 3)."""
        return x @ self.reflection + self.offset

    def edges(self) -> tuple[np.ndarray, np.ndarray]:
        """(face, local edge) of the boundary edges with both ends on the plane."""
        on = np.zeros(self.mesh.n_vertices, bool)
        on[self.nodes] = True
        f, i = np.nonzero(self.mesh.adjacent_face < 0)
        j, k = self.mesh.faces[f, (i + 1) % 3], self.mesh.faces[f, (i + 2) % 3]
        keep = on[j] & on[k]
        return f[keep], i[keep]

    # --------------------------------------------------------- constraint protocol
    def claimed_dofs(self) -> np.ndarray:
        comps = np.arange(3) if self.axis is None else np.array([self.axis])
        return (3 * self.nodes[:, None] + comps[None, :]).ravel()

    def prescribed(self) -> np.ndarray:
        """Reference positions projected onto the plane (coordinate plane: the plane's coordinate)."""
        X = self.mesh.X[self.nodes]
        X = X - np.outer((X - self.point) @ self.normal, self.normal)
        return X.ravel() if self.axis is None else X[:, self.axis]

    def columns(self):
        """No shared unknowns on a coordinate plane; else two in-plane directions per node (sparse block)."""
        if self.axis is None:
            basis = np.linalg.svd(self.reflection - np.eye(3))[2][1:]  # orthonormal rows spanning the plane
            k = len(self.nodes)
            rows = 3 * np.arange(k)[:, None, None] + np.arange(3)[None, None, :]
            cols = 2 * np.arange(k)[:, None, None] + np.arange(2)[None, :, None]
            vals = np.broadcast_to(basis[None], (k, 2, 3))
            rows, cols = np.broadcast_arrays(rows, cols)
            return sp.csr_matrix((vals.ravel(), (rows.ravel(), cols.ravel())), shape=(3 * k, 2 * k))
        return []


def off_planes(planes, *clamps) -> list:
    """``Clamp``s less the DOFs that the symmetry ``planes`` fix: a support on a plane keeps its other components.

    A node on the plane x = 0 in a fully clamped band becomes a clamp of its
    y and z (the plane fixes x, at the same value); one ``Clamp`` per
    remaining component pattern, with the given displacements.  Coordinate
    planes only: an oblique plane owns all three components of its nodes
    (``ConstraintError`` if a clamp reaches one).
    """
    from .constraints import Clamp

    taken = np.concatenate([plane.claimed_dofs() for plane in planes]) if planes else np.empty(0, np.int64)
    oblique = [plane.nodes for plane in planes if plane.axis is None]
    out = []
    for clamp in clamps:
        shared = np.intersect1d(clamp.nodes, np.concatenate(oblique)) if oblique else []
        if len(shared):
            raise ConstraintError(f"off_planes: clamp nodes {shared[:10].tolist()} lie on an oblique symmetry plane, "
                                  "which moves them in its plane; leave them out of the clamp or of the plane")
        dofs = 3 * clamp.nodes[:, None] + clamp.components[None, :]
        keep = ~np.isin(dofs, taken)
        for pattern in np.unique(keep[keep.any(axis=1)], axis=0):
            rows = np.nonzero((keep == pattern).all(axis=1))[0]
            out.append(Clamp(clamp.mesh, clamp.nodes[rows], clamp.components[pattern], clamp.displacement[rows]))
    return out


class GhostLayer:
    """The ghost faces of a mesh's symmetry planes and the affine extension ``x_ext = A x + c_ext``.

    ``F`` real faces, ``G`` ghosts, ``N`` real vertices: ghost ``g`` is face
    ``F + g`` of ``mesh``, the triangle (q_k, q_j, N + g) across edge i = (q_j,
    q_k) of its real face, and vertex ``N + g`` is the mirror image of that
    face's vertex q_i (its ``partner``).

    Attributes
    ----------
    mesh : ShellMesh of the N + G vertices and F + G faces (the real mesh's numbering first).
    A : (3 (N + G), 3 N) CSR, identity on real DOFs, the reflection ``S`` on each ghost's partner.
    face, edge : (G,) the real face and its local edge of each ghost.
    """

    def __init__(self, mesh: ShellMesh, planes):
        planes = list(planes)
        if not planes:
            raise ConstraintError("symmetry needs at least one SymmetryPlane")
        for plane in planes:
            if not isinstance(plane, SymmetryPlane):
                raise TypeError(f"symmetry takes SymmetryPlane objects; got {type(plane).__name__}")
            if plane.mesh is not mesh and not np.array_equal(plane.mesh.faces, mesh.faces):
                raise ConstraintError("SymmetryPlane built on a different mesh")
        found = [plane.edges() for plane in planes]
        face = np.concatenate([f for f, _ in found]).astype(np.int64)
        edge = np.concatenate([i for _, i in found]).astype(np.int64)
        which = np.concatenate([np.full(len(f), p) for p, (f, _) in enumerate(found)]).astype(np.int64)
        if len(face) == 0:
            raise ConstraintError("no boundary edge of the mesh has both ends on a symmetry plane's nodes")
        if len(np.unique(3 * face + edge)) < len(face):
            raise ConstraintError("an edge lies on two symmetry planes (on their intersection line)")
        N, F, G = mesh.n_vertices, mesh.n_faces, len(face)
        self.face, self.edge, self.partner = face, edge, mesh.faces[face, edge]
        self._S = np.array([p.reflection for p in planes])[which]
        self._c = np.array([p.offset for p in planes])[which]
        X = self.extend(mesh.X)
        if np.linalg.norm(X[N:] - mesh.X[self.partner], axis=1).min() <= 1e-9 * np.ptp(mesh.X, axis=0).max():
            raise ConstraintError("a face has all three vertices on a symmetry plane (it lies in the plane)")
        j, k = mesh.faces[face, (edge + 1) % 3], mesh.faces[face, (edge + 2) % 3]
        ghosts = np.column_stack([k, j, N + np.arange(G)])  # the orientation the kernel reads: (q_k, q_j, p_i)
        self.mesh = ShellMesh(X, np.vstack([mesh.faces, ghosts]), check=False)
        self.n_faces_real = F
        rows = np.broadcast_to(3 * (N + np.arange(G))[:, None, None] + np.arange(3)[None, :, None], (G, 3, 3))
        cols = np.broadcast_to(3 * self.partner[:, None, None] + np.arange(3)[None, None, :], (G, 3, 3))
        nz = self._S != 0.0
        self.A = sp.csr_matrix((np.concatenate([np.ones(3 * N), self._S[nz]]),
                                (np.concatenate([np.arange(3 * N), rows[nz]]),
                                 np.concatenate([np.arange(3 * N), cols[nz]]))), shape=(3 * (N + G), 3 * N))
        self.AT = self.A.T.tocsr()
        self._hessian_map = None  # (T, indices, indptr): the reduction of the extended pattern

    def extend(self, x: np.ndarray) -> np.ndarray:
        """(N + G, 3) positions: x, then each ghost vertex at the mirror image of its partner."""
        ghosts = np.einsum("gij,gj->gi", self._S, x[self.partner]) + self._c
        return np.ascontiguousarray(np.vstack([x, ghosts]))

    def pad(self, rows: np.ndarray) -> np.ndarray:
        """A per-face array of F rows with one zero row per ghost appended; a placeholder (not F rows) as is."""
        if rows.shape[0] != self.n_faces_real:
            return rows
        return np.ascontiguousarray(np.concatenate([rows, np.zeros((len(self.face),) + rows.shape[1:])]))

    def fold_face_gradients(self, local: np.ndarray) -> np.ndarray:
        """Real faces' (F, 18) stencil gradients with each ghost slot moved onto its partner slot ``S^T g``."""
        local = local.reshape(-1, 6, 3).copy()
        f, i = self.face, self.edge
        local[f, i] += np.einsum("gji,gj->gi", self._S, local[f, 3 + i])
        local[f, 3 + i] = 0.0
        return local.reshape(-1, 18)

    def reduce_gradient(self, grad_ext: np.ndarray) -> np.ndarray:
        """(N, 3) ``A^T g_ext``."""
        return (self.AT @ grad_ext.reshape(-1)).reshape(-1, 3)

    def reduce_hessian(self, H_ext: sp.csr_matrix) -> sp.csr_matrix:
        """``A^T H_ext A`` for a Hessian of the extended pattern; the same CSR structure every call.

        The map from extended entries to reduced ones is built once: entry
        (r, s) adds ``A[r, i] A[s, j] h`` to entry (i, j).
        """
        if self._hessian_map is None:
            self._hessian_map = _reduction_map(self.A, H_ext.indptr, H_ext.indices)
        T, indices, indptr = self._hessian_map
        n = self.A.shape[1]
        return sp.csr_matrix((T @ H_ext.data, indices, indptr), shape=(n, n))


def _reduction_map(A: sp.csr_matrix, indptr: np.ndarray, indices: np.ndarray):
    """Sparse ``T`` (nnz_red, nnz_ext) and the reduced CSR structure of ``A^T H A`` for H of this structure."""
    n_ext, n = A.shape
    rows = np.repeat(np.arange(n_ext), np.diff(indptr))
    cols = np.asarray(indices, dtype=np.int64)
    count, start = np.diff(A.indptr), A.indptr[:-1]
    n1, n2 = count[rows], count[cols]
    total = n1 * n2
    entry = np.repeat(np.arange(len(cols)), total)
    local = np.arange(total.sum()) - np.repeat(np.cumsum(total) - total, total)
    ia = start[rows][entry] + local // n2[entry]
    ib = start[cols][entry] + local % n2[entry]
    key = A.indices[ia].astype(np.int64) * n + A.indices[ib]
    keys, slot = np.unique(key, return_inverse=True)
    T = sp.csr_matrix((A.data[ia] * A.data[ib], (slot.ravel(), entry)), shape=(len(keys), len(cols)))
    red_indptr = np.concatenate([[0], np.cumsum(np.bincount(keys // n, minlength=n))])
    return T, keys % n, red_indptr


class SymmetricShellEnergy(ShellEnergy):
    """``ShellEnergy`` of a symmetry model: the part of a mirror-symmetric shell on one side of its planes.

    Takes ``ShellEnergy``'s arguments plus ``symmetry``, a list of
    ``SymmetryPlane``.  Every edge on a plane bends as if the mirror image of
    its face were there (module docstring); everything else (weights, read-outs,
    ``thickness``/``density`` with ``update_weights``, ``bstar``) is
    ``ShellEnergy``'s on the real faces.  The energy, gradient and Hessian are
    those of the extended mesh composed with ``x_ext = A x + c_ext``, exact.
    Pass the same planes as constraints to ``solve`` (a symmetric state keeps
    the plane nodes on the planes).
    """

    def __init__(self, mesh: ShellMesh, material: Material, symmetry, thickness=None, density=None, bstar=None,
                 law: Density | None = None):
        self.symmetry = list(symmetry) if isinstance(symmetry, (list, tuple)) else [symmetry]
        self._ghosts = GhostLayer(mesh, self.symmetry)
        self._extended = ShellEnergy(self._ghosts.mesh, material, law=law)
        super().__init__(mesh, material, thickness=thickness, density=density, bstar=bstar, law=law)

    def _run(self, x, mode, face_energy=_EMPTY2, b_out=_EMPTY3, bstar=None, face_grad=_EMPTY18, **kernel):
        ghosts, ext = self._ghosts, self._extended
        x = _check_positions(x, self.n_vertices)
        ext.bstar = ghosts.pad(self.bstar if bstar is None else bstar)
        ext._k_stretch, ext._k_bend = ghosts.pad(self._k_stretch), ghosts.pad(self._k_bend)
        if "face_data" in kernel:
            kernel["face_data"] = ghosts.pad(kernel["face_data"])
        buffers = [ghosts.pad(b) for b in (face_energy, b_out, face_grad)]
        es, eb, grad, hess = ShellEnergy._run(ext, ghosts.extend(x), mode, *buffers[:2], None, buffers[2], **kernel)
        F = self.mesh.n_faces
        for given, padded in zip((face_energy, b_out), buffers[:2]):
            given[:] = padded[:F]
        if face_grad.shape[0] == F:
            face_grad[:] = ghosts.fold_face_gradients(buffers[2][:F])
        grad = None if grad is None else ghosts.reduce_gradient(grad)
        hess = None if hess is None else ghosts.reduce_hessian(hess)
        return es, eb, grad, hess


class MirroredMesh:
    """The whole mesh of a symmetry model: ``mesh`` reflected in each plane in turn.

    Vertices on a plane are shared by the two halves; the copies' faces are
    reversed so that normals keep their side.  The model's vertices and faces
    come first, in their numbering (``full.X[:N] == mesh.X``).  ``unfold(x)``
    maps a state of the model to the whole mesh (each copy moved as the
    mirror image of its original).
    """

    def __init__(self, mesh: ShellMesh, planes):
        self.planes = list(planes)
        self._copied = []  # per plane: the vertices (of the mesh so far) off that plane
        X, faces = mesh.X, mesh.faces
        tol = 1e-9 * max(float(np.ptp(mesh.X, axis=0).max()), np.finfo(float).tiny)
        for plane in self.planes:
            off = np.nonzero(np.abs((X - plane.point) @ plane.normal) > tol)[0]
            index = np.arange(len(X))
            index[off] = len(X) + np.arange(len(off))
            X = np.vstack([X, plane.reflect(X[off])])
            faces = np.vstack([faces, index[faces][:, [0, 2, 1]]])
            self._copied.append(off)
        self.mesh = ShellMesh(X, faces)

    def unfold(self, x: np.ndarray) -> np.ndarray:
        """(N_full, 3) positions of the whole mesh for model positions x (N, 3)."""
        x = np.asarray(x, dtype=np.float64).reshape(-1, 3)
        for plane, off in zip(self.planes, self._copied):
            x = np.vstack([x, plane.reflect(x[off])])
        return x
