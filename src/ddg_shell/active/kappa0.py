"""Unit spontaneous curvature ``kappa0`` (spec section 3.3 and eq. 3.8) in covariant face components.

``ShellEnergy`` measures curvature against ``b*`` in each face's covariant
basis ``E1 = X[b] - X[a]``, ``E2 = X[c] - X[a]`` (reference positions), with
``h* = A^-1 b*``.  A tangent tensor ``kappa0`` therefore enters as its
covariant components ``K_ab = E_a . kappa0 . E_b``, returned here as (F, 3)
arrays ``(K11, K12, K22)``:

* isotropic film, ``kappa0 = Id``: ``K = A``, the reference metric;
* nematic film, ``kappa0 = d d - 1/2 d_perp d_perp`` (eq. 3.8) with ``d`` the
  director in the face's reference tangent plane and ``d_perp = N x d``:
  ``K_ab = (E_a . d)(E_b . d) - 1/2 (E_a . d_perp)(E_b . d_perp)``.

The components are dimensionless multiples of the metric (length^2 in the
mesh's units); multiplied by a curvature (1/length) they give a ``b`` (length).
"""

from __future__ import annotations

import numpy as np

from ..mesh.shell_mesh import ShellMesh


def _reference_edges(mesh: ShellMesh):
    X, f = mesh.X, mesh.faces
    return X[f[:, 1]] - X[f[:, 0]], X[f[:, 2]] - X[f[:, 0]]


def isotropic(mesh: ShellMesh) -> np.ndarray:
    """(F, 3) covariant components of ``kappa0 = Id``: the reference metric ``(A11, A12, A22)``."""
    E1, E2 = _reference_edges(mesh)
    return np.column_stack([np.einsum("ij,ij->i", E1, E1), np.einsum("ij,ij->i", E1, E2),
                            np.einsum("ij,ij->i", E2, E2)])


def tangent_directors(mesh: ShellMesh, director) -> tuple[np.ndarray, np.ndarray]:
    """Unit director ``d`` projected onto each face's reference tangent plane, and ``d_perp = N x d``.

    ``director`` is (3,) (uniform) or (F, 3); returns two (F, 3) arrays.
    Raises ValueError where a director is (nearly) normal to its face.
    """
    N = mesh.face_normals()
    d = np.broadcast_to(np.asarray(director, dtype=np.float64), N.shape)
    d = d - np.einsum("ij,ij->i", d, N)[:, None] * N
    norm = np.linalg.norm(d, axis=1)
    if np.any(norm < 1e-9):
        bad = np.nonzero(norm < 1e-9)[0]
        raise ValueError(f"director is normal to (or zero on) faces {bad[:10].tolist()}")
    d = d / norm[:, None]
    return d, np.cross(N, d)


def nematic(mesh: ShellMesh, director) -> np.ndarray:
    """(F, 3) covariant components of ``kappa0 = d d - 1/2 d_perp d_perp`` (spec eq. 3.8).

    ``director`` : (3,) or (F, 3) director per face (projected onto the face's
    tangent plane and normalized; its sign does not matter).
    """
    d, d_perp = tangent_directors(mesh, director)
    E1, E2 = _reference_edges(mesh)
    d1, d2 = np.einsum("ij,ij->i", E1, d), np.einsum("ij,ij->i", E2, d)
    p1, p2 = np.einsum("ij,ij->i", E1, d_perp), np.einsum("ij,ij->i", E2, d_perp)
    return np.column_stack([d1 * d1 - 0.5 * p1 * p1, d1 * d2 - 0.5 * p1 * p2, d2 * d2 - 0.5 * p2 * p2])


def uniform_director(mesh: ShellMesh, angle: float) -> np.ndarray:
    """(F, 3) director ``(cos angle, sin angle, 0)`` on every face (angle in radians from x)."""
    return np.tile([np.cos(angle), np.sin(angle), 0.0], (mesh.n_faces, 1))


def azimuthal_director(mesh: ShellMesh, center=(0.0, 0.0)) -> np.ndarray:
    """(F, 3) +1 azimuthal defect: director tangent to circles about ``center`` (x-y plane), at face centroids."""
    c = mesh.X[mesh.faces].mean(axis=1)
    dx, dy = c[:, 0] - center[0], c[:, 1] - center[1]
    r = np.hypot(dx, dy)
    r = np.where(r > 0, r, 1.0)
    return np.column_stack([-dy / r, dx / r, np.zeros(len(c))])
