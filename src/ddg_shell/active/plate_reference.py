"""Independent reference for the bowl -> cylinder bifurcation of a lit disc (free plate or shallow cap).

The problem: a free disc of radius ``R`` and thickness ``t`` (shallow
spherical cap of curvature ``k0`` when ``cap_curvature = k0``, flat when 0)
with a uniform isotropic natural curvature ``kappa`` added to its reference
curvature (the lit film under normal light, ``kappa = I``, with the
``m . n`` feedback left out: it is second order in the slopes).  Energy:
Foppl-von Karman, in-plane strain ``e = sym grad u + (grad w grad w -
grad w0 grad w0) / 2`` (``w0 = k0 r^2 / 2``), curvature change ``grad grad w
- kappa Id``, plane-stress stiffnesses ``C = E t / (1 - nu^2)`` and ``D = E
t^3 / (12 (1 - nu^2))`` -- the small-strain, shallow limit of the thesis's
eqs. 2.4-2.6.

``uniform_curvature_critical``: the classical closed form of the uniform-
curvature (two-parameter) Ritz model (Mansfield's heated plate; Freund's
film-on-substrate analysis).  With ``w = (a x^2 + b y^2) / 2`` the stretching
energy of a free disc is ``pi E t (ab - k0^2)^2 R^6 / 384`` (independent of
nu) and the bowl ``a = b`` loses stability to the cylinder mode ``a = -b`` at
``a^2 = k0^2 + 16 t^2 / ((1 + nu) R^4)``, i.e.::

    kappa_cr = 2 a / (1 + nu) - k0;   flat: kappa_cr R^2 / t = 8 / (1 + nu)^(3/2).

``critical_curvature``: the same energy discretized by polynomials (``w`` of
total degree 2..N, ``u, v`` of degree 1..2N-1: the rigid motions are left
out), exact gradient and Hessian, Newton along the bowl branch and the zero of
the Hessian's lowest eigenvalue by the secant method.  Degree 2 is the closed
form; raising the degree converges to the exact free-plate bifurcation.  This
is a discretization independent of the discrete shell (no mesh, no mid-edge
normals), used to check ``IntensitySweep``'s critical intensities.

Units: any consistent length unit (film radii in chapter 3, ``R = 1``); ``E``
drops out of the critical curvature.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import solve_triangular


def uniform_curvature_critical(nu: float, thickness: float, radius: float = 1.0,
                               cap_curvature: float = 0.0) -> float:
    """Critical natural curvature (1/length) of the uniform-curvature Ritz model (module docstring)."""
    a = np.sqrt(cap_curvature**2 + 16.0 * thickness**2 / ((1.0 + nu) * radius**4))
    return float(2.0 * a / (1.0 + nu) - cap_curvature)


def _monomials(degree: int, lowest: int) -> list:
    return [(i, d - i) for d in range(lowest, degree + 1) for i in range(d + 1)]


class PolynomialPlate:
    """FvK energy of the free disc/cap on a polynomial basis (module docstring).

    Parameters: ``nu``, ``thickness``, ``degree`` N of ``w``, ``cap_curvature``
    k0, ``radius`` R; ``E = 1``.  Unknowns ``p = (c_w, c_u, c_v)``: coefficients
    on each field's monomials, orthonormalized in the quadrature norm of their
    derivatives (so that Newton stays well conditioned up to degree ~12).
    """

    def __init__(self, nu: float, thickness: float, degree: int = 6, cap_curvature: float = 0.0,
                 radius: float = 1.0):
        self.nu, self.t, self.k0, self.R = float(nu), float(thickness), float(cap_curvature), float(radius)
        nr, nt = degree + 12, 4 * degree + 16  # Gauss in r, uniform in the angle: exact for these degrees
        g, gw = np.polynomial.legendre.leggauss(nr)
        r = 0.5 * self.R * (g + 1.0)
        th = 2.0 * np.pi * np.arange(nt) / nt
        x = (r[:, None] * np.cos(th)).ravel()
        y = (r[:, None] * np.sin(th)).ravel()
        self.wq = np.repeat(0.5 * self.R * gw * r, nt) * (2.0 * np.pi / nt)
        bw = _monomials(degree, 2)
        bu = _monomials(2 * degree - 1, 1)
        bv = [m for m in bu if m != (1, 0)]  # drops the in-plane rotation (with u's (0, 1) term)

        def derivative(basis, dx, dy):
            cols = []
            for i, j in basis:
                c = float(np.prod(np.arange(i, i - dx, -1)) * np.prod(np.arange(j, j - dy, -1)))
                cols.append(c * x ** max(i - dx, 0) * y ** max(j - dy, 0) if c else np.zeros_like(x))
            return np.array(cols).T  # (Q, n_basis)

        def orthonormal(*mats):
            # monomials of high degree are nearly dependent: change each field's basis so that the
            # quadrature norm of its derivatives is the identity (QR, stable); the energy is unchanged
            stacked = np.vstack([m * np.sqrt(self.wq)[:, None] for m in mats])
            R = np.linalg.qr(stacked, mode="r")
            T = solve_triangular(R, np.eye(R.shape[0]))
            return [m @ T for m in mats]

        w_mats = orthonormal(*(derivative(bw, dx, dy) for dx, dy in ((1, 0), (0, 1), (2, 0), (0, 2), (1, 1))))
        u_mats = orthonormal(derivative(bu, 1, 0), derivative(bu, 0, 1))
        v_mats = orthonormal(derivative(bv, 1, 0), derivative(bv, 0, 1))
        nw, nu_, nv = len(bw), len(bu), len(bv)
        self.n = nw + nu_ + nv
        pad = lambda M, at: np.hstack([np.zeros((len(x), at)), M, np.zeros((len(x), self.n - at - M.shape[1]))])
        self.Wx, self.Wy, self.Kxx, self.Kyy, self.Kxy = (pad(m, 0) for m in w_mats)
        self.Ux, self.Uy = (pad(m, nw) for m in u_mats)
        self.Vx, self.Vy = (pad(m, nw + nu_) for m in v_mats)
        self.w0x, self.w0y = self.k0 * x, self.k0 * y

    def evaluate(self, p: np.ndarray, kappa: float):
        """(energy, gradient (n,), Hessian (n, n)) at coefficients p and natural curvature kappa."""
        nu, t = self.nu, self.t
        C, D = t / (1.0 - nu**2), t**3 / (12.0 * (1.0 - nu**2))
        wx, wy = self.w0x + self.Wx @ p, self.w0y + self.Wy @ p
        e = (self.Ux @ p + 0.5 * (wx**2 - self.w0x**2), self.Vy @ p + 0.5 * (wy**2 - self.w0y**2),
             0.5 * (self.Uy @ p + self.Vx @ p + wx * wy - self.w0x * self.w0y))
        k = (self.Kxx @ p - kappa, self.Kyy @ p - kappa, self.Kxy @ p)
        Je = (wx[:, None] * self.Wx + self.Ux, wy[:, None] * self.Wy + self.Vy,
              0.5 * (wy[:, None] * self.Wx + wx[:, None] * self.Wy + self.Uy + self.Vx))
        Jk = (self.Kxx, self.Kyy, self.Kxy)
        energy, grad, hess = 0.0, np.zeros(self.n), np.zeros((self.n, self.n))
        for stiff, s, J in ((C, e, Je), (D, k, Jk)):
            # density stiff/2 [s1^2 + s2^2 + 2 nu s1 s2 + 2 (1 - nu) s12^2]
            f = stiff * np.array([s[0] + nu * s[1], s[1] + nu * s[0], 2.0 * (1.0 - nu) * s[2]]) * self.wq
            energy += 0.5 * float(f[0] @ s[0] + f[1] @ s[1] + f[2] @ s[2])
            grad += f[0] @ J[0] + f[1] @ J[1] + f[2] @ J[2]
            Jw = [Ji * np.sqrt(self.wq)[:, None] for Ji in J]
            hess += stiff * (Jw[0].T @ Jw[0] + Jw[1].T @ Jw[1] + nu * (Jw[0].T @ Jw[1] + Jw[1].T @ Jw[0])
                             + 2.0 * (1.0 - nu) * Jw[2].T @ Jw[2])
            if stiff is C:  # geometric stiffness of the membrane forces
                hess += (self.Wx.T * f[0]) @ self.Wx + (self.Wy.T * f[1]) @ self.Wy \
                    + 0.5 * ((self.Wx.T * f[2]) @ self.Wy + (self.Wy.T * f[2]) @ self.Wx)
        return energy, grad, hess

    def solve(self, kappa: float, p0=None, tol: float = 1e-10, max_iter: int = 50):
        """Newton from p0 (default 0): returns (p, lowest Hessian eigenvalue)."""
        p = np.zeros(self.n) if p0 is None else np.array(p0, dtype=np.float64)
        for _ in range(max_iter):
            _, g, H = self.evaluate(p, kappa)
            dp = np.linalg.solve(H, -g)
            p += dp
            if np.linalg.norm(dp) <= tol * max(np.linalg.norm(p), 1e-300):
                break
        else:
            raise RuntimeError(f"Newton did not converge at kappa = {kappa}")
        return p, float(np.linalg.eigvalsh(self.evaluate(p, kappa)[2])[0])


@dataclass(frozen=True)
class CriticalCurvature:
    """Critical natural curvature ``kappa`` (1/length) and the model that gave it."""

    kappa: float
    degree: int
    uniform_curvature: float  # the closed form, for comparison


def critical_curvature(nu: float, thickness: float, degree: int = 6, cap_curvature: float = 0.0,
                       radius: float = 1.0, rtol: float = 1e-4) -> CriticalCurvature:
    """Bowl -> cylinder bifurcation of ``PolynomialPlate``: zero of the lowest Hessian eigenvalue (1/length).

    Newton along the bowl branch in steps of about a tenth of the
    closed-form estimate until the lowest eigenvalue turns negative, then secant/regula
    falsi on the eigenvalue (continued from the nearest stable state) to a
    relative width ``rtol`` (or until Newton stalls on the singular Hessian
    of the bifurcation itself).
    """
    plate = PolynomialPlate(nu, thickness, degree, cap_curvature, radius)
    estimate = uniform_curvature_critical(nu, thickness, radius, cap_curvature)
    step = 0.097 * estimate  # not a divisor of the estimate: never lands on the closed form's singular point
    lo, p_lo, l_lo = 0.0, None, None
    while True:
        p, lam = plate.solve(lo + step, p_lo)
        if lam < 0.0:
            hi, l_hi = lo + step, lam
            break
        lo, p_lo, l_lo = lo + step, p, lam
        if lo > 20.0 * estimate:
            raise RuntimeError("no bifurcation found below 20x the uniform-curvature estimate")
    while hi - lo > rtol * hi:
        k = hi - (hi - lo) * l_hi / (l_hi - l_lo) if l_lo is not None else 0.5 * (lo + hi)
        k = min(max(k, lo + 0.05 * (hi - lo)), hi - 0.05 * (hi - lo))  # keep strictly inside the bracket
        try:
            p, lam = plate.solve(k, p_lo)
        except RuntimeError:  # Newton slows down only at a singular Hessian: k is the bifurcation itself
            return CriticalCurvature(float(k), degree, estimate)
        if lam < 0.0:
            hi, l_hi = k, lam
        else:
            lo, p_lo, l_lo = k, p, lam
    kappa = lo + (hi - lo) * l_lo / (l_lo - l_hi) if l_lo is not None else 0.5 * (lo + hi)
    return CriticalCurvature(float(kappa), degree, estimate)
