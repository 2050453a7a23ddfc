"""Material parameters and the shell's energy densities with their derivatives.

Densities (spec eqs. 2.5, 2.6), with ``mu = E / (2 (1 + nu))`` and
``lam = E nu / (1 - nu^2)``::

    W_s(a) = mu/2 (tr(A^-1 a) - 2 - ln det a + ln det A) + lam/2 (J - 1)^2,   J = sqrt(det a / det A)
    W_b(B) = lam/2 (tr(A^-1 B))^2 + mu tr(A^-1 B A^-1 B),                     B = b - b*

``W_s`` is evaluated from the metric change ``da = a - A`` (built from edge
displacements) so that small strains keep their digits.

Symmetric 2x2 tensors are passed in the 3-entry parameterization
``(m11, m12, m22)``; derivatives are with respect to those three entries
(so the off-diagonal derivative already counts both m12 and m21).
The reference metric inverse ``A^-1`` is passed the same way as ``(p, q, r)``.

Units: ``E`` is a stress (e.g. MPa = N/mm^2), thickness a length (mm); the
densities are energies per unit reference area per unit thickness (``W_s``)
or per unit thickness cubed (``W_b``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from .errors import MaterialError


def finite_number(value, what: str, error: type[Exception] = ValueError) -> float:
    """``value`` as a finite float; ``error`` naming ``what`` otherwise (a material constant, a load's scale)."""
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise error(f"{what} must be a real number; got {value!r}") from None
    if not np.isfinite(number):
        raise error(f"{what} must be finite; got {number}")
    return number


@dataclass(frozen=True)
class Material:
    """Isotropic shell material.

    Parameters
    ----------
    E : float
        Young's modulus (> 0), e.g. in MPa.
    nu : float
        Poisson's ratio, in (-1, 0.5).
    thickness : float
        Shell thickness t (> 0), same length unit as the mesh.
    """

    E: float
    nu: float
    thickness: float

    def __post_init__(self):
        for name in ("E", "nu", "thickness"):
            number = finite_number(getattr(self, name), name, MaterialError)
            object.__setattr__(self, name, number)  # frozen dataclass: store the checked float
        if self.E <= 0:
            raise MaterialError(f"Young's modulus E must be positive; got {self.E}")
        if not -1.0 < self.nu < 0.5:
            raise MaterialError(f"Poisson's ratio nu must lie in (-1, 0.5); got {self.nu}")
        if self.thickness <= 0:
            raise MaterialError(f"thickness must be positive; got {self.thickness}")

    @property
    def mu(self) -> float:
        """Shear modulus E / (2 (1 + nu))."""
        return self.E / (2.0 * (1.0 + self.nu))

    @property
    def lam(self) -> float:
        """Plane-stress Lame-like constant E nu / (1 - nu^2)."""
        return self.E * self.nu / (1.0 - self.nu**2)

    @property
    def bending_stiffness(self) -> float:
        """Plate bending stiffness D = E t^3 / (12 (1 - nu^2))."""
        return self.E * self.thickness**3 / (12.0 * (1.0 - self.nu**2))


@numba.njit(cache=True, inline="always")
def x_minus_log1p(s):
    """``s - ln(1 + s)`` without cancellation for small |s| (series below 1e-2)."""
    if abs(s) < 1e-2:
        # s^2/2 - s^3/3 + ... ; the s^10 term is below 1e-20 relative
        total = 0.0
        power = s * s
        for k in range(2, 10):
            total += power / k if k % 2 == 0 else -power / k
            power *= s
        return total
    return s - np.log1p(s)


@numba.njit(cache=True, inline="always")
def stretching_density(d11, d12, d22, A11, A12, A22, p, q, r, mu, lam, mode, grad, hess):
    """W_s at metric ``a = A + da`` given the metric change ``da`` (3 entries); fills ``grad``, ``hess``.

    Written in ``G = A^-1 da`` so that nothing cancels at small strain:
    ``tr g - 2 - ln det g = tr G - ln(1 + s) = (s - ln(1 + s)) - det G`` with
    ``s = tr G + det G`` and ``J - 1 = s / (1 + J)``; the gradient uses
    ``A^-1 - a^-1 = A^-1 da a^-1``.  (The plain formula loses all digits of a
    1e-7 strain energy: the pinched cylinder and the clamped plate live there.)
    Derivatives are with respect to the 3 entries of ``a``.  Returns +inf when
    det a <= 0.
    """
    a11, a12, a22 = A11 + d11, A12 + d12, A22 + d22
    D = a11 * a22 - a12 * a12
    if not D > 0.0:
        return np.inf
    trace_G = p * d11 + 2.0 * q * d12 + r * d22
    det_G = (d11 * d22 - d12 * d12) * (p * r - q * q)
    s = trace_G + det_G
    J = np.sqrt(1.0 + s)
    J_minus_1 = s / (1.0 + J)
    W = 0.5 * mu * (x_minus_log1p(s) - det_G) + 0.5 * lam * J_minus_1 * J_minus_1
    if mode >= 1:
        dD0, dD1, dD2 = a22, -2.0 * a12, a11
        # M = A^-1 da a^-1 = A^-1 - a^-1
        t11, t12 = p * d11 + q * d12, p * d12 + q * d22
        t21, t22 = q * d11 + r * d12, q * d12 + r * d22
        i11, i12, i22 = a22 / D, -a12 / D, a11 / D
        M11 = t11 * i11 + t12 * i12
        M12 = t11 * i12 + t12 * i22
        M21 = t21 * i11 + t22 * i12
        M22 = t21 * i12 + t22 * i22
        cJ = lam * J_minus_1 * J / (2.0 * D)
        grad[0] = 0.5 * mu * M11 + cJ * dD0
        grad[1] = 0.5 * mu * (M12 + M21) + cJ * dD1
        grad[2] = 0.5 * mu * M22 + cJ * dD2
        if mode >= 2:
            dD = (dD0, dD1, dD2)
            # Second derivatives of D: d2D/da11 da22 = 1, d2D/da12^2 = -2.
            c_dd = -0.5 * mu / D + cJ  # multiplies D_kl
            c_dd_outer = 0.5 * mu / (D * D) + lam * J * J / (4.0 * D * D) - lam * J_minus_1 * J / (4.0 * D * D)
            for k in range(3):
                for m in range(3):
                    hess[k, m] = c_dd_outer * dD[k] * dD[m]
            hess[0, 2] += c_dd
            hess[2, 0] += c_dd
            hess[1, 1] += -2.0 * c_dd
    return W


@numba.njit(cache=True, inline="always")
def bending_density(B11, B12, B22, p, q, r, mu, lam, mode, grad, hess):
    """W_b at relative curvature ``B = b - b*`` (3 entries); fills ``grad`` (3,) and ``hess`` (3, 3) by mode.

    ``hess`` is constant (W_b is quadratic); it is filled when mode >= 2.
    """
    tau0, tau1, tau2 = p, 2.0 * q, r
    # Q_kl = tr(A^-1 E_k A^-1 E_l) for the basis E_11, E_12 (both off-diagonals), E_22.
    Q00, Q01, Q02 = p * p, 2.0 * p * q, q * q
    Q11, Q12, Q22 = 2.0 * (q * q + p * r), 2.0 * q * r, r * r
    trace = tau0 * B11 + tau1 * B12 + tau2 * B22
    QB0 = Q00 * B11 + Q01 * B12 + Q02 * B22
    QB1 = Q01 * B11 + Q11 * B12 + Q12 * B22
    QB2 = Q02 * B11 + Q12 * B12 + Q22 * B22
    W = 0.5 * lam * trace * trace + mu * (B11 * QB0 + B12 * QB1 + B22 * QB2)
    if mode >= 1:
        grad[0] = lam * trace * tau0 + 2.0 * mu * QB0
        grad[1] = lam * trace * tau1 + 2.0 * mu * QB1
        grad[2] = lam * trace * tau2 + 2.0 * mu * QB2
        if mode >= 2:
            hess[0, 0] = lam * tau0 * tau0 + 2.0 * mu * Q00
            hess[0, 1] = lam * tau0 * tau1 + 2.0 * mu * Q01
            hess[0, 2] = lam * tau0 * tau2 + 2.0 * mu * Q02
            hess[1, 1] = lam * tau1 * tau1 + 2.0 * mu * Q11
            hess[1, 2] = lam * tau1 * tau2 + 2.0 * mu * Q12
            hess[2, 2] = lam * tau2 * tau2 + 2.0 * mu * Q22
            hess[1, 0] = hess[0, 1]
            hess[2, 0] = hess[0, 2]
            hess[2, 1] = hess[1, 2]
    return W
