"""Helmholtz (PDE) density filter (topopt.helmholtz, DesignField(filter="helmholtz")).

Mean preservation and a reproduced constant (to round-off), the closed-form
damping of a cosine mode (Neumann rectangle: cos(kx) -> cos(kx) / (1 + r^2 k^2)),
the bounds kept with the lumped mass, the transpose (adjoint) against finite
differences through the design field's chain rule (the two-state adjoints
with this filter: tests/test_topopt.py).
"""

import numpy as np
import pytest
from skfem import MeshTri

from ddg_shell.topopt import DesignField, TapeBoom, TapeGeometry
from ddg_shell.topopt.helmholtz import HelmholtzFilter, helmholtz_radius


def rectangle(nx, ny, lx=4.0, ly=1.0):
    """Structured right-triangle mesh of [0, lx] x [0, ly] (points (n, 2), faces (F, 3)), perturbed interior."""
    m = MeshTri.init_tensor(np.linspace(0, lx, nx + 1), np.linspace(0, ly, ny + 1))
    return m.p.T.copy(), m.t.T.copy()


def random_mesh(seed=0):
    """An unstructured mesh: the rectangle with interior points moved by 20 % of the spacing."""
    p, t = rectangle(24, 8)
    rng = np.random.default_rng(seed)
    inner = (p[:, 0] > 1e-9) & (p[:, 0] < 4 - 1e-9) & (p[:, 1] > 1e-9) & (p[:, 1] < 1 - 1e-9)
    p[inner] += 0.2 * (4.0 / 24) * rng.uniform(-0.5, 0.5, (inner.sum(), 2))
    return p, t


@pytest.mark.parametrize("mass", ["lumped", "consistent"])
def test_mean_preserved_and_constant_reproduced(mass):
    p, t = random_mesh()
    f = HelmholtzFilter(p, t, radius=0.3, mass=mass)
    rho = np.random.default_rng(1).uniform(0.01, 1.0, len(t))
    nodal = f.nodal(rho)
    exact = float(f.face_area @ rho)
    assert abs(f.integral(nodal) - exact) <= 1e-10 * exact  # int rho~ (consistent mass) = int rho
    assert abs(float(f.face_area @ (f @ rho)) - exact) <= 1e-10 * exact  # the face means integrate it exactly
    assert np.abs(f @ np.full(len(t), 0.37) - 0.37).max() < 1e-12


def test_cosine_mode_is_damped_by_the_closed_form_factor():
    """Neumann rectangle, rho = cos(k x): rho~ = cos(k x) / (1 + r^2 k^2); P1 error O(h^2)."""
    r, k = 0.25, 2 * np.pi / 4.0 * 2  # two wavelengths along x = 4
    factor = 1.0 / (1.0 + r**2 * k**2)
    errors = []
    for n in (32, 64):
        p, t = rectangle(n, n // 8)
        f = HelmholtzFilter(p, t, radius=r, mass="consistent")
        nodal = f.nodal(np.cos(k * p[t].mean(axis=1)[:, 0]))  # face-constant input at the centroids
        errors.append(np.abs(nodal - factor * np.cos(k * p[:, 0])).max())
    assert errors[1] < 0.02 * factor
    assert errors[1] < 0.35 * errors[0]  # about 4x per halving of h (face-constant input: O(h^2) here too)


def test_lumped_mass_keeps_bounds_next_to_a_jump():
    p, t = random_mesh(3)
    rho = np.where(p[t].mean(axis=1)[:, 0] < 2.0, 1.0, 0.01)
    lumped = HelmholtzFilter(p, t, radius=0.4) @ rho
    assert lumped.min() >= 0.01 - 1e-12 and lumped.max() <= 1.0 + 1e-12
    assert 0.2 < lumped[np.argmin(np.abs(p[t].mean(axis=1)[:, 0] - 2.0))] < 0.8  # the jump is smoothed


def test_transpose_is_the_adjoint():
    p, t = random_mesh(4)
    f = HelmholtzFilter(p, t, radius=0.3)
    rng = np.random.default_rng(5)
    x, y = rng.standard_normal(len(t)), rng.standard_normal(len(t))
    assert abs(y @ (f @ x) - x @ f.transpose(y)) < 1e-12 * np.linalg.norm(x) * np.linalg.norm(y)


def test_radius_of_the_equivalent_cone():
    assert helmholtz_radius(3.0) == pytest.approx(3.0 / (2 * np.sqrt(3)))
    with pytest.raises(ValueError, match="positive"):
        HelmholtzFilter(*random_mesh(), radius=0.0)
    with pytest.raises(ValueError, match="mass"):
        HelmholtzFilter(*random_mesh(), radius=1.0, mass="diagonal")


@pytest.fixture(scope="module")
def boom():
    return TapeBoom(TapeGeometry(L=60.0, fold_deg=20.0), h=4.0)


def test_design_field_chain_rule_volume_and_symmetry(boom):
    design = DesignField(boom.mesh, d=0.5, rho_min=0.01, filter="helmholtz", radius=6.0)
    rng = np.random.default_rng(6)
    xi = rng.uniform(0.01, 1.0, design.n)
    rho = design.densities(xi)
    assert rho.min() >= 0.01 - 1e-12 and rho.max() <= 1.0 + 1e-12
    # the filter preserves the mean of the mirrored design in the chart's measure (the filter's domain);
    # the volume uses the 3-D chord triangles, 3e-5 smaller on this curved tape
    raw, area = design.S @ xi, design.pde.face_area
    assert float(area @ rho[design.slab]) == pytest.approx(float(area @ raw), rel=1e-10)
    assert design.volume(xi) == pytest.approx(float(design.face_area[design.slab] @ raw) / design.slab_area, rel=1e-3)
    w = rng.standard_normal(boom.mesh.n_faces)
    J = lambda z: 0.5 * np.sum(w * design.densities(z) ** 2)
    v = rng.standard_normal(design.n)
    fd = (J(xi + 1e-6 * v) - J(xi - 1e-6 * v)) / 2e-6
    assert abs(fd - design.pull_back(w * rho, xi) @ v) < 1e-8 * abs(fd)
    fd = (design.volume(xi + 1e-6 * v) - design.volume(xi - 1e-6 * v)) / 2e-6
    assert abs(fd - design.volume_gradient(xi) @ v) < 1e-8 * abs(fd)


def test_a_sweep_cell_names_and_builds_its_filter():
    from ddg_shell.topopt.sweep import CellSpec, build

    cone = CellSpec(Vf=0.9, d=1.0, h=6.0, geometry=TapeGeometry(L=60.0, fold_deg=20.0))
    pde = CellSpec(Vf=0.9, d=1.0, h=6.0, geometry=TapeGeometry(L=60.0, fold_deg=20.0), filter="helmholtz")
    assert cone.key == "vf0.90_d1.00_Minf_h6" and pde.key == cone.key + "_helmholtz"
    assert build(pde).design.filter == "helmholtz" and build(cone).design.filter == "cone"
    with pytest.raises(ValueError, match="filter must be one of"):
        DesignField(build(cone).boom.mesh, d=1.0, filter="gauss")
