"""Per-face geometric derivatives the photoactive coupling needs, vectorized over faces (numpy).

* ``normal_projection``: ``c = m . n`` of each face's current unit normal
  ``n = (e1 x e2) / |e1 x e2|`` with a fixed direction ``m``, and its exact
  gradient (F, 9) and Hessian (F, 9, 9) with respect to the face's three
  vertices (slot order a, b, c; DOFs ``3 slot + coordinate``).
* ``curvature_jacobian``: the Jacobian (F, 3, 18) of the discrete second
  fundamental form ``b = (b11, b12, b22)`` of ``ShellEnergy`` with respect to
  the six vertices of each face's bending stencil (its own three, then the
  three opposite vertices; an absent opposite vertex has a zero block).

The second fundamental form is the core's: ``b = 2 [[s0 + s1, s0], [s0, s0 + s2]]``
with ``s_i = (q_i - q_j) . m_i`` and ``m_i`` the unit bisector of the face's
and the neighbour's unit normals (``s_i = 0`` on a boundary edge); see
``ddg_shell.shell_kernel``.  The core kernel does not expose the Jacobian of
``b``, which the coupling's Hessian needs (the cross term between ``b`` and the
light-dependent ``b*``), so it is rebuilt here from the same construction and
tested against finite differences of ``ShellEnergy.second_fundamental_form``.

Unit-normal derivatives: for ``N = (b - a) x (c - a)`` the Jacobian block of
vertex v is ``[dv_v]_x`` with ``dv = (c - b, a - c, b - a)``, and for
``y . n`` with ``n = N / |N|``::

    grad(y . n) = J^T y_hat,             y_hat = (y - (y . n) n) / |N|
    hess(m . n) = -(g_l g_c^T + g_c g_l^T) / |N| - c (J^T J - g_l g_l^T) / |N|^2 + y_hat . d2N

with ``g_l = J^T n`` (gradient of |N|), ``g_c = grad(m . n)`` and
``y_hat . d2N`` the constant blocks ``sigma_vw (-[y_hat]_x)``,
``sigma = [[0, 1, -1], [-1, 0, 1], [1, -1, 0]]``.
"""

from __future__ import annotations

import numpy as np

from ..mesh.shell_mesh import ShellMesh

_SIGMA = np.array([[0.0, 1.0, -1.0], [-1.0, 0.0, 1.0], [1.0, -1.0, 0.0]])
#: d(b11, b12, b22) / d(s0, s1, s2)
_JBS = np.array([[2.0, 2.0, 0.0], [2.0, 0.0, 0.0], [2.0, 0.0, 2.0]])


def skew(v: np.ndarray) -> np.ndarray:
    """(..., 3, 3) cross-product matrices ``[v]_x`` (so ``[v]_x w = v x w``) of (..., 3) vectors."""
    out = np.zeros(v.shape[:-1] + (3, 3))
    out[..., 0, 1], out[..., 0, 2] = -v[..., 2], v[..., 1]
    out[..., 1, 0], out[..., 1, 2] = v[..., 2], -v[..., 0]
    out[..., 2, 0], out[..., 2, 1] = -v[..., 1], v[..., 0]
    return out


def sym2(m3: np.ndarray) -> np.ndarray:
    """(F, 2, 2) symmetric matrices from their (F, 3) entries ``(m11, m12, m22)``."""
    m3 = np.asarray(m3)
    return np.stack([m3[:, [0, 1]], m3[:, [1, 2]]], axis=1)


def mixed(ainv: np.ndarray, m3: np.ndarray) -> np.ndarray:
    """(F, 2, 2) mixed tensor ``A^-1 m`` of covariant components ``m3`` (F, 3); ``ainv`` is A^-1 as (F, 3)."""
    return sym2(ainv) @ sym2(m3)


def _triangle(a: np.ndarray, b: np.ndarray, c: np.ndarray):
    """Unit normals (F, 3), |N| (F,) and the normal Jacobians J (F, 3, 9) of triangles (a, b, c)."""
    N = np.cross(b - a, c - a)
    ell = np.linalg.norm(N, axis=1)
    if np.any(ell == 0):
        raise ValueError("degenerate (zero-area) triangle in the current configuration")
    dv = np.stack([c - b, a - c, b - a], axis=1)  # (F, 3 vertices, 3)
    J = skew(dv).transpose(0, 2, 1, 3).reshape(len(a), 3, 9)  # J[:, :, 3v:3v+3] = [dv_v]_x
    return N / ell[:, None], ell, J


def _normal_gradient(y: np.ndarray, n: np.ndarray, ell: np.ndarray, J: np.ndarray) -> np.ndarray:
    """(F, 9) gradient of ``y . n`` (y held fixed) for unit normals n of triangles with Jacobian J."""
    y_hat = (y - np.einsum("ij,ij->i", y, n)[:, None] * n) / ell[:, None]
    return np.einsum("fci,fc->fi", J, y_hat)


def normal_projection(x: np.ndarray, faces: np.ndarray, m: np.ndarray, order: int = 2):
    """``c = m . n`` per face with its gradient (F, 9) and Hessian (F, 9, 9) by ``order``.

    Parameters
    ----------
    x : (N, 3) current positions; faces : (F, 3) vertex indices; m : (3,) fixed direction.
    order : 0 (values only), 1 (+ gradient), 2 (+ Hessian); missing entries are None.
    """
    a, b, c = x[faces[:, 0]], x[faces[:, 1]], x[faces[:, 2]]
    n, ell, J = _triangle(a, b, c)
    m = np.asarray(m, dtype=np.float64)
    proj = n @ m
    if order == 0:
        return proj, None, None
    y = np.broadcast_to(m, n.shape)
    g_c = _normal_gradient(y, n, ell, J)
    if order == 1:
        return proj, g_c, None
    g_l = np.einsum("fci,fc->fi", J, n)
    JtJ = np.einsum("fci,fcj->fij", J, J)
    y_hat = (y - proj[:, None] * n) / ell[:, None]
    d2N = np.einsum("vw,fij->fviwj", _SIGMA, -skew(y_hat)).reshape(len(n), 9, 9)
    outer = np.einsum("fi,fj->fij", g_l, g_c)
    hess = (-(outer + outer.transpose(0, 2, 1)) / ell[:, None, None]
            - proj[:, None, None] * (JtJ - np.einsum("fi,fj->fij", g_l, g_l)) / (ell**2)[:, None, None] + d2N)
    return proj, g_c, hess


def stencils(mesh: ShellMesh) -> np.ndarray:
    """(F, 6) bending stencil ``(q0, q1, q2, p0, p1, p2)``; ``-1`` marks a boundary edge's absent vertex."""
    return np.column_stack([mesh.faces, mesh.opposite_vertex])


def curvature_jacobian(x: np.ndarray, mesh: ShellMesh):
    """Second fundamental form ``b`` (F, 3) and its Jacobian (F, 3, 18) over each face's stencil.

    Slots are ``(q0, q1, q2, p0, p1, p2)`` as in ``stencils``; DOF ``3 slot + coordinate``.
    """
    x = np.asarray(x, dtype=np.float64)
    F = mesh.n_faces
    st = stencils(mesh)
    has = st[:, 3:] >= 0
    q = x[np.where(st >= 0, st, st[:, :1])]  # (F, 6, 3); absent slots hold a dummy vertex
    n, ell, J = _triangle(q[:, 0], q[:, 1], q[:, 2])
    s = np.zeros((F, 3))
    ds = np.zeros((F, 3, 18))
    for i in range(3):  # the three edges of every face, vectorized over faces
        j, k = (i + 1) % 3, (i + 2) % 3
        on = has[:, i]
        if not on.any():
            continue
        p = q[on, 3 + i]
        qk, qj, qi = q[on, k], q[on, j], q[on, i]
        n_i, ell_i, J_i = _triangle(qk, qj, p)
        S = n[on] + n_i
        r = np.linalg.norm(S, axis=1)
        m_i = S / r[:, None]
        d = qi - qj
        s_i = np.einsum("ij,ij->i", d, m_i)
        w = (d - s_i[:, None] * m_i) / r[:, None]
        g = np.zeros((on.sum(), 18))
        g[:, 3 * i:3 * i + 3] += m_i
        g[:, 3 * j:3 * j + 3] -= m_i
        g[:, :9] += _normal_gradient(w, n[on], ell[on], J[on])
        g_nb = _normal_gradient(w, n_i, ell_i, J_i)  # slots (k, j, 3 + i)
        for slot, block in zip((k, j, 3 + i), range(3)):
            g[:, 3 * slot:3 * slot + 3] += g_nb[:, 3 * block:3 * block + 3]
        s[on, i] = s_i
        ds[on, i] = g
    b = s @ _JBS.T
    return b, np.einsum("ks,fst->fkt", _JBS, ds)
