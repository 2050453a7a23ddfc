"""Boundary conditions as affine maps ``x = x0(params) + P q``.

``q`` are the free unknowns, ``P`` is a sparse (3N, n_q) matrix and ``x0``
holds the prescribed part.  Each constraint claims some DOFs (vertex-major,
``3 i + c``); DOFs nobody claims stay free (one column of ``P`` each).

* ``Clamp``: fix components of a node set at the reference (or at a given
  displacement).
* ``RigidBlock``: nodes move as ``x_i = c + R(theta) (X_i - c) + sum_k q_k d_k``:
  rotated rigidly by a prescribed angle ``theta`` about ``axis`` through
  ``center`` and free to translate along orthonormal directions ``d_k``
  (one shared unknown each).  ``RigidTranslation`` (no rotation) and
  ``PrescribedRotation`` (rotation plus optional slide) are its two uses.

Constraints are mutable (e.g. ``rotation.angle = ...``); ``ConstraintMap``
re-reads ``x0`` each time it is asked.  Reactions are ``grad E_total`` at the
constrained DOFs: the force the support exerts on the shell.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from .errors import ConstraintError
from .mesh.shell_mesh import ShellMesh


def node_indices(nodes, n_vertices: int, what: str = "nodes", unique: bool = True) -> np.ndarray:
    """(k,) int64 vertex indices of a node set, validated.

    Parameters
    ----------
    nodes : array_like of int, or boolean mask
        Integer vertex indices (any shape, flattened; a scalar is one node),
        or a boolean mask of shape ``(n_vertices,)`` whose True entries are
        the nodes (as ``X[:, 0] == 0`` gives).  Floating-point arrays are
        refused, even integer-valued ones (``[0.0, 1.0]``): a 0/1 float mask
        would otherwise silently become nodes 0 and 1; convert with
        ``np.asarray(nodes, dtype=int)`` or ``np.nonzero(mask)[0]``.
    n_vertices : int
        Vertex count of the mesh the indices refer to.
    what : str
        Name of the argument, used in error messages (e.g. ``"Clamp nodes"``).
    unique : bool
        Sort and drop repeats (default); ``False`` keeps the given order and
        repeats (loads given per node).

    Raises
    ------
    ConstraintError
        On an empty set, a mask of the wrong length, non-integer values
        (floats, NaN, strings) or indices outside ``0 .. n_vertices - 1``.
    """
    arr = np.asarray(nodes)
    if arr.dtype == bool:
        if arr.shape != (n_vertices,):
            raise ConstraintError(f"{what}: a boolean mask must have one entry per vertex, shape ({n_vertices},); "
                                  f"got shape {arr.shape}")
        arr = np.nonzero(arr)[0]
    elif arr.size and not np.issubdtype(arr.dtype, np.integer):
        sample = arr.ravel()[:3].tolist()
        raise ConstraintError(f"{what}: node indices must be integers or a boolean mask; got {arr.dtype} values "
                              f"{sample} (convert whole numbers with np.asarray(nodes, dtype=int))")
    arr = arr.astype(np.int64).ravel()
    if arr.size == 0:
        raise ConstraintError(f"{what}: empty node set")
    outside = (arr < 0) | (arr >= n_vertices)
    if outside.any():
        raise ConstraintError(f"{what}: node indices {np.unique(arr[outside])[:10].tolist()} do not exist "
                              f"(mesh has {n_vertices} vertices)")
    return np.unique(arr) if unique else arr


def vector3(value, what: str) -> np.ndarray:
    """A finite (3,) float vector; ``ValueError`` naming ``what`` otherwise (e.g. a 2-vector force)."""
    v = np.asarray(value, dtype=np.float64)
    if v.shape != (3,):
        raise ValueError(f"{what} must be a 3-vector (x, y, z components); got shape {v.shape}")
    if not np.all(np.isfinite(v)):
        raise ValueError(f"{what} is not finite: {v.tolist()}")
    return v


def node_vectors(values, n_nodes: int, what: str) -> np.ndarray:
    """(n_nodes, 3) float rows from one 3-vector (shared by all nodes) or one row per node; finite.

    Raises ``ValueError`` naming ``what`` for any other shape or a non-finite entry.
    """
    v = np.asarray(values, dtype=np.float64)
    if v.shape != (3,) and v.shape != (n_nodes, 3):
        raise ValueError(f"{what} must be one 3-vector or one row per node, shape (3,) or ({n_nodes}, 3); "
                         f"got shape {v.shape}")
    if not np.all(np.isfinite(v)):
        raise ValueError(f"{what} is not finite")
    return np.broadcast_to(v, (n_nodes, 3)).copy()


def rotation_matrix(axis, angle: float) -> np.ndarray:
    """(3, 3) right-handed rotation by ``angle`` (radians) about ``axis``."""
    k = np.asarray(axis, dtype=np.float64)
    k = k / np.linalg.norm(k)
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


class Clamp:
    """Fix ``components`` of ``nodes`` at reference position plus ``displacement``.

    Parameters
    ----------
    mesh : ShellMesh
    nodes : array of int or boolean mask
        See ``node_indices``.
    components : iterable of {0, 1, 2}
        Which coordinates are fixed (default all three).
    displacement : (3,) or (k, 3), optional
        Prescribed displacement of the fixed components (default zero); rows
        follow the given ``nodes`` (the first row of a repeated node counts).
    """

    def __init__(self, mesh: ShellMesh, nodes, components=(0, 1, 2), displacement=None):
        self.mesh = mesh
        given = node_indices(nodes, mesh.n_vertices, "Clamp nodes", unique=False)
        self.nodes, first = np.unique(given, return_index=True)
        comps = np.unique(np.asarray(components).ravel())
        if not (comps.size and np.issubdtype(comps.dtype, np.integer) and np.isin(comps, (0, 1, 2)).all()):
            raise ConstraintError(f"Clamp components must be a non-empty subset of (0, 1, 2); got {components!r}")
        self.components = comps.astype(np.int64)
        self.displacement = (np.zeros((len(self.nodes), 3)) if displacement is None
                             else node_vectors(displacement, len(given), "Clamp displacement")[first])

    def claimed_dofs(self) -> np.ndarray:
        return (3 * self.nodes[:, None] + self.components[None, :]).ravel()

    def prescribed(self) -> np.ndarray:
        """Prescribed values of ``claimed_dofs()``."""
        x = self.mesh.X[self.nodes] + self.displacement
        return x[:, self.components].ravel()

    def columns(self) -> list[np.ndarray]:
        return []


class RigidBlock:
    """Nodes moving rigidly: ``x_i = c + R(angle) (X_i - c) + sum_k q_k d_k``.

    Parameters
    ----------
    mesh : ShellMesh
    nodes : array of int or boolean mask
        See ``node_indices``.
    directions : (n_d, 3), optional
        Free translation directions (orthonormalized); empty = no translation.
    axis, center, angle :
        Prescribed rotation (radians) about ``axis`` through ``center``;
        ``angle`` may be changed later (continuation).
    """

    def __init__(self, mesh: ShellMesh, nodes, directions=(), axis=(0.0, 1.0, 0.0), center=None, angle=0.0):
        self.mesh = mesh
        self.nodes = node_indices(nodes, mesh.n_vertices, f"{type(self).__name__} nodes")
        d = np.asarray(directions, dtype=np.float64)
        if d.size % 3 or not np.all(np.isfinite(d)):
            raise ConstraintError(f"{type(self).__name__} directions must be finite 3-vectors; got {d.tolist()}")
        d = d.reshape(-1, 3)
        if len(d):
            q, r = np.linalg.qr(d.T)
            if np.any(np.abs(np.diag(r)) < 1e-12):
                raise ConstraintError("block translation directions are linearly dependent")
            d = q.T
        self.directions = d
        self.axis = vector3(axis, "rotation axis")
        if np.linalg.norm(self.axis) == 0:
            raise ConstraintError("rotation axis must be non-zero")
        self.center = mesh.X[self.nodes].mean(axis=0) if center is None else vector3(center, "rotation center")
        self.angle = float(angle)
        if not np.isfinite(self.angle):
            raise ConstraintError(f"rotation angle must be finite; got {angle}")

    def claimed_dofs(self) -> np.ndarray:
        return (3 * self.nodes[:, None] + np.arange(3)[None, :]).ravel()

    def prescribed(self) -> np.ndarray:
        R = rotation_matrix(self.axis, self.angle)
        return (self.center + (self.mesh.X[self.nodes] - self.center) @ R.T).ravel()

    def columns(self) -> list[np.ndarray]:
        """One column (values on ``claimed_dofs()``) per free direction."""
        return [np.tile(d, len(self.nodes)) for d in self.directions]


class RigidTranslation(RigidBlock):
    """Node block translating rigidly along ``directions`` (one shared unknown each)."""

    def __init__(self, mesh, nodes, directions):
        super().__init__(mesh, nodes, directions=directions)


class PrescribedRotation(RigidBlock):
    """Node block rotated by ``angle`` about ``axis`` through ``center``, optionally sliding along ``slide``."""

    def __init__(self, mesh, nodes, axis, center, angle=0.0, slide=None):
        super().__init__(mesh, nodes, directions=() if slide is None else [slide], axis=axis,
                         center=center, angle=angle)


class ConstraintMap:
    """The affine map ``x = x0 + P q`` assembled from a list of constraints.

    Parameters
    ----------
    n_vertices : int
    constraints : list of Clamp / RigidBlock / SymmetryPlane (may be empty)
        Each provides ``claimed_dofs()``, ``prescribed()`` (their values in
        ``x0``) and ``columns()``: a list of columns on the claimed DOFs (one
        shared unknown each) or one sparse (len(claimed), k) block of them.
    """

    def __init__(self, n_vertices: int, constraints=()):
        self.n_vertices = n_vertices
        self.constraints = list(constraints)
        n = 3 * n_vertices
        owner = np.full(n, -1)
        for ci, con in enumerate(self.constraints):
            if getattr(con, "mesh", None) is not None and con.mesh.n_vertices != n_vertices:
                raise ConstraintError("constraint built on a different mesh")
            dofs = con.claimed_dofs()
            clash = dofs[owner[dofs] >= 0]
            if clash.size:
                raise ConstraintError(f"nodes {np.unique(clash // 3)[:10].tolist()} are claimed by two constraints")
            owner[dofs] = ci
        self.free_dofs = np.nonzero(owner < 0)[0]
        self.constrained_dofs = np.nonzero(owner >= 0)[0]
        rows = [self.free_dofs]
        cols = [np.arange(len(self.free_dofs))]
        vals = [np.ones(len(self.free_dofs))]
        n_q = len(self.free_dofs)
        for con in self.constraints:
            dofs = con.claimed_dofs()
            block = con.columns()
            if sp.issparse(block):  # many columns at once: (len(dofs), k) on the claimed DOFs
                block = block.tocoo()
                rows.append(dofs[block.row])
                cols.append(n_q + block.col)
                vals.append(block.data)
                n_q += block.shape[1]
                continue
            for col in block:
                rows.append(dofs)
                cols.append(np.full(len(dofs), n_q))
                vals.append(col)
                n_q += 1
        self.n_q = n_q
        self.P = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n_q))
        self.PT = self.P.T.tocsr()
        self._is_selection = n_q == len(self.free_dofs)
        self._col_norm2 = np.asarray(self.P.multiply(self.P).sum(axis=0)).ravel()
        self._selection_cache = None  # (H indptr, H indices, K indptr, K indices, positions in H.data)

    @classmethod
    def of(cls, n_vertices: int, constraints) -> "ConstraintMap":
        """Accept None, a single constraint, a list, or a ConstraintMap."""
        if isinstance(constraints, ConstraintMap):
            if constraints.n_vertices != n_vertices:
                raise ConstraintError("constraint map built for a different vertex count")
            return constraints
        if constraints is None:
            constraints = []
        elif not isinstance(constraints, (list, tuple)):
            constraints = [constraints]
        return cls(n_vertices, constraints)

    def x0(self) -> np.ndarray:
        """(3N,) prescribed part (zero on free DOFs), at the constraints' current parameters."""
        x0 = np.zeros(3 * self.n_vertices)
        for con in self.constraints:
            x0[con.claimed_dofs()] = con.prescribed()
        return x0

    def positions(self, q: np.ndarray, x0: np.ndarray | None = None) -> np.ndarray:
        """(N, 3) positions for reduced unknowns q."""
        x0 = self.x0() if x0 is None else x0
        return (x0 + self.P @ q).reshape(-1, 3)

    def reduce_positions(self, x: np.ndarray, x0: np.ndarray | None = None) -> np.ndarray:
        """Least-squares q with ``x0 + P q`` closest to x (exact on free DOFs)."""
        x0 = self.x0() if x0 is None else x0
        return self.least_squares(np.asarray(x).reshape(-1) - x0)

    def least_squares(self, motion):
        """The reduced unknowns ``dq`` with ``P dq`` closest to ``motion``: ``(3N,)`` or ``(3N, k)``, dense or
        sparse (P's columns are orthogonal, so ``dq = D^-1 P^T motion`` with ``D = diag(P^T P)``)."""
        if sp.issparse(motion):
            return sp.csc_matrix(sp.diags(1.0 / self._col_norm2) @ (self.PT @ motion))
        projected = self.PT @ motion
        return projected / (self._col_norm2 if projected.ndim == 1 else self._col_norm2[:, None])

    def reduce_vector(self, g: np.ndarray) -> np.ndarray:
        """P^T g for a (3N,) or (N, 3) vector."""
        return self.PT @ np.asarray(g).reshape(-1)

    def reduce_matrix(self, H: sp.spmatrix) -> sp.csr_matrix:
        """P^T H P (row/column selection when P is a pure selection).

        For a selection, the positions of the kept entries in ``H.data`` are
        found once per sparsity pattern (the shell's Hessian keeps its pattern
        between calls) and later calls only gather values: 25x faster than
        slicing at 570k DOFs.
        """
        if not self._is_selection:
            return (self.PT @ H @ self.P).tocsr()
        H = H.tocsr()
        cache = self._selection_cache
        if cache is None or not (np.array_equal(cache[0], H.indptr) and np.array_equal(cache[1], H.indices)):
            probe = sp.csr_matrix((np.arange(1.0, H.nnz + 1.0), H.indices, H.indptr), shape=H.shape)
            kept = probe[self.free_dofs][:, self.free_dofs]
            cache = (H.indptr.copy(), H.indices.copy(), kept.indptr, kept.indices,
                     kept.data.astype(np.int64) - 1)
            self._selection_cache = cache
        n = len(self.free_dofs)
        return sp.csr_matrix((H.data[cache[4]], cache[3], cache[2]), shape=(n, n))


def reaction_forces(gradient: np.ndarray, nodes) -> np.ndarray:
    """(k, 3) reactions at ``nodes`` (indices in the given order, or a mask): the total-energy gradient there.

    ``gradient`` is (N, 3) or (3N,); the reaction is the support force on the shell.
    """
    g = np.asarray(gradient).reshape(-1, 3)
    return g[node_indices(nodes, len(g), "reaction nodes", unique=False)]


def reaction_moment(x: np.ndarray, gradient: np.ndarray, nodes, point) -> np.ndarray:
    """(3,) moment about ``point`` of the reactions at ``nodes``: ``sum (x_i - c) x R_i``."""
    x = np.asarray(x).reshape(-1, 3)
    nodes = node_indices(nodes, len(x), "reaction nodes")
    arm = x[nodes] - np.asarray(point, dtype=np.float64)
    return np.cross(arm, reaction_forces(gradient, nodes)).sum(axis=0)


def band_nodes(mesh: ShellMesh, boundary, width: float | None = None) -> np.ndarray:
    """Nodes within ``width`` of a part of the boundary (a band clamp).

    Parameters
    ----------
    mesh : ShellMesh
    boundary : callable, boolean mask or vertex indices
        Selects boundary vertices: ``boundary(X)`` returning a node set over
        all vertices (only boundary vertices are considered), or a node set
        itself: an (N,) mask or indices (see ``node_indices``).
        The boundary curve is made of the boundary edges with both ends selected.
    width : float, optional
        Band width measured from that curve; default ``2 * mean edge length``
        (two triangle rows, spec 2.3).  A small tolerance (1e-9 relative) is added.

    Returns
    -------
    Sorted vertex indices (boundary vertices included).

    Notes
    -----
    Where the default band clamps (``benchmarks/clamp_line.py``, linear
    cantilever and pressure-loaded clamped disc): as a clamp line 1.5 row
    spacings from the boundary, half a row inside the band's inner edge.  On
    structured grids (row spacing = grid step ``s``, band = three node rows)
    the measured line is at 1.5003 s (strip, 10,593 vertices) and 1.509 s
    (concentric disc, 19,441 vertices), and with it the strip converges at
    second order (-0.073 % to -0.0003 % over h = 0.5 to 0.031).  On gmsh
    meshes it is 1.31 mean edge lengths on the disc (about 1.5 equilateral row
    heights); on gmsh strips the free part's own first-order error moves the
    fitted line with the strip's length (1.2-1.3 mean edges extrapolated to
    zero length).  So the clamped length is ``L - 1.5 s``, not ``L - width``
    (the inner edge) nor ``L - width / 2`` (mid-band).  ``mesh.strip(...,
    clamp_band="root")`` puts the band outside the strip, making the physical
    edge the clamp line.
    """
    from scipy.spatial import cKDTree

    X = mesh.X
    mask = np.zeros(mesh.n_vertices, dtype=bool)
    mask[node_indices(boundary(X) if callable(boundary) else boundary, mesh.n_vertices, "band_nodes boundary")] = True
    edges = mesh.boundary_edges
    edges = edges[mask[edges[:, 0]] & mask[edges[:, 1]]]
    if len(edges) == 0:
        raise ConstraintError("band_nodes: no boundary edge has both ends selected")
    width = 2.0 * mesh.mean_edge_length() if width is None else float(width)
    if width < 0:
        raise ConstraintError("band width must be non-negative")
    a, b = X[edges[:, 0]], X[edges[:, 1]]
    seg_len = np.linalg.norm(b - a, axis=1).max()
    tree = cKDTree(0.5 * (a + b))
    k = min(len(edges), 8)
    _, nearest = tree.query(X, k=k)
    nearest = nearest.reshape(len(X), k)
    pa, pb = a[nearest], b[nearest]
    ab = pb - pa
    t = np.clip(np.einsum("nkc,nkc->nk", X[:, None, :] - pa, ab) / np.einsum("nkc,nkc->nk", ab, ab), 0, 1)
    dist = np.linalg.norm(X[:, None, :] - (pa + t[..., None] * ab), axis=2).min(axis=1)
    tol = 1e-9 * max(width, seg_len)
    return np.nonzero(dist <= width + tol)[0]
