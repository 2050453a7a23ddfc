"""The photoactive density: Neo-Hookean stretching and bending about a spontaneous curvature set by the light.

Per face, with ``n`` the face's current unit normal (the geometry layer's
``n_q = 9`` quantities ``g = (da, b, n)``), the light's propagation direction
``m`` and the intensity ``I``::

    b*(n) = b_bar - I (m . n) K0          (covariant, (3,) per face)
    W     = k_s W_s(da) + k_b W_b(b - b*(n))

``W_s``, ``W_b`` are the core's (spec eqs. 2.5, 2.6, ``materials``), ``b_bar``
is passed as the kernel's ``bstar`` and ``K0`` (F, 3), the unit spontaneous
curvature, as its ``face_data``.  With ``B = b - b*(n)``, ``w = dW_b/dB`` (3)
and ``Q = d2W_b/dB2`` (3 x 3), the derivatives with respect to g are

    dW/db = k_b w,            dW/dn = k_b I (K0 . w) m
    d2W/db2 = k_b Q,          d2W/db dn = k_b I (Q K0) m^T,    d2W/dn2 = k_b I^2 (K0 . Q K0) m m^T

(stretching and bending do not couple); the geometry layer supplies dn/dx and
the contraction of d2n/dx2, and the shared assembler scatters.  The model
(``ddg_shell.active.PhotoactiveShell``) explains the law and its sign.
"""

from __future__ import annotations

import numba

from ..materials import bending_density, stretching_density
from .assemble import face_loop_by_mode
from .densities import Density

#: parameter vector of the density: the material's (mu, lam), the intensity and the light direction m
PARAMETERS = ("mu", "lam", "intensity", "m_x", "m_y", "m_z")


@numba.njit(cache=True, inline="always")
def photoactive_density(f, g, ref_metric, ainv, bstar, k_stretch, k_bend, face_data, params, mode, dW, d2W):
    """The module docstring's W at face f; ``bstar`` is ``b_bar``, ``face_data`` is ``K0`` (F, 3), ``params`` PARAMETERS."""
    mu, lam, I = params[0], params[1], params[2]
    m0, m1, m2 = params[3], params[4], params[5]
    p, q, r = ainv[f, 0], ainv[f, 1], ainv[f, 2]
    ks, kb = k_stretch[f], k_bend[f]
    K0, K1, K2 = face_data[f, 0], face_data[f, 1], face_data[f, 2]
    c = I * (m0 * g[6] + m1 * g[7] + m2 * g[8])  # b* = b_bar - c K0
    Ws = stretching_density(g[0], g[1], g[2], ref_metric[f, 0], ref_metric[f, 1], ref_metric[f, 2], p, q, r,
                            mu, lam, mode, dW[0:3], d2W[0:3, 0:3])
    Wb = bending_density(g[3] - bstar[f, 0] + c * K0, g[4] - bstar[f, 1] + c * K1, g[5] - bstar[f, 2] + c * K2,
                         p, q, r, mu, lam, mode, dW[3:6], d2W[3:6, 3:6])
    if mode >= 2:  # before dW is weighted: Q K0 and K0 . Q K0
        QK0 = d2W[3, 3] * K0 + d2W[3, 4] * K1 + d2W[3, 5] * K2
        QK1 = d2W[4, 3] * K0 + d2W[4, 4] * K1 + d2W[4, 5] * K2
        QK2 = d2W[5, 3] * K0 + d2W[5, 4] * K1 + d2W[5, 5] * K2
        KQK = kb * I * I * (K0 * QK0 + K1 * QK1 + K2 * QK2)
        m = (m0, m1, m2)
        QK = (kb * I * QK0, kb * I * QK1, kb * I * QK2)
        for k in range(3):
            for l in range(3):
                d2W[k, l] *= ks
                d2W[3 + k, 3 + l] *= kb
                d2W[k, 3 + l] = d2W[3 + k, l] = 0.0
                d2W[k, 6 + l] = d2W[6 + l, k] = 0.0
                d2W[3 + k, 6 + l] = d2W[6 + l, 3 + k] = QK[k] * m[l]
                d2W[6 + k, 6 + l] = KQK * m[k] * m[l]
    if mode >= 1:
        s = kb * I * (K0 * dW[3] + K1 * dW[4] + K2 * dW[5])
        for k in range(3):
            dW[k] *= ks
            dW[3 + k] *= kb
        dW[6], dW[7], dW[8] = s * m0, s * m1, s * m2
    return ks * Ws, kb * Wb


@numba.njit(cache=True)
def _photoactive_kernel(x, faces, opposite, adjacent, ref_edges, ref_metric, ainv, bstar, k_stretch, k_bend,
                        face_data, params, mode, grad_out, hess_data, block_pos, row_stride, face_energy, b_out,
                        face_grad):
    """``assemble.face_loop_by_mode`` of the photoactive density (arguments ``assemble.KERNEL_ARGUMENTS``)."""
    return face_loop_by_mode(photoactive_density, 9, x, faces, opposite, adjacent, ref_edges, ref_metric, ainv, bstar,
                             k_stretch, k_bend, face_data, params, mode, grad_out, hess_data, block_pos, row_stride,
                             face_energy, b_out, face_grad)


_PHOTOACTIVE = Density("photoactive", _photoactive_kernel, 9, PARAMETERS)


def photoactive(intensity: float = 0.0, direction=(0.0, 0.0, -1.0)) -> Density:
    """The photoactive density at intensity ``intensity`` (1/length) and light direction ``direction`` (unit 3-vector).

    Its face data is ``K0`` (F, 3) and its ``bstar`` the reference ``b_bar``
    (``ShellEnergy.evaluate_density``).
    """
    m = [float(v) for v in direction]
    return _PHOTOACTIVE.with_parameters(intensity=intensity, m_x=m[0], m_y=m[1], m_z=m[2])
