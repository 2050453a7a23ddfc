"""Helmholtz (PDE) density filter of Lazarov and Sigmund (2011) on a flat isometric chart, with its adjoint.

The filtered density ``rho~`` is the P1 solution of

    (-r^2 laplace + 1) rho~ = rho    on the filter domain,   d rho~ / dn = 0 on its boundary,

for a face-wise constant ``rho``.  In matrices (scikit-fem assembly on the
chart ``(x, s)``, which is isometric to the tape's reference surface):
``A rho~_nodes = T rho`` with ``A = r^2 K + M``, ``K`` the P1 stiffness,
``M`` the P1 mass (lumped by default), ``T_ie = A_e / 3`` for the vertices
``i`` of face ``e`` (the load ``int N_i rho``), and the face densities are the
face means of the nodal field, ``Q rho~_nodes`` (``Q_ei = 1/3``).  So the
filter is the linear map ``F = Q A^-1 T`` (faces -> faces), applied with one
sparse Cholesky-like factorization of ``A`` (SuperLU, computed once); its
transpose ``F^T g = T^T A^-1 (Q^T g)`` (``A`` is symmetric) is the adjoint:
``dJ/drho = F^T dJ/drho~``.

Properties (tests/test_topopt_helmholtz.py):

* the mean is preserved: ``1^T K = 0`` and the row sums of the consistent mass
  equal the lumped diagonal, so ``int rho~ = 1^T M rho~ = 1^T T rho = int rho``
  with either mass in ``A``; the face means integrate the P1 field exactly;
* a constant is reproduced (``F 1 = 1``);
* with the lumped mass and a Delaunay mesh, ``A`` is an M-matrix (off-diagonals
  ``-(cot a + cot b)/2 <= 0``), ``A^-1 >= 0``, so every row of ``F`` is a convex
  combination: the bounds ``[rho_min, 1]`` are kept (the consistent mass can
  undershoot next to a 0/1 jump, and ``rho^p`` needs ``rho > 0``).

Radius: ``r = R_cone / (2 sqrt 3)`` matches the cone filter of radius ``R_cone``
(same second moment of the kernel; Lazarov and Sigmund 2011, eq. 22).
"""

from __future__ import annotations

import math

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

MASSES = ("lumped", "consistent")


def helmholtz_radius(cone_radius: float) -> float:
    """Helmholtz length ``r = R / (2 sqrt 3)`` equivalent to a cone filter of radius ``R`` (same units)."""
    return float(cone_radius) / (2.0 * math.sqrt(3.0))


def p1_matrices(points: np.ndarray, faces: np.ndarray) -> tuple[sp.csr_matrix, sp.csr_matrix]:
    """P1 stiffness ``K`` and consistent mass ``M`` (n x n) on a flat triangle mesh, assembled by scikit-fem.

    ``points`` (n, 2), ``faces`` (F, 3) with every point in some face.
    """
    from skfem import Basis, ElementTriP1, MeshTri
    from skfem.models.poisson import laplace, mass

    mesh = MeshTri(np.ascontiguousarray(points, dtype=np.float64).T, np.ascontiguousarray(faces).T)
    basis = Basis(mesh, ElementTriP1())
    return laplace.assemble(basis).tocsr(), mass.assemble(basis).tocsr()


class HelmholtzFilter:
    """The filter ``F = Q (r^2 K + M)^-1 T`` on a flat triangle mesh (module docstring).

    Parameters
    ----------
    points : (n, 2) chart coordinates (length unit of ``radius``).
    faces : (F, 3) vertex indices into ``points`` (every point used).
    radius : Helmholtz length ``r`` (> 0).
    mass : "lumped" (default, keeps the bounds) or "consistent".
    """

    def __init__(self, points: np.ndarray, faces: np.ndarray, radius: float, mass: str = "lumped"):
        if not radius > 0:
            raise ValueError(f"Helmholtz filter radius must be positive; got {radius}")
        if mass not in MASSES:
            raise ValueError(f"mass must be one of {MASSES}; got {mass!r}")
        faces = np.asarray(faces)
        n, F = len(points), len(faces)
        K, M = p1_matrices(points, faces)
        self.mass_matrix = M
        if mass == "lumped":
            M = sp.diags(np.asarray(M.sum(axis=1)).ravel())
        self.radius, self.mass = float(radius), mass
        p = np.asarray(points, dtype=np.float64)
        e1, e2 = p[faces[:, 1]] - p[faces[:, 0]], p[faces[:, 2]] - p[faces[:, 0]]
        self.face_area = 0.5 * np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])
        rows, cols = faces.ravel(), np.repeat(np.arange(F), 3)
        self.Q = sp.csr_matrix((np.full(3 * F, 1.0 / 3.0), (cols, rows)), shape=(F, n))
        self.T = sp.csr_matrix((np.repeat(self.face_area / 3.0, 3), (rows, cols)), shape=(n, F))
        self._lu = spla.splu((radius**2 * K + M).tocsc())
        self.shape = (F, F)

    def nodal(self, rho: np.ndarray) -> np.ndarray:
        """(n,) nodal P1 field ``rho~`` of face densities ``rho`` (F,)."""
        return self._lu.solve(self.T @ np.asarray(rho, dtype=np.float64))

    def __matmul__(self, rho: np.ndarray) -> np.ndarray:
        """(F,) filtered face densities ``F rho``."""
        return self.Q @ self.nodal(rho)

    def transpose(self, g: np.ndarray) -> np.ndarray:
        """(F,) adjoint ``F^T g``: the derivative of ``J(F rho)`` with respect to ``rho`` given ``g = dJ/d(F rho)``."""
        return self.T.T @ self._lu.solve(self.Q.T @ np.asarray(g, dtype=np.float64))

    def integral(self, nodal: np.ndarray) -> float:
        """``int rho~`` of a nodal P1 field, with the consistent mass."""
        return float(np.sum(self.mass_matrix @ nodal))
