"""The independent bifurcation reference (``active.plate_reference``) and the discrete shell against it."""

import numpy as np
import pytest

from ddg_shell.active import plate_reference as pr
from ddg_shell.active import scenes
from ddg_shell.active.sweep import IntensitySweep

T = scenes.THICKNESS
CAP = 1.0 / scenes.CURVATURE_RADIUS


@pytest.mark.parametrize("k0", [0.0, CAP])
def test_degree_two_is_the_closed_form_uniform_curvature_model(k0):
    c = pr.critical_curvature(0.3, T, degree=2, cap_curvature=k0)
    assert c.kappa == pytest.approx(c.uniform_curvature, rel=1e-3)
    if k0 == 0.0:
        assert c.uniform_curvature * 1.0**2 / T == pytest.approx(8.0 / 1.3**1.5, rel=1e-12)


def test_polynomial_plate_gradient_and_hessian_are_exact():
    plate = pr.PolynomialPlate(0.3, 0.05, degree=3, cap_curvature=0.2)
    rng = np.random.default_rng(3)
    p, dp = 0.05 * rng.standard_normal(plate.n), rng.standard_normal(plate.n)
    e, g, H = plate.evaluate(p, 0.7)
    eps = 1e-6
    ep, gp, _ = plate.evaluate(p + eps * dp, 0.7)
    em, gm, _ = plate.evaluate(p - eps * dp, 0.7)
    assert (ep - em) / (2 * eps) == pytest.approx(g @ dp, rel=1e-7)
    assert np.allclose((gp - gm) / (2 * eps), H @ dp, rtol=1e-6, atol=1e-9 * np.abs(H @ dp).max())


def test_lit_disc_bifurcates_at_the_free_plate_critical_curvature():
    """Coarse clamped disc (316 vertices, nu = 0.3): I_c within 6 % of the degree-6 FvK Ritz reference.

    Reference kappa_cr R^2 / t = 5.62 (degree 6; 5.40 for the closed-form uniform-curvature model);
    the discrete shell gives 5.77 on this mesh, 5.60 on 1586 vertices.  The thesis's Table 3.1
    (I_c = 0.0325, i.e. 10.8 t / R^2) lies outside the reference's range for every nu in [0, 0.5).
    """
    ref = pr.critical_curvature(0.3, T, degree=6)
    assert ref.kappa / T == pytest.approx(5.62, rel=0.01)
    scene = scenes.make_scene(scenes.disc_mesh(0.12), nu=0.3)
    res = IntensitySweep(scene.model, scene.forms, scene.constraints).run(
        0.1, 0.005, resolution=0.001, until_bifurcation=True)
    assert res.bifurcation is not None and res.bifurcation.resolution <= 0.001
    assert res.bifurcation.intensity == pytest.approx(ref.kappa, rel=0.06)
