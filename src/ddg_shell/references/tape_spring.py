"""Analytical tape-spring moments: Calladine's fold moments and Wuest's uniform-bending curve.

Units are the caller's (the thesis: mm, N, N/mm^2, so moments are N mm);
angles are radians.  A tape spring has a circular-arc cross-section of radius
``R`` subtending ``alpha``, thickness ``t``, Young's modulus ``E`` and
Poisson's ratio ``nu``; ``D = E t^3 / (12 (1 - nu^2))``.

Calladine (inextensional, perfectly flat fold)
----------------------------------------------
``M* = (1 + nu) D alpha`` (opposite sense) and ``(1 - nu) D alpha`` (equal
sense): Seffen's combined form ``D R alpha (kappa_l + nu kappa_t)`` with
``kappa_l = 1/R`` and ``kappa_t = +-1/R`` (spec ch. 4).

Wuest (uniform longitudinal curvature, spec appendix C.1)
---------------------------------------------------------
Under a uniform longitudinal curvature ``kappa_l`` the cross-section
deflection ``u(s)`` (measured from the flat, stretch-free line; arc length
``s in [-b, b]``, ``b = alpha R / 2``) obeys the beam-on-elastic-foundation
equation

    u'''' + K u = 0,    K = 12 (1 - nu^2) kappa_l^2 / t^2,

symmetric at the centre (``u'(0) = u'''(0) = 0``) with free edges (zero
transverse moment and shear): ``u''(b) = -(1/R + nu kappa_l)``, ``u'''(b) = 0``.
The end moment (spec eq. C.6) is

    M = D alpha (kappa_l R + nu) + 2 D nu u'(b) + 2 E t kappa_l int_0^b u^2 ds.

With ``K = 4 lam^4`` the even solutions are spanned by
``cosh(lam s) cos(lam s)`` and ``sinh(lam s) sin(lam s)``; they are evaluated
scaled by ``exp(-lam b)`` so that wide, stiff sections (``lam b`` of tens)
do not overflow, and ``int u^2`` uses Gauss-Legendre panels graded into the
edge boundary layer (width ``~1/lam``).  ``kappa_l > 0`` is opposite-sense
bending (it flattens the section).  ``wuest_moment_bvp`` solves the same
problem with SciPy's collocation solver ``solve_bvp``, as an independent check.

Maxwell construction
--------------------
The curve ``M(kappa_l)`` rises to a sharp peak (at ``kappa_l ~ 0.01/R``),
falls to a trough and rises again.  The propagation moment ``M*`` is the
level whose crossings ``k1 < k2 < k3`` satisfy ``int_k1^k3 (M - M*) dkappa = 0``
(equal areas above and below the line): the moment at which a fold of
curvature ``k3`` grows into a straight part of curvature ``k1`` at no net
energy cost.  The pre-peak lobe is narrow, so the sweep is uniform in
``sqrt(kappa)`` (dense near zero); a uniform sweep needs ~10^4 samples for
three digits and under-estimates ``M*`` when coarser.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.integrate import cumulative_trapezoid, solve_bvp
from scipy.optimize import brentq

__all__ = [
    "TapeSection",
    "calladine_opposite",
    "calladine_equal",
    "wuest_deflection",
    "wuest_transverse_curvature",
    "wuest_moment",
    "wuest_moment_bvp",
    "wuest_curve",
    "maxwell_moment",
    "MaxwellResult",
]

_N_GAUSS = 32  # Gauss-Legendre nodes per panel for int u^2
_N_PANELS = 8  # panels across the edge boundary layer (plus one for the quiet interior)
_CHUNK = 512  # curvatures evaluated per vectorized batch
_LAYER = 8.0  # boundary-layer width in units of 1/lam (u decays like exp(-lam (b - s)))


@dataclass(frozen=True)
class TapeSection:
    """Cross-section and material of a tape spring.

    Parameters
    ----------
    R : arc radius (length).
    alpha : subtended angle (radians).
    t : thickness (length).
    E : Young's modulus (force / length^2).
    nu : Poisson's ratio.
    """

    R: float
    alpha: float
    t: float
    E: float
    nu: float

    @property
    def D(self) -> float:
        """Bending stiffness ``E t^3 / (12 (1 - nu^2))`` (force x length)."""
        return self.E * self.t**3 / (12.0 * (1.0 - self.nu**2))

    @property
    def half_width(self) -> float:
        """Half arc length ``b = alpha R / 2`` (length)."""
        return 0.5 * self.alpha * self.R


def calladine_opposite(sec: TapeSection) -> float:
    """Opposite-sense fold moment ``(1 + nu) D alpha`` (force x length)."""
    return (1.0 + sec.nu) * sec.D * sec.alpha


def calladine_equal(sec: TapeSection) -> float:
    """Equal-sense fold moment ``(1 - nu) D alpha`` (force x length)."""
    return (1.0 - sec.nu) * sec.D * sec.alpha


def _even_basis(lam, b: float, s) -> np.ndarray:
    """(4, 2, ...) derivatives 0..3 of ``exp(-lam b) (cosh(lam s) cos(lam s), sinh(lam s) sin(lam s))``.

    ``lam`` and ``s`` broadcast against each other.  With ``phi1, phi2`` the two
    functions: ``phi1'' = -2 lam^2 phi2`` and ``phi2'' = 2 lam^2 phi1``.
    """
    ep, em = np.exp(lam * (s - b)), np.exp(-lam * (s + b))
    ch, sh = 0.5 * (ep + em), 0.5 * (ep - em)  # exp(-lam b) cosh(lam s), exp(-lam b) sinh(lam s)
    c, sn = np.cos(lam * s), np.sin(lam * s)
    p1, p2 = ch * c, sh * sn
    d1, d2 = lam * (sh * c - ch * sn), lam * (ch * sn + sh * c)
    l2 = 2.0 * lam**2
    return np.array([[p1, p2], [d1, d2], [-l2 * p2, l2 * p1], [-l2 * d2, l2 * d1]])


def _quadrature(b: float, lam: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(n, m) Gauss-Legendre nodes and weights on [0, b] for each ``lam`` (n,), graded towards s = b."""
    layer = np.minimum(b, _LAYER / lam)[:, None]
    grading = 1.0 - np.linspace(0.0, 1.0, _N_PANELS + 1)[None, :]
    edges = np.concatenate([np.zeros((len(lam), 1)), b - layer * grading], axis=1)
    xg, wg = np.polynomial.legendre.leggauss(_N_GAUSS)
    lo, hi = edges[:, :-1, None], edges[:, 1:, None]
    nodes = 0.5 * (hi - lo) * xg + 0.5 * (hi + lo)
    weights = 0.5 * (hi - lo) * wg
    return nodes.reshape(len(lam), -1), weights.reshape(len(lam), -1)


def _deflection_coefficients(sec: TapeSection, kappa_l: np.ndarray):
    """``lam`` and the coefficients ``A, B`` of the scaled even basis, each (n,), for ``kappa_l != 0`` (n,)."""
    K = 12.0 * (1.0 - sec.nu**2) * kappa_l**2 / sec.t**2
    lam = (K / 4.0) ** 0.25
    phi = _even_basis(lam, sec.half_width, sec.half_width)  # (4, 2, n) at the free edge
    curvature_edge = -(1.0 / sec.R + sec.nu * kappa_l)  # u''(b); the shear condition is u'''(b) = 0
    det = phi[2, 0] * phi[3, 1] - phi[2, 1] * phi[3, 0]  # Cramer's rule on the 2x2 edge system
    return lam, curvature_edge * phi[3, 1] / det, -curvature_edge * phi[3, 0] / det


def wuest_deflection(sec: TapeSection, kappa_l: float, s) -> np.ndarray:
    """Cross-section deflection ``u(s)`` (length) from the flat line at curvature ``kappa_l`` (1/length)."""
    s = np.abs(np.asarray(s, dtype=np.float64))
    if kappa_l == 0.0:  # K = 0 limit: the unloaded arc, centred so that int u ds = 0
        return -(s**2 - sec.half_width**2 / 3.0) / (2.0 * sec.R)
    lam, A, B = _deflection_coefficients(sec, np.array([kappa_l], dtype=np.float64))
    phi = _even_basis(lam[0], sec.half_width, s)
    return A[0] * phi[0, 0] + B[0] * phi[0, 1]


def wuest_transverse_curvature(sec: TapeSection, kappa_l: float, s) -> np.ndarray:
    """Deformed transverse curvature ``u''(s)`` (1/length) at longitudinal curvature ``kappa_l``.

    Sign as ``u``: the rest value is ``-1/R`` and the free edges carry
    ``-(1/R + nu kappa_l)``; in a fold (``kappa_l = 1/R``) the interior is
    flat (``~0``) and the edge boundary layer is ``~1/lam`` wide.
    """
    s = np.abs(np.asarray(s, dtype=np.float64))
    if kappa_l == 0.0:
        return np.full_like(s, -1.0 / sec.R)
    lam, A, B = _deflection_coefficients(sec, np.array([kappa_l], dtype=np.float64))
    phi = _even_basis(lam[0], sec.half_width, s)
    return A[0] * phi[2, 0] + B[0] * phi[2, 1]


def wuest_moment(sec: TapeSection, kappa_l):
    """Wuest's end moment ``M(kappa_l)`` (force x length) from the closed-form BVP solution.

    ``kappa_l`` (1/length): scalar or array; positive is opposite sense;
    ``M(0) = 0``.  Returns a float for a scalar, else an array of the same shape.
    """
    kappas = np.asarray(kappa_l, dtype=np.float64)
    flat = kappas.ravel()
    out = np.zeros_like(flat)
    for start in range(0, len(flat), _CHUNK):  # bounded memory: (chunk, nodes) work arrays
        k = flat[start:start + _CHUNK]
        nonzero = k != 0.0
        out[start:start + _CHUNK][nonzero] = _moment_nonzero(sec, k[nonzero])
    return out.reshape(kappas.shape) if kappas.ndim else float(out[0])


def _moment_nonzero(sec: TapeSection, k: np.ndarray) -> np.ndarray:
    """Spec eq. C.6 for curvatures ``k`` (n,), all non-zero."""
    if not k.size:
        return k
    D, b = sec.D, sec.half_width
    lam, A, B = _deflection_coefficients(sec, k)
    nodes, weights = _quadrature(b, lam)
    phi = _even_basis(lam[:, None], b, nodes)  # (4, 2, n, m)
    u = A[:, None] * phi[0, 0] + B[:, None] * phi[0, 1]
    edge = _even_basis(lam, b, b)
    du_edge = A * edge[1, 0] + B * edge[1, 1]
    return (D * sec.alpha * (k * sec.R + sec.nu) + 2.0 * D * sec.nu * du_edge
            + 2.0 * sec.E * sec.t * k * np.einsum("nm,nm->n", weights, u**2))


def wuest_moment_bvp(sec: TapeSection, kappa_l: float, n_mesh: int = 400, tol: float = 1e-8) -> float:
    """``M(kappa_l)`` (force x length) from ``scipy.integrate.solve_bvp`` on [0, b]: slow, for checks."""
    K = 12.0 * (1.0 - sec.nu**2) * kappa_l**2 / sec.t**2
    b = sec.half_width
    curvature_edge = -(1.0 / sec.R + sec.nu * kappa_l)

    def ode(s, y):  # y = (u, u', u'', u''')
        return np.vstack([y[1], y[2], y[3], -K * y[0]])

    def bc(ya, yb):
        return np.array([ya[1], ya[3], yb[2] - curvature_edge, yb[3]])

    s = b - b * (1.0 - np.linspace(0.0, 1.0, n_mesh)) ** 3  # nodes crowd at the free edge
    sol = solve_bvp(ode, bc, s, np.zeros((4, n_mesh)), tol=tol, max_nodes=200000)
    if not sol.success:
        raise RuntimeError(f"solve_bvp failed at kappa_l = {kappa_l}: {sol.message}")
    fine = b - b * (1.0 - np.linspace(0.0, 1.0, 40001)) ** 3
    u = sol.sol(fine)[0]
    D = sec.D
    return float(D * sec.alpha * (kappa_l * sec.R + sec.nu) + 2.0 * D * sec.nu * sol.sol(b)[1]
                 + 2.0 * sec.E * sec.t * kappa_l * np.trapezoid(u**2, fine))


def wuest_curve(sec: TapeSection, kappa_max: float | None = None, n: int = 8001) -> tuple[np.ndarray, np.ndarray]:
    """``(kappa_l, M)``, each (n,), swept ``0 .. kappa_max`` (default ``3/R``) uniformly in ``sqrt(kappa_l)``."""
    kappa_max = 3.0 / sec.R if kappa_max is None else kappa_max
    kappa = kappa_max * np.linspace(0.0, 1.0, n) ** 2
    return kappa, wuest_moment(sec, kappa)


@dataclass(frozen=True)
class MaxwellResult:
    """Equal-area construction on Wuest's ``M(kappa_l)``.

    Attributes
    ----------
    M_star : propagation moment (force x length).
    kappa : the three crossings (k1, k2, k3) of ``M = M_star`` (1/length).
    peak, trough : (kappa_l, M) of the local maximum and minimum.
    M_at_1_over_R : ``M(1/R)``, to compare with Calladine's ``(1 + nu) D alpha``.
    """

    M_star: float
    kappa: tuple
    peak: tuple
    trough: tuple
    M_at_1_over_R: float


def maxwell_moment(sec: TapeSection, kappa_max: float | None = None, n: int = 8001) -> MaxwellResult:
    """Maxwell (equal-area) propagation moment of Wuest's curve (a discrete search on the sweep).

    The curve is sampled by ``wuest_curve(sec, kappa_max, n)``; the crossings
    of a level are found by linear interpolation on the monotone stretches,
    the area ``W(k) = int_0^k M`` by the trapezoidal rule, and the level that
    balances the two lobes by Brent's method.  ``kappa_max`` must reach past
    the trough to where ``M`` climbs back above ``M*``.
    """
    kappa, M = wuest_curve(sec, kappa_max, n)
    dM = np.diff(M)
    i_peak = int(np.argmax(dM < 0))  # first local maximum
    if dM[i_peak] >= 0:
        raise ValueError("Wuest's curve has no peak in the sampled range; raise kappa_max or n")
    i_trough = i_peak + int(np.argmax(dM[i_peak:] > 0))  # the following local minimum
    if dM[i_trough] <= 0:
        raise ValueError("Wuest's curve has no trough in the sampled range; raise kappa_max")
    i_end = len(M) - 1
    W = cumulative_trapezoid(M, kappa, initial=0.0)

    def crossing(lo: int, hi: int, level: float) -> tuple[float, float]:
        """(kappa, W) where M = level on the monotone stretch [lo, hi]."""
        seg_k, seg_M = kappa[lo:hi + 1], M[lo:hi + 1]
        order = np.argsort(seg_M)
        k = float(np.interp(level, seg_M[order], seg_k[order]))
        return k, float(np.interp(k, seg_k, W[lo:hi + 1]))

    def imbalance(level: float) -> float:
        k1, w1 = crossing(0, i_peak, level)
        k3, w3 = crossing(i_trough, i_end, level)
        return (w3 - w1) - level * (k3 - k1)

    top = min(M[i_peak], M[i_end])
    eps = 1e-12 * M[i_peak]
    if imbalance(top - eps) > 0:
        raise ValueError("the sweep ends before the lobes balance; raise kappa_max")
    M_star = brentq(imbalance, M[i_trough] + eps, top - eps, xtol=1e-12 * M[i_peak])
    crossings = (crossing(0, i_peak, M_star)[0], crossing(i_peak, i_trough, M_star)[0],
                 crossing(i_trough, i_end, M_star)[0])
    return MaxwellResult(float(M_star), crossings, (float(kappa[i_peak]), float(M[i_peak])),
                         (float(kappa[i_trough]), float(M[i_trough])), float(wuest_moment(sec, 1.0 / sec.R)))
