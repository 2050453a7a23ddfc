"""Analytical tape-spring references (spec appendix C): Calladine, Wuest's BVP, Maxwell construction."""

import numpy as np
import pytest

from ddg_shell.references import tape_spring as ts

# Canales' geometry (spec 4.2) and Seffen & Pellegrino's (spec C.1); lengths mm, E in N/mm^2
CANALES = ts.TapeSection(R=10.0, alpha=np.radians(110.0), t=0.1, E=131000.0, nu=0.3)
SEFFEN = ts.TapeSection(R=14.0, alpha=1.92, t=0.1, E=131000.0, nu=0.3)


def test_calladine_moments():
    D = 131000.0 * 0.1**3 / (12 * (1 - 0.3**2))
    assert CANALES.D == pytest.approx(D, rel=1e-14)
    assert ts.calladine_opposite(CANALES) == pytest.approx(29.94, abs=0.01)  # spec Table 4.1 / C.1
    assert ts.calladine_equal(CANALES) == pytest.approx(0.7 * D * np.radians(110.0), rel=1e-14)


@pytest.mark.parametrize("kappa_R", [1e-3, 0.01, 0.1, 0.5, 1.0, 3.0])
def test_closed_form_matches_collocation_bvp(kappa_R):
    kappa = kappa_R / CANALES.R
    assert ts.wuest_moment(CANALES, kappa) == pytest.approx(ts.wuest_moment_bvp(CANALES, kappa), rel=1e-6)


def test_deflection_satisfies_ode_and_edge_conditions():
    """u'''' + K u = 0 inside; u''(b) = -(1/R + nu kappa), u'''(b) = 0 (central differences; u is analytic)."""
    kappa = 0.3 / CANALES.R
    b = CANALES.half_width
    K = 12 * (1 - CANALES.nu**2) * kappa**2 / CANALES.t**2
    h = 5e-3
    s = np.linspace(0.0, b, 401)
    u = [ts.wuest_deflection(CANALES, kappa, s + k * h) for k in (-2, -1, 0, 1, 2)]
    d4 = (u[0] - 4 * u[1] + 6 * u[2] - 4 * u[3] + u[4]) / h**4
    assert np.max(np.abs(d4 + K * u[2])) < 1e-4 * np.max(np.abs(K * u[2]))
    d2 = (u[3] - 2 * u[2] + u[1]) / h**2
    d3 = (u[4] - 2 * u[3] + 2 * u[1] - u[0]) / (2 * h**3)
    assert d2[-1] == pytest.approx(-(1 / CANALES.R + CANALES.nu * kappa), rel=1e-4)
    assert abs(d3[-1]) < 1e-4 * np.max(np.abs(d3))
    assert abs(d3[0]) < 1e-4 * np.max(np.abs(d3))  # symmetric centre (u is even by construction)


def test_transverse_curvature_in_a_fold():
    """kappa_l = 1/R: flat inside (u'' ~ 0), edge -(1 + nu)/R, matching the deflection's second difference."""
    k = 1.0 / CANALES.R
    b = CANALES.half_width
    assert abs(ts.wuest_transverse_curvature(CANALES, k, 0.0)) < 1e-4 / CANALES.R
    assert ts.wuest_transverse_curvature(CANALES, k, b) == pytest.approx(-(1 + CANALES.nu) / CANALES.R, rel=1e-10)
    s, h = np.linspace(0.5 * b, b, 7), 1e-3
    fd = (ts.wuest_deflection(CANALES, k, s + h) - 2 * ts.wuest_deflection(CANALES, k, s)
          + ts.wuest_deflection(CANALES, k, s - h)) / h**2
    assert np.allclose(ts.wuest_transverse_curvature(CANALES, k, s), fd, atol=1e-5)
    assert np.all(ts.wuest_transverse_curvature(CANALES, 0.0, s) == -1 / CANALES.R)


def test_small_curvature_limit_is_rigid_section_bending():
    """kappa -> 0: M = E I kappa with I = t int u0^2 of the shallow arc, 2 t b^5 / (45 R^2), plus D alpha R."""
    kappa = 1e-4 / CANALES.R
    b, R, t = CANALES.half_width, CANALES.R, CANALES.t
    EI = CANALES.E * t * 2 * b**5 / (45 * R**2) + CANALES.D * CANALES.alpha * R
    assert ts.wuest_moment(CANALES, kappa) == pytest.approx(EI * kappa, rel=1e-3)


def test_moment_at_one_over_R_is_calladine():
    """Spec C.1: M(1/R) = 30.0 N mm, within 0.2 % of (1 + nu) D alpha = 29.94 N mm."""
    M = ts.wuest_moment(CANALES, 1.0 / CANALES.R)
    assert M == pytest.approx(30.0, abs=0.05)
    assert M == pytest.approx(ts.calladine_opposite(CANALES), rel=2.5e-3)


def test_wuest_curve_is_non_monotonic():
    kappa, M = ts.wuest_curve(CANALES, n=2001)
    assert kappa[0] == 0 and M[0] == 0
    i_peak = np.argmax(M[kappa < 0.05 / CANALES.R])
    assert 0.005 < kappa[i_peak] * CANALES.R < 0.05
    assert M[i_peak] > 5 * ts.calladine_opposite(CANALES)
    assert M[kappa * CANALES.R > 0.2].min() < ts.calladine_opposite(CANALES)


@pytest.mark.parametrize("sec, published, rel", [(SEFFEN, 28.3, 0.02), (CANALES, 28.0, 0.02)])
def test_maxwell_moment_against_published(sec, published, rel):
    """Seffen & Pellegrino Fig. 16: 28.3 N mm; the thesis' Canales geometry: 28.0 N mm."""
    mx = ts.maxwell_moment(sec, n=2001)  # converged to ~1e-6 (see the next test)
    assert mx.M_star == pytest.approx(published, rel=rel)
    k1, k2, k3 = mx.kappa
    assert 0 < k1 < mx.peak[0] < k2 < mx.trough[0] < k3
    # equal areas: int_k1^k3 (M - M*) dkappa = 0, checked on an independent fine uniform grid
    kk = k1 + (k3 - k1) * np.linspace(0, 1, 8001) ** 2
    area = np.trapezoid(ts.wuest_moment(sec, kk) - mx.M_star, kk)
    lobe = np.trapezoid(np.clip(ts.wuest_moment(sec, kk) - mx.M_star, 0, None), kk)
    assert abs(area) < 2e-3 * lobe


def test_maxwell_moment_converged_in_the_sweep():
    coarse = ts.maxwell_moment(CANALES, n=2001).M_star
    fine = ts.maxwell_moment(CANALES, n=8001).M_star
    assert coarse == pytest.approx(fine, rel=1e-4)


def test_maxwell_needs_a_sweep_past_the_trough():
    with pytest.raises(ValueError):
        ts.maxwell_moment(CANALES, kappa_max=0.01 / CANALES.R)
