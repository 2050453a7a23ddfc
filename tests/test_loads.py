"""Loads (issue 19.1): follower pressure, body and line loads, follower moment, load scale, volume control.

Every load's gradient and Hessian against central finite differences (relative
error < 1e-6) and its Hessian's symmetry; totals against the integrals they
discretize; the balloon's pressure against the closed form of the project's
Neo-Hookean law; the self-weight cantilever against Euler-Bernoulli.
"""

import numpy as np
import pytest

import ddg_shell as ds

RTOL = 1e-6


def _fd_check(form, x, nodes=None, eps=1e-6, seed=0):
    """Relative errors of the gradient (on ``nodes``, default all) and of the Hessian along a random direction."""
    e, g, H = form.evaluate(x, 2)
    nodes = np.arange(len(x)) if nodes is None else nodes
    g_fd = np.zeros_like(x)
    for i in nodes:
        for c in range(3):
            xp, xm = x.copy(), x.copy()
            xp[i, c] += eps
            xm[i, c] -= eps
            g_fd[i, c] = (form.energy(xp) - form.energy(xm)) / (2 * eps)
    v = np.random.default_rng(seed).standard_normal(x.shape)
    grad_err = np.abs(g_fd[nodes] - g[nodes]).max() / np.abs(g).max()
    if H is None:  # a linear form (dead load): its gradient must not change
        return grad_err, np.abs(form.gradient(x + v) - g).max() / np.abs(g).max(), 0.0
    Hv = (H @ v.ravel()).reshape(-1, 3)
    Hv_fd = (form.gradient(x + eps * v) - form.gradient(x - eps * v)) / (2 * eps)
    hess_err = np.abs(Hv - Hv_fd).max() / np.abs(Hv).max()
    return grad_err, hess_err, abs(H - H.T).max()


@pytest.fixture(scope="module")
def ball():
    return ds.mesh.sphere(1.0, 0.5)


def _perturbed(mesh, size=0.05, seed=1):
    return mesh.X + size * np.random.default_rng(seed).standard_normal(mesh.X.shape)


def test_sphere_mesh(ball):
    k = 3  # ceil(1.107 / 0.5)
    assert ball.n_vertices == 10 * k * k + 2 and ball.n_faces == 20 * k * k
    assert ball.boundary_edges.shape == (0, 2)
    assert np.allclose(np.linalg.norm(ball.X, axis=1), 1.0)
    centroids = ball.X[ball.faces].mean(axis=1)
    assert np.all(np.einsum("ij,ij->i", ball.face_normals(), centroids) > 0)  # outward


def test_pressure_closed_derivatives(ball):
    pressure = ds.Pressure(ball, 2.5)
    assert pressure.closed
    grad_err, hess_err, asym = _fd_check(pressure, _perturbed(ball))
    assert grad_err < RTOL and hess_err < RTOL and asym == 0.0


def test_pressure_open_derivatives(cap_mesh):
    pressure = ds.Pressure(cap_mesh, -1.5, reference_point=(0.1, -0.2, -0.5))
    assert not pressure.closed
    grad_err, hess_err, asym = _fd_check(pressure, _perturbed(cap_mesh, 0.02))
    assert grad_err < RTOL and hess_err < RTOL and asym == 0.0


def test_pressure_volume_and_point(ball, cap_mesh):
    """Closed: the volume of the inscribed polyhedron, independent of the reference point; open: the
    point matters, but not on the free DOFs when the boundary is fixed."""
    a = ds.Pressure(ball, 1.0)
    b = ds.Pressure(ball, 1.0, reference_point=(3.0, -2.0, 1.0))
    x = _perturbed(ball)
    assert a.volume(x) == pytest.approx(b.volume(x), rel=1e-12)
    assert a.volume(1.3 * ball.X) == pytest.approx(1.3**3 * a.volume(ball.X), rel=1e-12)
    tets = ball.X[ball.faces]
    assert a.volume(ball.X) == pytest.approx(np.einsum("ij,ij->i", np.cross(tets[:, 0], tets[:, 1]), tets[:, 2]).sum() / 6)
    c = ds.Pressure(cap_mesh, 1.0, reference_point=(0.0, 0.0, 0.0))
    d = ds.Pressure(cap_mesh, 1.0, reference_point=(0.3, 0.1, -1.0))
    y = _perturbed(cap_mesh, 0.02)
    y[cap_mesh.boundary_vertices] = cap_mesh.X[cap_mesh.boundary_vertices]
    free = np.setdiff1d(np.arange(cap_mesh.n_vertices), cap_mesh.boundary_vertices)
    assert not np.isclose(c.volume(y), d.volume(y))
    np.testing.assert_allclose(c.gradient(y)[free], d.gradient(y)[free], rtol=0, atol=1e-13)


def test_pressure_force_is_p_times_area_normal(ball):
    """The follower force at a vertex whose faces are all loaded is p times a third of their current area
    vectors; on a closed surface the forces sum to zero."""
    open_faces = np.arange(60)
    p = 0.7
    load = ds.Pressure(ball, p, faces=open_faces, reference_point=(0.2, 0.1, 0.0))
    x = _perturbed(ball)
    tri = x[ball.faces]
    area_vectors = 0.5 * np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    loaded = np.zeros(ball.n_faces, dtype=bool)
    loaded[open_faces] = True
    expected = np.zeros((ball.n_vertices, 3))
    for c in range(3):
        np.add.at(expected[:, c], ball.faces[open_faces].ravel(), np.repeat(area_vectors[open_faces, c], 3) / 3)
    ring_loaded = np.ones(ball.n_vertices, dtype=bool)
    np.logical_and.at(ring_loaded, ball.faces.ravel(), np.repeat(loaded, 3))
    inner = np.nonzero(ring_loaded)[0]
    assert inner.size > 5
    np.testing.assert_allclose(-load.gradient(x)[inner], p * expected[inner], rtol=1e-11, atol=1e-14)
    assert np.abs(ds.Pressure(ball, p).gradient(x).sum(axis=0)).max() < 1e-13


def test_body_load_totals(cap_mesh):
    q = np.array([0.0, 0.3, -2.0])
    load = ds.BodyLoad(cap_mesh, q)
    area = cap_mesh.face_areas().sum()
    np.testing.assert_allclose(load.forces.sum(axis=0), q * area, rtol=1e-13)
    np.testing.assert_allclose(load.total_force, q * area, rtol=1e-13)
    # first moment: a linear field is integrated exactly by the P1 weights (centroid rule per face)
    centroid_moment = (cap_mesh.face_areas()[:, None] * cap_mesh.X[cap_mesh.faces].mean(axis=1)).sum(axis=0)
    np.testing.assert_allclose(load.forces[:, 2] @ cap_mesh.X, q[2] * centroid_moment, rtol=1e-12, atol=1e-15)
    grad_err, hess_err, _ = _fd_check(load, _perturbed(cap_mesh, 0.02), nodes=np.arange(10))
    assert grad_err < RTOL and hess_err == 0.0


def test_line_load_totals(plate_mesh):
    X = plate_mesh.X
    end = np.isclose(X[:, 0], 1.0)
    w = np.array([0.0, 0.0, -3.0])
    load = ds.LineLoad(plate_mesh, end, w)
    assert np.all(np.isclose(X[load.edges, 0], 1.0))
    np.testing.assert_allclose(load.forces.sum(axis=0), w * 0.6, rtol=1e-13)  # the strip is 0.6 wide
    # a linearly varying force per length, given per edge at the edge midpoints, integrates y exactly
    mid = X[load.edges].mean(axis=1)
    per_edge = np.column_stack([np.zeros(len(mid)), np.zeros(len(mid)), mid[:, 1]])
    moment = ds.LineLoad(plate_mesh, load.edges, per_edge).total_force[2]
    assert moment == pytest.approx(0.0, abs=1e-14)  # odd integrand over y in [-0.3, 0.3]
    grad_err, hess_err, _ = _fd_check(load, _perturbed(plate_mesh, 0.02), nodes=np.nonzero(end)[0])
    assert grad_err < RTOL and hess_err == 0.0
    with pytest.raises(ValueError, match="no boundary edge"):
        ds.LineLoad(plate_mesh, [int(np.argmin(np.abs(X[:, 0] - 0.5) + np.abs(X[:, 1])))], w)


def test_scale_parameter(plate_mesh):
    load = ds.NodalLoad.total(plate_mesh, np.isclose(plate_mesh.X[:, 0], 1.0), (0, 0, -1.0))
    x = _perturbed(plate_mesh, 0.01)
    e1, g1, _ = load.evaluate(x)
    base = load.forces.copy()
    load.scale = 2.5
    e2, g2, _ = load.evaluate(x)
    assert e2 == pytest.approx(2.5 * e1) and np.allclose(g2, 2.5 * g1)
    np.testing.assert_array_equal(load.forces, base)  # the forces are not touched
    np.testing.assert_allclose(load.external_force(), 2.5 * base)
    load.scale = float("nan")
    with pytest.raises(ValueError, match="NodalLoad.scale must be finite"):
        load.energy(x)
    pressure = ds.Pressure(plate_mesh, 1.0)
    pressure.scale = 3.0
    assert pressure.energy(x) == pytest.approx(3.0 * ds.Pressure(plate_mesh, 1.0).energy(x))


def _strip_with_moment(L, b, M):
    """A strip of length L and width b, clamp band at x = 0, a follower moment M about -y on the band at x = L."""
    mesh = ds.mesh.strip(L=L, b=b, h=0.25)
    end = ds.band_nodes(mesh, lambda X: np.isclose(X[:, 0], L))
    root = ds.band_nodes(mesh, lambda X: np.isclose(X[:, 0], 0.0))
    return mesh, end, root, ds.FollowerMoment(mesh, end, (0.0, -M, 0.0), root=root)


def test_follower_moment_derivatives_and_couple():
    mesh, _, _, moment = _strip_with_moment(2.0, 1.0, 3.0)
    X = mesh.X
    x = _perturbed(mesh, 0.05)
    grad_err, hess_err, asym = _fd_check(moment, x, nodes=np.unique(mesh.faces[moment.band_faces]))
    assert grad_err < RTOL and hess_err < RTOL and asym == 0.0
    # the forces form a pure couple of the given moment, at the reference and after a rigid turn
    for angle in (0.0, 2.0):
        R = ds.constraints.rotation_matrix((0, -1, 0), angle)
        y = X @ R.T
        f = -moment.gradient(y)
        assert np.abs(f.sum(axis=0)).max() < 1e-12
        np.testing.assert_allclose(np.cross(y, f).sum(axis=0), [0.0, -3.0, 0.0], atol=1e-11)


def test_follower_moment_counts_turns():
    """A strip rolled into a circle by prescribed positions: the end's angle is 2 pi, not 0."""
    mesh, end, _, moment = _strip_with_moment(4.0, 0.5, 1.0)
    X = mesh.X
    unwrapped = ds.FollowerMoment(mesh, end, (0.0, -1.0, 0.0))
    r = 4.0 / (2 * np.pi * 0.95)
    s = X[:, 0]
    rolled = np.column_stack([r * np.sin(s / r), X[:, 1], r * (1 - np.cos(s / r))])
    mid_end = X[np.unique(mesh.faces[moment.band_faces]), 0].mean()  # the band's area vector turns with its middle
    assert moment.angle(rolled) == pytest.approx(mid_end / r, rel=2e-3)
    assert unwrapped.angle(rolled) == pytest.approx(moment.angle(rolled) - 2 * np.pi, abs=1e-12)  # principal value


def test_balloon_volume_control_vs_closed_form():
    """Neo-Hookean sphere inflated at prescribed volume: p(lambda) within 0.5 % of the closed form at 642
    vertices (the discrete sphere's A R / 3V bias is 0.4 % here), and a pressure-controlled solve agrees."""
    R, t = 1.0, 0.01
    mesh = ds.mesh.sphere(R, 0.14)  # k = 8, 642 vertices
    mat = ds.Material(E=1.0, nu=0.3, thickness=t)
    shell = ds.ShellEnergy(mesh, mat)
    bcs = ds.loads.sphere_supports(mesh)
    pressure = ds.Pressure(mesh, 0.0)
    V0 = pressure.volume(mesh.X)
    lam = 1.3
    res = ds.solve_at_volume(shell, pressure, bcs, lam**3 * V0, x_init=lam * mesh.X)
    assert res.converged and res.unstable_modes == 0
    mu, lm = mat.mu, mat.lam
    p_ref = t / R * (mu * (2 / lam - 2 / lam**3) + 2 * lm * (lam - 1 / lam)) + t**3 * (lm + mu) * (lam - 1) / (3 * R**3 * lam**2)
    assert res.pressure == pytest.approx(p_ref, rel=5e-3)
    pressure.p = res.pressure
    direct = ds.solve(shell + pressure, bcs)
    assert direct.converged
    assert (pressure.volume(direct.x) / V0) ** (1 / 3) == pytest.approx(lam, rel=1e-6)


@pytest.mark.parametrize("incompressible", [False, True])
def test_balloon_closed_form_is_the_shells_uniform_stretch(incompressible):
    """The suite's closed forms against the shell energy itself: dE/dlambda / dV/dlambda of the discrete sphere
    scaled by lambda equals the closed form times A_mesh R / (3 V_mesh) (the stretching part is exact under a
    uniform stretch; the bending part, 1e-4 of p here, is the discrete one)."""
    from ddg_shell.validation.loads import balloon_reference

    R, t = 1.0, 0.01
    mesh = ds.mesh.sphere(R, 0.3)
    material = ds.Material(E=1.0, nu=0.3, thickness=t)
    law = ds.shell.incompressible_neo_hookean() if incompressible else None
    shell = ds.ShellEnergy(mesh, material, law=law)
    V0 = ds.Pressure(mesh, 0.0).volume(mesh.X)
    mesh_factor = mesh.face_areas().sum() * R / (3 * V0)
    mu, lame = material.mu, (2 * material.mu if incompressible else material.lam)
    for lam in (1.1, 1.5, 2.0):
        eps = 1e-6
        dE = (shell.energy((lam + eps) * mesh.X) - shell.energy((lam - eps) * mesh.X)) / (2 * eps)
        p = dE / (3 * lam**2 * V0)
        assert p == pytest.approx(mesh_factor * balloon_reference(lam, mu, lame, t, R, incompressible), rel=2e-4)
