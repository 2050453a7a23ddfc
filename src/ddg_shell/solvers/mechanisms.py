"""Rigid-body modes that the constraints leave free, and loads they cannot balance.

A shell piece that no support holds (no supports at all, a part cut free by
duplicate vertices, a vertex in no face), or that is held only on a line or
at a point (a single row of clamped nodes is a hinge, a single clamped node a
ball joint), can move rigidly at no energy cost.  Such a motion ``m`` is a
null vector of the constrained Hessian at the reference, and a dead load
that does work on it, ``f . m != 0``, cannot be balanced by any
deformation: the internal forces do no work on a rigid motion, so the
residual along ``m`` stays ``|f . m|`` whatever the shell does (translations),
or until the piece has swung round (rotations, a pendulum).

``free_rigid_modes`` finds these modes without an eigen-solve: it builds the
six rigid motions of every connected piece of the mesh (translations and
infinitesimal rotations about the piece's centroid), keeps the combinations
the constraint map admits (``m`` in the range of ``P``), and of those the
ones the Hessian at the reference does not resist (other forms, springs for
instance, may hold a piece the constraints leave free).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

_NULL = 1e-8  # relative size below which a residual or a stiffness counts as zero


@dataclass
class FreeModes:
    """Zero-energy rigid-body modes of a constrained problem at its reference.

    Attributes
    ----------
    reduced : (n_q, k) the modes as reduced unknowns ``dq`` (``P dq`` is the motion).
    full : (3N, k) the motions ``P dq``, orthonormal columns.
    translations : dimension of the pure translations among them; the rest are rotations.
    loose_vertices : vertices in no face among the modes' support.
    free_pieces : pieces of the mesh that nothing holds (all six rigid motions free).
    partly_held : pieces held only at a node, along a line or in some directions (a hinge,
        a ball joint: a single row of clamped nodes, a single clamped node).
    """

    reduced: np.ndarray
    full: np.ndarray
    translations: int
    loose_vertices: np.ndarray
    free_pieces: int
    partly_held: int

    @property
    def count(self) -> int:
        return self.full.shape[1]

    @property
    def rotations(self) -> int:
        return self.count - self.translations

    def load_work(self, force: np.ndarray) -> np.ndarray:
        """(k,) work of a (3N,) or (N, 3) force on each unit mode."""
        return self.full.T @ np.asarray(force, dtype=np.float64).reshape(-1)

    def describe(self) -> str:
        """One sentence naming the free modes and their likely cause."""
        kinds = [f"{n} {word}{'s' * (n > 1)}" for n, word in
                 ((self.translations, "translation"), (self.rotations, "rotation")) if n]
        text = (f"the constraints leave {self.count} rigid-body mode{'s' * (self.count > 1)} free "
                f"({', '.join(kinds)})")
        causes = []
        if self.loose_vertices.size:
            causes.append(f"vertices {self.loose_vertices[:10].tolist()} belong to no face")
        if self.free_pieces:
            causes.append(f"{self.free_pieces} piece{'s' * (self.free_pieces > 1)} of the mesh held by nothing "
                          "(no supports, or a part cut free, e.g. by duplicate vertices)")
        if self.partly_held:
            causes.append(f"{self.partly_held} piece{'s' * (self.partly_held > 1)} held only at one node, "
                          "along one line or in some directions (a single row of clamped nodes is a hinge: "
                          "clamp a band two rows wide, band_nodes)")
        return text + ("; " + "; ".join(causes) if causes else "")


def _pieces(mesh, n_vertices: int):
    """Vertex sets of the connected pieces of the mesh (vertices sharing faces) and the loose vertices."""
    if mesh is None:
        return [np.arange(n_vertices)], np.zeros(0, dtype=np.int64)
    faces = np.asarray(mesh.faces)
    rows = np.repeat(faces, 3, axis=1).ravel()
    cols = np.tile(faces, (1, 3)).ravel()
    graph = sp.csr_matrix((np.ones(rows.size), (rows, cols)), shape=(n_vertices, n_vertices))
    _, labels = connected_components(graph, directed=False)
    in_face = np.zeros(n_vertices, dtype=bool)
    in_face[faces.ravel()] = True
    loose = np.nonzero(~in_face)[0]
    order = np.argsort(labels[in_face], kind="stable")
    held = np.nonzero(in_face)[0][order]
    splits = np.nonzero(np.diff(labels[held]))[0] + 1
    return np.split(held, splits), loose


def _rigid_basis(X: np.ndarray, pieces, loose):
    """Orthonormal rigid motions of every piece (sparse (3N, m)), which columns are translations, and
    the piece of each column (loose vertices are pieces of their own, numbered after the others)."""
    n = 3 * len(X)
    rows, cols, vals, is_translation, piece = [], [], [], [], []
    col = 0
    for p, nodes in enumerate(pieces):
        arm = X[nodes] - X[nodes].mean(axis=0)
        local = np.zeros((3 * len(nodes), 6))
        for k in range(3):
            local[k::3, k] = 1.0
            e = np.zeros(3)
            e[k] = 1.0
            local[:, 3 + k] = np.cross(e, arm).ravel()
        # translations are orthogonal to the centroidal rotations; orthonormalize each group apart
        for group, translation in ((local[:, :3], True), (local[:, 3:], False)):
            u, s, _ = np.linalg.svd(group, full_matrices=False)
            keep = s > _NULL * max(s.max(), 1e-300)
            dofs = (3 * nodes[:, None] + np.arange(3)).ravel()
            for vec in u[:, keep].T:
                rows.append(dofs)
                cols.append(np.full(dofs.size, col))
                vals.append(vec)
                is_translation.append(translation)
                piece.append(p)
                col += 1
    for p, v in enumerate(loose, start=len(pieces)):
        for k in range(3):
            rows.append(np.array([3 * v + k]))
            cols.append(np.array([col]))
            vals.append(np.array([1.0]))
            is_translation.append(True)
            piece.append(p)
            col += 1
    if col == 0:
        return sp.csc_matrix((n, 0)), np.zeros(0, dtype=bool), np.zeros(0, dtype=np.int64)
    V = sp.csc_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(n, col))
    return V, np.array(is_translation), np.array(piece)


def _null_combinations(gram: np.ndarray, scale: float) -> np.ndarray:
    """Orthonormal combinations c with c^T gram c <= (_NULL scale)^2 (gram symmetric positive semidefinite)."""
    if gram.shape[0] == 0:
        return np.zeros((0, 0))
    w, u = np.linalg.eigh(0.5 * (gram + gram.T))
    return u[:, w <= (_NULL * scale) ** 2]


def free_rigid_modes(mesh, cmap, K_ref: sp.spmatrix, X_ref: np.ndarray) -> FreeModes:
    """Rigid-body modes that ``cmap`` admits and the reduced Hessian ``K_ref`` (at ``X_ref``) does not resist.

    Parameters
    ----------
    mesh : ShellMesh or None (None: all vertices form one piece).
    cmap : ConstraintMap of the problem.
    K_ref : (n_q, n_q) reduced Hessian at the reference.
    X_ref : (N, 3) reference positions.
    """
    X = np.asarray(X_ref, dtype=np.float64).reshape(-1, 3)
    pieces, loose = _pieces(mesh, len(X))
    V, is_translation, piece = _rigid_basis(X, pieces, loose)
    empty = FreeModes(np.zeros((cmap.n_q, 0)), np.zeros((3 * len(X), 0)), 0, np.zeros(0, np.int64), 0, 0)
    if V.shape[1] == 0 or cmap.n_q == 0:
        return empty
    # admissible: V c = P dq for some dq (the least-squares dq reproduces V c)
    dQ = cmap.least_squares(V)
    W = V - cmap.P @ dQ
    C = _null_combinations((W.T @ W).toarray(), 1.0)
    if C.shape[1] == 0:
        return empty
    # zero energy: K_ref dq = 0, relative to the Hessian's scale (V and C are orthonormal, so |dq| <= 1)
    dq = dQ @ C
    K_scale = float(np.abs(K_ref.diagonal()).max()) or 1.0
    Z = K_ref @ dq
    C = C @ _null_combinations(Z.T @ Z, K_scale)
    if C.shape[1] == 0:
        return empty
    # the modes: coefficients C (orthonormal) in the orthonormal rigid basis V, so V C is orthonormal
    rotation_rank = np.linalg.matrix_rank(C[~is_translation], tol=1e-6) if (~is_translation).any() else 0
    piece_rank = np.array([np.linalg.matrix_rank(C[piece == p], tol=1e-6) for p in range(len(pieces))], dtype=int)
    support = np.unique(np.nonzero(np.abs(V @ C).max(axis=1) > _NULL)[0] // 3)
    return FreeModes(dQ @ C, V @ C, C.shape[1] - int(rotation_rank), np.intersect1d(loose, support),
                     free_pieces=int(np.count_nonzero(piece_rank == 6)),
                     partly_held=int(np.count_nonzero((piece_rank > 0) & (piece_rank < 6))))
