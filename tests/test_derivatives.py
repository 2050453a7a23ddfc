"""Exact gradient and Hessian against central finite differences.

Building blocks first (the energy densities), then the whole energy on curved
meshes with boundary faces, for nu = 0 and 0.3, with and without a
non-trivial spontaneous curvature b*.  Tolerance: relative error < 1e-6.
"""

import numpy as np
import pytest

import ddg_shell as ds
from ddg_shell.materials import bending_density, stretching_density

RTOL = 1e-6


def _fd_gradient(fun, x, eps):
    g = np.zeros_like(x)
    flat, gflat = x.reshape(-1), g.reshape(-1)
    for i in range(flat.size):
        xp, xm = flat.copy(), flat.copy()
        xp[i] += eps
        xm[i] -= eps
        gflat[i] = (fun(xp.reshape(x.shape)) - fun(xm.reshape(x.shape))) / (2 * eps)
    return g


def _rel(a, b):
    return np.abs(a - b).max() / np.abs(b).max()


@pytest.mark.parametrize("nu", [0.0, 0.3])
def test_density_derivatives(nu):
    rng = np.random.default_rng(1)
    mat = ds.Material(E=2.0, nu=nu, thickness=0.1)
    for _ in range(5):
        A = rng.standard_normal((2, 2))
        A = A @ A.T + np.eye(2)
        Ai = np.linalg.inv(A)
        p, q, r = Ai[0, 0], Ai[0, 1], Ai[1, 1]
        a = A + 0.3 * np.array([[rng.random(), 0.1], [0.1, rng.random()]])
        m3 = np.array([a[0, 0], a[0, 1], a[1, 1]])
        A3 = np.array([A[0, 0], A[0, 1], A[1, 1]])
        B3 = rng.standard_normal(3)
        for density, args in (
            (lambda v, g, h, mode: stretching_density(*(v - A3), *A3, p, q, r, mat.mu, mat.lam, mode, g, h), m3),
            (lambda v, g, h, mode: bending_density(*v, p, q, r, mat.mu, mat.lam, mode, g, h), B3),
        ):
            g, H = np.zeros(3), np.zeros((3, 3))
            density(args, g, H, 2)
            eps = 1e-6
            g_fd, H_fd = np.zeros(3), np.zeros((3, 3))
            for k in range(3):
                vp, vm = args.copy(), args.copy()
                vp[k] += eps
                vm[k] -= eps
                gp, gm = np.zeros(3), np.zeros(3)
                g_fd[k] = (density(vp, gp, H_fd, 1) - density(vm, gm, H_fd, 1)) / (2 * eps)
                H_fd[:, k] = (gp - gm) / (2 * eps)
            assert _rel(g, g_fd) < RTOL
            assert _rel(H, H_fd) < RTOL


def test_density_values_match_the_spec():
    """W_s and W_b equal spec eqs. 2.5 and 2.6 written with full matrices."""
    rng = np.random.default_rng(2)
    E, nu = 3.0, 0.25
    mat = ds.Material(E, nu, 1.0)
    A = np.array([[1.3, 0.2], [0.2, 0.9]])
    a = np.array([[1.5, 0.1], [0.1, 0.8]])
    Bm = rng.standard_normal((2, 2))
    Bm = Bm + Bm.T
    Ai = np.linalg.inv(A)
    g = Ai @ a
    Ws_spec = E / (4 * (1 + nu)) * (np.trace(g) - 2 - np.log(np.linalg.det(g))) + \
        E * nu / (2 * (1 - nu**2)) * (np.sqrt(np.linalg.det(g)) - 1) ** 2
    h = Ai @ Bm
    Wb_spec = E * nu / (2 * (1 - nu**2)) * np.trace(h) ** 2 + E / (2 * (1 + nu)) * np.trace(h @ h)
    scratch = np.zeros(3), np.zeros((3, 3))
    da = a - A
    Ws = stretching_density(da[0, 0], da[0, 1], da[1, 1], A[0, 0], A[0, 1], A[1, 1], Ai[0, 0], Ai[0, 1], Ai[1, 1],
                            mat.mu, mat.lam, 0, *scratch)
    Wb = bending_density(Bm[0, 0], Bm[0, 1], Bm[1, 1], Ai[0, 0], Ai[0, 1], Ai[1, 1], mat.mu, mat.lam, 0, *scratch)
    assert Ws == pytest.approx(Ws_spec, rel=1e-13)
    assert Wb == pytest.approx(Wb_spec, rel=1e-13)


def test_small_strain_energy_keeps_its_digits():
    """A 1e-8 strain: W_s matches its quadratic small-strain limit to 1e-6 (no cancellation)."""
    mat = ds.Material(E=3.0, nu=0.3, thickness=1.0)
    A = np.array([[1.2, 0.3], [0.3, 0.8]])
    Ai = np.linalg.inv(A)
    eps = 1e-8 * np.array([[1.0, 0.4], [0.4, -0.5]])  # Green strain in covariant components
    da = 2 * eps
    W = stretching_density(da[0, 0], da[0, 1], da[1, 1], A[0, 0], A[0, 1], A[1, 1], Ai[0, 0], Ai[0, 1], Ai[1, 1],
                           mat.mu, mat.lam, 0, np.zeros(3), np.zeros((3, 3)))
    Em = Ai @ eps  # mixed strain
    W_linear = mat.mu * np.trace(Em @ Em) + 0.5 * mat.lam * np.trace(Em) ** 2
    assert W == pytest.approx(W_linear, rel=1e-6)


@pytest.mark.parametrize("mesh_name", ["cap_mesh", "cylinder_patch_mesh"])
@pytest.mark.parametrize("nu", [0.0, 0.3])
@pytest.mark.parametrize("with_bstar", [False, True])
def test_energy_gradient_and_hessian(request, mesh_name, nu, with_bstar):
    mesh = request.getfixturevalue(mesh_name)
    assert (mesh.adjacent_face < 0).any(), "test mesh must have boundary faces"
    shell = ds.ShellEnergy(mesh, ds.Material(E=10.0, nu=nu, thickness=0.05))
    rng = np.random.default_rng(3)
    if with_bstar:
        shell.set_bstar(shell.reference_b + 0.05 * rng.standard_normal(shell.reference_b.shape))
    x = mesh.X + 0.02 * rng.standard_normal(mesh.X.shape)
    energy, grad, hess = shell.evaluate(x, 2)
    g_fd = _fd_gradient(shell.energy, x, 1e-6)
    assert _rel(grad, g_fd) < RTOL
    assert abs(hess - hess.T).max() <= 1e-12 * abs(hess).max()
    for _ in range(3):
        d = rng.standard_normal(x.shape)
        eps = 1e-6
        hv_fd = (shell.gradient(x + eps * d) - shell.gradient(x - eps * d)).ravel() / (2 * eps)
        assert _rel(hess @ d.ravel(), hv_fd) < RTOL


def test_bending_part_alone_is_exact(cap_mesh):
    """The bending chain checked without stretching (bending-only weights)."""
    shell = ds.ShellEnergy(cap_mesh, ds.Material(E=1.0, nu=0.3, thickness=0.1))
    shell._k_stretch = np.zeros_like(shell._k_stretch)
    rng = np.random.default_rng(4)
    x = cap_mesh.X + 0.05 * rng.standard_normal(cap_mesh.X.shape)
    _, grad, hess = shell.evaluate(x, 2)
    assert _rel(grad, _fd_gradient(shell.energy, x, 1e-6)) < RTOL
    d = rng.standard_normal(x.shape)
    hv_fd = (shell.gradient(x + 1e-6 * d) - shell.gradient(x - 1e-6 * d)).ravel() / 2e-6
    assert _rel(hess @ d.ravel(), hv_fd) < RTOL


def test_per_face_thickness_and_density(cylinder_patch_mesh):
    mesh = cylinder_patch_mesh
    rng = np.random.default_rng(5)
    t = 0.05 * (1 + rng.random(mesh.n_faces))
    rho = rng.random(mesh.n_faces)
    shell = ds.ShellEnergy(mesh, ds.Material(1.0, 0.3, 0.05), thickness=t, density=rho)
    x = mesh.X + 0.02 * rng.standard_normal(mesh.X.shape)
    fe = shell.face_energies(x)
    # per-face energy scales as documented: rho (A t W_s + A t^3/12 W_b)
    uniform = ds.ShellEnergy(mesh, ds.Material(1.0, 0.3, 1.0))
    fe1 = uniform.face_energies(x)
    np.testing.assert_allclose(fe[:, 0], rho * t * fe1[:, 0], rtol=1e-12)
    np.testing.assert_allclose(fe[:, 1], rho * t**3 * fe1[:, 1], rtol=1e-12, atol=1e-300)
    assert _rel(shell.gradient(x), _fd_gradient(shell.energy, x, 1e-6)) < RTOL
