"""Follower pressure: the work ``p V`` of a pressure on the enclosed volume (closed or capped surfaces).

The volume of the loaded faces relative to a reference point ``c``::

    V(x) = 1/6 sum_f ((x_a - c) x (x_b - c)) . (x_c - c)        (f = (a, b, c), outward normals)

is the signed volume of the cones from ``c`` over the faces.  On a closed
surface it is the enclosed volume and does not depend on ``c``.  On an open
surface it depends on ``c`` through the cone over the boundary: two points
give volumes that differ by a function of the boundary positions alone, so
the load is the same on the free DOFs exactly when the boundary is fixed
(clamped or pinned); otherwise close the surface (a cap of faces in
``faces``) or choose ``c`` knowingly.  The pressure follows the surface (its
force on a face is ``p`` times the current area-weighted normal), and it is
conservative with the energy ``-p (V(x) - V(X))``.

Derivatives per face (``y = x - c``): ``dV/dy_a = (y_b x y_c)/6`` (cyclic) and
the 9 x 9 Hessian ``1/6 [[0, -S_c, S_b], [S_c, 0, -S_a], [-S_b, S_a, 0]]``
with ``S_v w = v x w``; its lower blocks are the exact negated transposes of
the upper ones, so the assembled Hessian is symmetric to the last bit.  It is
scattered into the shell's ``sparsity.HessianPattern`` (the face stencils of
the mesh), so ``ShellEnergy + Pressure`` adds two matrices of one pattern.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from ..forms import Form, _check_positions, load_scale
from ..mesh.shell_mesh import ShellMesh
from ..sparsity import HessianPattern


def _face_subset(mesh: ShellMesh, faces) -> np.ndarray:
    """(k,) sorted face indices from None (all), indices or a boolean face mask."""
    if faces is None:
        return np.arange(mesh.n_faces)
    arr = np.asarray(faces)
    if arr.dtype == bool:
        if arr.shape != (mesh.n_faces,):
            raise ValueError(f"a boolean face mask must have one entry per face, shape ({mesh.n_faces},); "
                             f"got {arr.shape}")
        arr = np.nonzero(arr)[0]
    elif not np.issubdtype(arr.dtype, np.integer):
        raise ValueError(f"faces must be integer face indices or a boolean mask; got dtype {arr.dtype}")
    arr = np.unique(arr.astype(np.int64).ravel())
    if arr.size == 0 or arr[0] < 0 or arr[-1] >= mesh.n_faces:
        raise ValueError(f"faces must be a non-empty set of indices in 0 .. {mesh.n_faces - 1}")
    return arr


def _skew(v: np.ndarray) -> np.ndarray:
    """(k, 3, 3) cross-product matrices ``S v_k`` with ``S w = v x w``."""
    S = np.zeros(v.shape[:-1] + (3, 3))
    S[..., 0, 1], S[..., 0, 2], S[..., 1, 2] = -v[..., 2], v[..., 1], -v[..., 0]
    S[..., 1, 0], S[..., 2, 0], S[..., 2, 1] = v[..., 2], -v[..., 1], v[..., 0]
    return S


class FaceScatter:
    """Scatter of per-face 9 x 9 blocks (the face's own three vertices) into the mesh's shell Hessian pattern."""

    def __init__(self, mesh: ShellMesh, faces: np.ndarray):
        self.pattern = HessianPattern.from_stencils(np.column_stack([mesh.faces, mesh.opposite_vertex]),
                                                    mesh.n_vertices)
        vid = mesh.faces[faces]                                   # (k, 3)
        start = self.pattern.block_pos[faces][:, :3, :3]          # (k, 3, 3) block starts
        stride = self.pattern.row_stride[vid]                     # (k, 3) row length of each vertex
        c = np.arange(3)
        # position of H[3a + c, 3b + cc] = start[a, b] + c * stride[a] + cc, laid out as (k, a, c, b, cc)
        idx = (start[:, :, None, :, None] + c[None, None, :, None, None] * stride[:, :, None, None, None]
               + c[None, None, None, None, :])
        self._index = idx.reshape(len(faces), 81)

    def matrix(self, blocks: np.ndarray) -> sp.csr_matrix:
        """CSR matrix of the (k, 9, 9) face blocks summed into the pattern."""
        data = np.bincount(self._index.ravel(), weights=blocks.reshape(-1), minlength=self.pattern.nnz)
        return self.pattern.matrix(data)


class Pressure(Form):
    """Follower pressure ``p`` (force per area, positive along the face normals) on ``faces`` (default all).

    Energy ``-scale p (V(x) - V(X))`` with ``V`` the volume of the module
    docstring, relative to ``reference_point`` (3,) (default the centroid of
    the loaded faces' reference vertices).  ``p`` and ``scale`` are plain
    attributes (a pressure path sets ``pressure.scale`` or ``pressure.p``).
    ``closed`` says whether the loaded faces form a closed surface (every
    edge shared by two loaded faces): only then is the volume independent of
    the reference point; on an open surface the result depends on the point
    unless the boundary is fixed (module docstring).

    ``external_force()`` is the pressure force at the reference
    configuration, ``scale p dV/dx(X)``: the solvers use it as the load's
    size (the convergence scale) and in the check for unsupported rigid modes.
    """

    def __init__(self, mesh: ShellMesh, p: float, faces=None, reference_point=None):
        if not isinstance(mesh, ShellMesh):
            raise TypeError("mesh must be a ShellMesh")
        self.mesh = mesh
        self.n_vertices = mesh.n_vertices
        self.p = load_scale(p, "Pressure p")
        self.scale = 1.0
        self.faces = _face_subset(mesh, faces)
        tri = mesh.faces[self.faces]
        if reference_point is None:
            reference_point = mesh.X[np.unique(tri)].mean(axis=0)
        point = np.asarray(reference_point, dtype=np.float64)
        if point.shape != (3,) or not np.all(np.isfinite(point)):
            raise ValueError(f"reference_point must be a finite 3-vector; got {reference_point!r}")
        self.reference_point = point
        inside = np.zeros(mesh.n_faces, dtype=bool)
        inside[self.faces] = True
        neighbours = mesh.adjacent_face[self.faces]
        self.closed = bool(np.all((neighbours >= 0) & inside[np.maximum(neighbours, 0)]))
        self._scatter = None
        self._volume0 = self.volume(mesh.X)

    def _pressure(self) -> float:
        return load_scale(self.scale, "Pressure.scale") * load_scale(self.p, "Pressure p")

    def _corners(self, x):
        y = _check_positions(x, self.n_vertices) - self.reference_point
        tri = self.mesh.faces[self.faces]
        return y[tri[:, 0]], y[tri[:, 1]], y[tri[:, 2]]

    def volume(self, x) -> float:
        """Volume ``V(x)`` of the loaded faces relative to the reference point (length^3)."""
        ya, yb, yc = self._corners(x)
        return float(np.einsum("ij,ij->", np.cross(ya, yb), yc)) / 6.0

    def volume_derivatives(self, x, order: int = 2):
        """``(V, dV/dx (N, 3) or None, d2V/dx2 (3N, 3N) CSR or None)`` by ``order``."""
        ya, yb, yc = self._corners(x)
        V = float(np.einsum("ij,ij->", np.cross(ya, yb), yc)) / 6.0
        grad = hess = None
        if order >= 1:
            local = np.stack([np.cross(yb, yc), np.cross(yc, ya), np.cross(ya, yb)], axis=1) / 6.0  # (k, 3, 3)
            tri = self.mesh.faces[self.faces]
            grad = np.column_stack([np.bincount(tri.ravel(), weights=local[:, :, c].ravel(),
                                                minlength=self.n_vertices) for c in range(3)])
        if order >= 2:
            Sa, Sb, Sc = _skew(ya) / 6.0, _skew(yb) / 6.0, _skew(yc) / 6.0
            blocks = np.zeros((len(self.faces), 3, 3, 3, 3))  # (k, a, b, 3, 3)
            blocks[:, 0, 1], blocks[:, 0, 2], blocks[:, 1, 2] = -Sc, Sb, -Sa
            blocks[:, 1, 0], blocks[:, 2, 0], blocks[:, 2, 1] = Sc, -Sb, Sa  # = transposes (S^T = -S)
            if self._scatter is None:
                self._scatter = FaceScatter(self.mesh, self.faces)
            hess = self._scatter.matrix(blocks.transpose(0, 1, 3, 2, 4))
        return V, grad, hess

    def evaluate(self, x, order=2):
        p = self._pressure()
        V, dV, d2V = self.volume_derivatives(x, order)
        energy = -p * (V - self._volume0)
        return energy, (None if dV is None else -p * dV), (None if d2V is None else -p * d2V)

    def external_force(self):
        return self._pressure() * self.volume_derivatives(self.mesh.X, 1)[1]
