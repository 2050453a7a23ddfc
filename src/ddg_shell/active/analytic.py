"""Zero-stretch cylinder model of the post-buckled lit disc (spec eqs. 3.4-3.6).

A unit disc (lengths in film radii) under normal light is assumed to roll,
without stretching, into a cylinder of radius ``rho`` with axis along x::

    r(x, y) = (x, rho sin(y/rho), rho (1 - cos(y/rho)))
    h = diag(0, 1/rho),   h* = I cos(y/rho) Id,   h~ = h - h*

(the light meets the surface at ``m . n = -cos(y/rho)``).  Its energy is the
bending energy alone (eq. 3.5)::

    E(rho) = E t^3/12 int_disc [nu/(2(1-nu^2)) (tr h~)^2 + 1/(2(1+nu)) tr(h~^2)] dx dy

minimized over ``rho`` with ``h*`` following the cylinder, as in the thesis
(eq. 3.6 writes ``cos(psi/rho)`` for ``cos(y/rho)``, a typo).  Energies are in
units of ``E r^3`` when ``E = 1``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize_scalar


def _disc_quadrature(n: int = 400):
    """Nodes y and weights w with ``int_disc f(y) dx dy = sum w f(y)`` (chord length 2 sqrt(1 - y^2))."""
    t, w = np.polynomial.legendre.leggauss(n)
    phi = 0.5 * np.pi * t  # y = sin(phi), dy sqrt(1 - y^2) = cos^2(phi) dphi
    return np.sin(phi), 2.0 * np.cos(phi) ** 2 * w * 0.5 * np.pi


def cylinder_energy(curvature: float, intensity: float, nu: float, thickness: float, E: float = 1.0) -> float:
    """Bending energy (eq. 3.5) of the unit disc rolled to curvature ``1/rho``, spontaneous ``I cos(y/rho)``."""
    y, w = _disc_quadrature()
    k = float(curvature)
    c = intensity * np.cos(y * k)
    tr = k - 2.0 * c
    tr2 = c**2 + (k - c) ** 2
    density = nu / (2.0 * (1.0 - nu**2)) * tr**2 + 1.0 / (2.0 * (1.0 + nu)) * tr2
    return float(E * thickness**3 / 12.0 * (w @ density))


@dataclass(frozen=True)
class CylinderSolution:
    """Optimal zero-stretch cylinder: radius ``rho`` (length), its curvature and bending energy."""

    rho: float
    curvature: float
    energy: float
    intensity: float
    nu: float


def optimal_cylinder(intensity: float, nu: float, thickness: float, E: float = 1.0) -> CylinderSolution:
    """Minimize eq. 3.5 over the curvature ``1/rho`` (bounded search in (0, 4 (1 + nu) I])."""
    if not intensity > 0:
        raise ValueError("the cylinder model needs a positive intensity")
    res = minimize_scalar(lambda k: cylinder_energy(k, intensity, nu, thickness, E),
                          bounds=(1e-9, 4.0 * (1.0 + nu) * intensity), method="bounded",
                          options={"xatol": 1e-10 * intensity})
    return CylinderSolution(1.0 / res.x, float(res.x), float(res.fun), float(intensity), float(nu))


def cylinder_positions(X: np.ndarray, rho: float, axis_angle: float = 0.0) -> np.ndarray:
    """(N, 3) positions of reference points X (flat, z = 0) on the cylinder of radius rho.

    The axis makes ``axis_angle`` (radians) with x in the x-y plane; the
    generator through the origin stays at z = 0 and the sheet rises toward +z.
    """
    c, s = np.cos(axis_angle), np.sin(axis_angle)
    u = X[:, 0] * c + X[:, 1] * s  # along the axis
    v = -X[:, 0] * s + X[:, 1] * c  # across
    across = rho * np.sin(v / rho)
    return np.column_stack([u * c - across * s, u * s + across * c, rho * (1.0 - np.cos(v / rho))])
