"""Linear-solver backends, constraints as affine maps, reactions, continuation."""

import numpy as np
import pytest
import scipy.sparse as sp

import ddg_shell as ds
from ddg_shell.solvers.linear import AMGCGSolver, DirectSolver, PardisoSolver, get_linear_solver, pardiso_available


def _spd_and_indefinite(n=60, seed=0):
    rng = np.random.default_rng(seed)
    A = sp.random(n, n, density=0.1, random_state=seed)
    spd = (A @ A.T + sp.identity(n) * 0.5).tocsr()
    indefinite = (spd - sp.diags(np.r_[np.full(3, 50.0), np.zeros(n - 3)])).tocsr()
    return spd, indefinite, rng.standard_normal(n)


BACKENDS = ["superlu"] + (["pardiso"] if pardiso_available() else [])


@pytest.mark.parametrize("name", BACKENDS)
def test_direct_backends_solve_and_count_negative_eigenvalues(name):
    spd, indefinite, b = _spd_and_indefinite()
    solver = get_linear_solver(name)
    for K in (spd, indefinite):
        x, info = solver.solve(K, b)
        assert info["residual"] < 1e-10
        n_negative = int(np.sum(np.linalg.eigvalsh(K.toarray()) < 0))
        if "negative_pivots" in info:
            assert info["negative_pivots"] == n_negative


@pytest.mark.skipif(not pardiso_available(), reason="pypardiso not installed")
def test_pardiso_reuses_the_analysis_of_each_pattern_it_has_seen():
    spd, indefinite, b = _spd_and_indefinite()
    solver = PardisoSolver(max_patterns=2)
    other = _spd_and_indefinite(seed=1)[0]  # another pattern: analysed afresh, the first one's analysis kept
    third = _spd_and_indefinite(seed=2)[0]  # a third pattern evicts the least recently used (other)
    runs = [(spd, False), (indefinite, True), (2.0 * spd, True), (other, False), (other, True), (spd, True),
            (third, False), (spd, True), (other, False)]
    for K, reused in runs:
        x, info = solver.solve(K, b)
        assert info["analysis_reused"] is reused
        assert np.linalg.norm(K @ x - b) < 1e-10 * np.linalg.norm(b)
        assert info["negative_pivots"] == int(np.sum(np.linalg.eigvalsh(K.toarray()) < 0))
    solver.release()
    assert solver.solve(spd, b)[1]["analysis_reused"] is False


def test_amg_cg_on_an_spd_shell_hessian(plate_mesh):
    shell = ds.ShellEnergy(plate_mesh, ds.Material(1.0, 0.3, 0.05))
    cmap = ds.ConstraintMap(plate_mesh.n_vertices, [ds.Clamp(plate_mesh, ds.band_nodes(
        plate_mesh, lambda X: np.isclose(X[:, 0], 0.0)))])
    K = cmap.reduce_matrix(shell.hessian(plate_mesh.X))
    rhs = np.random.default_rng(1).standard_normal(K.shape[0])
    x, info = AMGCGSolver(tol=1e-10).solve(K, rhs)
    assert info["converged"] and info["residual"] < 1e-9
    x_direct, _ = DirectSolver().solve(K, rhs)
    assert np.abs(x - x_direct).max() < 1e-6 * np.abs(x_direct).max()


def test_unknown_backend_is_a_clear_error():
    with pytest.raises(ValueError, match="unknown linear solver"):
        get_linear_solver("cholesky-magic")


def _strip_with_end_blocks(angle=0.0):
    L, b = 2.0, 0.4
    mesh = ds.mesh.strip(L, b, h=0.1)
    left = ds.band_nodes(mesh, lambda X: np.isclose(X[:, 0], 0.0))
    right = ds.band_nodes(mesh, lambda X: np.isclose(X[:, 0], L))
    return mesh, left, right


def test_rigid_translation_block_moves_as_one():
    mesh, left, right = _strip_with_end_blocks()
    shell = ds.ShellEnergy(mesh, ds.Material(100.0, 0.3, 0.02))
    pull = ds.NodalLoad.total(mesh, right, (0.05, 0.0, 0.0))
    block = ds.RigidTranslation(mesh, right, directions=[(1.0, 0.0, 0.0)])
    result = ds.solve(shell + pull, [ds.Clamp(mesh, left), block])
    assert result.converged
    u = result.x[right] - mesh.X[right]
    assert np.ptp(u[:, 0]) < 1e-12 and np.abs(u[:, 1:]).max() < 1e-12
    assert u[0, 0] > 0
    # the clamp balances the pull along the block's free direction; all support forces balance the load
    assert result.reactions(left).sum(axis=0)[0] == pytest.approx(-0.05, rel=1e-9)
    total = result.reactions(left).sum(axis=0) + result.reactions(right).sum(axis=0)
    assert total + np.array([0.05, 0, 0]) == pytest.approx([0, 0, 0], abs=1e-10)


def test_prescribed_rotation_gives_uniform_bending_moment():
    """One end clamped, the other rotated by theta and free to translate in x and z: M = E I theta / L_eff."""
    mesh, left, right = _strip_with_end_blocks()
    E, nu, t, L, b = 1.0e4, 0.0, 0.01, 2.0, 0.4
    shell = ds.ShellEnergy(mesh, ds.Material(E, nu, t))
    w_band = 2 * mesh.mean_edge_length()
    theta = np.radians(2.0)
    centre = np.array([L, 0.0, 0.0])
    rotation = ds.RigidBlock(mesh, right, directions=[(1, 0, 0), (0, 0, 1)], axis=(0, 1, 0), center=centre,
                             angle=theta)
    result = ds.solve(shell, [ds.Clamp(mesh, left), rotation])
    assert result.converged
    # block positions are the rigid rotation plus one common axial slide
    R = ds.constraints.rotation_matrix((0, 1, 0), theta)
    rigid = centre + (mesh.X[right] - centre) @ R.T
    slide = result.x[right] - rigid
    assert np.ptp(slide, axis=0).max() < 1e-12 and np.abs(slide[:, 1]).max() < 1e-12
    M_right = result.reaction_moment(right, centre)
    M_left = result.reaction_moment(left, [0, 0, 0])
    M_ref = E * b * t**3 / 12 * theta / (L - 2 * w_band)
    assert abs(M_right[1]) == pytest.approx(M_ref, rel=0.05)
    assert M_left[1] == pytest.approx(-M_right[1], rel=1e-3)


def test_clamp_of_some_components():
    mesh, left, right = _strip_with_end_blocks()
    clamp = ds.Clamp(mesh, left, components=(0, 2))
    cmap = ds.ConstraintMap(mesh.n_vertices, [clamp])
    assert cmap.n_q == 3 * mesh.n_vertices - 2 * len(left)
    q = np.random.default_rng(0).standard_normal(cmap.n_q)
    x = cmap.positions(q)
    assert np.allclose(x[left][:, [0, 2]], mesh.X[left][:, [0, 2]])
    np.testing.assert_allclose(cmap.reduce_positions(x), q)


def test_continuation_reaches_every_station_and_records():
    mesh, left, right = _strip_with_end_blocks()
    shell = ds.ShellEnergy(mesh, ds.Material(1.0e4, 0.3, 0.01))
    rotation = ds.PrescribedRotation(mesh, right, axis=(0, 1, 0), center=(2.0, 0, 0), slide=(1, 0, 0))
    constraints = [ds.Clamp(mesh, left), rotation]

    def set_angle(value):
        rotation.angle = np.radians(value)

    def record(x, result, value):
        return {"M": result.reaction_moment(right, (2.0, 0, 0))[1]}

    run = ds.continuation(set_angle, shell, constraints, 0.0, 20.0, step=5.0, record=record)
    assert run.completed
    np.testing.assert_allclose(run.values, [5, 10, 15, 20])
    M = run.series("M")
    assert np.all(np.abs(np.diff(np.abs(M))) > 0) and np.all(np.sign(M) == np.sign(M[0]))
    # a grown step never skips a station: max_step 10 with stations every 5
    run2 = ds.continuation(set_angle, shell, constraints, 20.0, 0.0, step=5.0, max_step=10.0, grow_after=1,
                           x_init=run.steps[-1].x)
    np.testing.assert_allclose(run2.values, [15, 10, 5, 0])


def test_reduced_problem_and_lowest_eigenvalues(cap_mesh):
    shell = ds.ShellEnergy(cap_mesh, ds.Material(1.0, 0.3, 0.05))
    rim = ds.band_nodes(cap_mesh, lambda X: np.ones(len(X), bool))
    problem = ds.solvers.ReducedProblem(shell, ds.Clamp(cap_mesh, rim))
    q = problem.unknowns(cap_mesh.X)
    assert problem.n == 3 * (cap_mesh.n_vertices - len(rim))
    rng = np.random.default_rng(2)
    q1 = q + 1e-3 * rng.standard_normal(q.shape)
    e, g = problem.energy_gradient(q1)
    d = rng.standard_normal(q.shape)
    fd = (problem.energy(q1 + 1e-6 * d) - problem.energy(q1 - 1e-6 * d)) / 2e-6
    assert g @ d == pytest.approx(fd, rel=1e-6)
    K = problem.hessian(q)
    lowest = ds.solvers.lowest_eigenvalues(K, 4)
    np.testing.assert_allclose(lowest, np.linalg.eigvalsh(K.toarray())[:4], rtol=1e-8)
    assert lowest[0] > 0  # clamped cap at rest is stable


def test_lowest_eigenvalues_include_strongly_negative_ones():
    """Above the dense limit (n > 1500) the bottom of the spectrum is found, not the part nearest zero."""
    n = 1600
    spectrum = np.concatenate([[-5.0, -0.5], 1e-3 * np.arange(1, n - 1)])
    rotation, _ = np.linalg.qr(np.random.default_rng(3).standard_normal((n, n)))
    K = sp.csr_matrix(rotation @ np.diag(spectrum) @ rotation.T)
    s = ds.solvers.lowest_spectrum(K, 2, count=True)
    np.testing.assert_allclose(s.eigenvalues, [-5.0, -0.5], rtol=1e-6)
    assert s.n_negative == 2


class _DoubleWell(ds.Form):
    """One vertex: E = (z^2 - 1)^2 + (x^2 + y^2) / 2; minima z = +-1, a maximum in z at z = 0."""

    n_vertices = 1

    def evaluate(self, x, order=2):
        x = np.asarray(x, float).reshape(1, 3)
        a, b, z = x[0]
        e = (z * z - 1.0) ** 2 + 0.5 * (a * a + b * b)
        g = np.array([[a, b, 4.0 * z * (z * z - 1.0)]]) if order >= 1 else None
        h = sp.diags([1.0, 1.0, 12.0 * z * z - 4.0]).tocsr() if order >= 2 else None
        return e, g, h


def test_plain_newton_converges_to_the_nearest_stationary_point_the_default_to_a_minimum():
    start = np.array([[0.3, -0.2, 0.1]])
    default = ds.solve(_DoubleWell(), x_init=start, atol=1e-12)
    plain = ds.solve(_DoubleWell(), x_init=start, atol=1e-12, plain=True)
    assert default.converged and abs(abs(default.x[0, 2]) - 1.0) < 1e-10  # shifted, line-searched: a minimum
    assert plain.converged and abs(plain.x[0, 2]) < 1e-10 and plain.negative_pivots == 1  # the unstable point


@pytest.mark.parametrize("offset, k", [(0.0, 3), (1e-3, 4)])
def test_shifted_lowest_eigenvalues_of_a_laplacian(offset, k):
    """1-D Laplacian minus ``offset``: eigenvalues 2 - 2 cos(j pi / (n + 1)) - offset, ~20 negative at 1e-3.

    With PARDISO the inertia at the shift counts the negative ones, so all of
    them are sought and the k smallest returned (eigenvectors: the sine modes).
    """
    pytest.importorskip("pypardiso")
    n = 2000
    K = sp.diags([-np.ones(n - 1), np.full(n, 2.0 - offset), -np.ones(n - 1)], [-1, 0, 1], format="csr")
    exact = 2.0 - 2.0 * np.cos(np.arange(1, k + 1) * np.pi / (n + 1)) - offset
    w, v = ds.solvers.lowest_eigenvalues(K, k, return_vectors=True, shift=1e-9, tol=1e-8)
    assert np.allclose(w, exact, rtol=1e-8, atol=1e-12)
    assert np.allclose(np.linalg.norm(K @ v - v * w, axis=0), 0.0, atol=1e-8)


def test_shifted_lowest_eigenvalues_find_a_far_negative_one():
    """One eigenvalue at -1, the rest from 1e-3 up: those nearest the tiny shift miss -1, PARDISO's inertia says
    so, and the shift is pushed below the spectrum until the count of eigenvalues found under it matches."""
    pytest.importorskip("pypardiso")
    n = 2000
    K = sp.diags(np.concatenate([[-1.0], np.linspace(1e-3, 1.0, n - 1)]), format="csr")
    s = ds.solvers.lowest_spectrum(K, 2, shift=1e-9, tol=1e-8, count=True)
    assert np.allclose(s.eigenvalues, [-1.0, 1e-3], rtol=1e-8)
    assert s.n_negative == 1 and s.certificate == "PARDISO inertia"
    assert s.shift < -1e-9 * np.abs(K.diagonal()).mean()  # moved down from the first shift


def _block_matrix(n, blocks, seed=0):
    """Symmetrically permuted block diagonal: the given 2x2 blocks, then a tridiagonal SPD rest (diag 1..50)."""
    rest = n - 2 * len(blocks)
    tri = sp.diags([np.full(rest - 1, 1e-2), np.linspace(1.0, 50.0, rest), np.full(rest - 1, 1e-2)], [-1, 0, 1])
    K = sp.block_diag([sp.csr_matrix(np.array(b)) for b in blocks] + [tri]).tocsr()
    p = np.random.default_rng(seed).permutation(n)
    return K[p][:, p].tocsr()


@pytest.fixture
def no_pardiso(monkeypatch):
    """The README's default install: pypardiso hidden from the spectrum routine."""
    from ddg_shell.solvers import reduced

    monkeypatch.setattr(reduced, "pardiso_available", lambda: False)
    return reduced


@pytest.mark.parametrize("ldl_limit, certificate", [(4000, "LDL^T inertia (scipy.linalg.ldl)"),
                                                    (0, "Lanczos lower bound")])
def test_lowest_spectrum_without_inertia_indefinite_and_singular(no_pardiso, monkeypatch, ldl_limit, certificate):
    """An indefinite block [[1e-3, 1], [1, 1e-3]] (eigenvalues -0.999, 1.001) makes SuperLU pivot off the diagonal,
    so it reports no inertia; [[1, 1], [1, 1]] adds an exact zero eigenvalue.  The fallback (dense LDL^T count, or
    Lanczos above a Cholesky-certified shift) finds the spectrum's bottom and index 1 (the zero is not negative)."""
    monkeypatch.setattr(no_pardiso, "LDL_LIMIT", ldl_limit)
    n = 1700  # above the dense limit
    K = _block_matrix(n, [[[1e-3, 1.0], [1.0, 1e-3]], [[1.0, 1.0], [1.0, 1.0]]])
    assert "negative_pivots" not in ds.solvers.DirectSolver().solve(K, np.ones(n))[1]  # SuperLU: no inertia
    exact = np.linalg.eigvalsh(K.toarray())[:4]
    assert exact[0] == pytest.approx(-0.999) and abs(exact[1]) < 1e-12
    s = ds.solvers.lowest_spectrum(K, 4, vectors=True, count=True)
    np.testing.assert_allclose(s.eigenvalues, exact, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(K @ s.vectors - s.vectors * s.eigenvalues, axis=0), 0, atol=1e-9)
    assert s.n_negative == 1 and s.certificate == certificate


def test_lowest_spectrum_cholesky_certificate_when_superlu_pivots_a_definite_matrix(no_pardiso):
    """SPD blocks [[1e-4, 0.05], [0.05, 100]] also make SuperLU's threshold pivoting leave the diagonal; the
    unpivoted (Cholesky) factorization certifies that no eigenvalue lies below the shift."""
    n = 1700
    K = _block_matrix(n, [[[1e-4, 0.05], [0.05, 100.0]]] * 20)
    assert "negative_pivots" not in ds.solvers.DirectSolver().solve(K, np.ones(n))[1]
    s = ds.solvers.lowest_spectrum(K, 3, count=True)
    np.testing.assert_allclose(s.eigenvalues, np.linalg.eigvalsh(K.toarray())[:3], rtol=1e-8)
    assert s.n_negative == 0 and s.certificate == "SuperLU Cholesky lower bound"


def _with_null_mode(n, seed=4):
    """Symmetric K (n, n) with spectrum {-0.5, -1e-7 (the 'null' mode d), 1e-2, 2e-2, ...} and its vector d."""
    rng = np.random.default_rng(seed)
    spectrum = np.concatenate([[-0.5, -1e-7], 1e-2 * np.arange(1, n - 1)])
    if n <= 200:
        Q, _ = np.linalg.qr(rng.standard_normal((n, n)))
        return sp.csr_matrix(Q @ np.diag(spectrum) @ Q.T), Q[:, 1], spectrum
    # sparse: block rotations of index pairs, so that K stays sparse and its eigenvectors are known
    p = rng.permutation(n)
    c, s_ = np.cos(0.3), np.sin(0.3)
    rows, cols, vals = [], [], []
    for i, j in zip(p[0::2], p[1::2]):  # one 2x2 rotation per pair, eigenvalues spectrum[i], spectrum[j]
        G = np.array([[c, -s_], [s_, c]])
        B = G @ np.diag([spectrum[i], spectrum[j]]) @ G.T
        rows += [i, i, j, j]
        cols += [i, j, i, j]
        vals += [B[0, 0], B[0, 1], B[1, 0], B[1, 1]]
    K = sp.csr_matrix((vals, (rows, cols)), shape=(n, n))
    pos = int(np.nonzero(p == 1)[0][0])  # where index 1 (the null mode) sits in its pair
    d = np.zeros(n)
    i, j = p[pos - pos % 2], p[pos - pos % 2 + 1]
    d[[i, j]] = (c, s_) if pos % 2 == 0 else (-s_, c)
    return K, d, spectrum


@pytest.mark.parametrize("n", [40, 1600])
@pytest.mark.parametrize("pardiso", [True, False])
def test_symmetry_reduced_index_deflates_a_null_mode(monkeypatch, n, pardiso):
    """A known null vector perturbed to -1e-7 plus one truly negative mode: raw index 2, index 1 on the complement
    of the null vector (dense, and sparse via the bordered shift-invert with Haynsworth's inertia count)."""
    from ddg_shell.solvers import reduced

    if pardiso:
        pytest.importorskip("pypardiso")
    else:
        monkeypatch.setattr(reduced, "pardiso_available", lambda: False)
    K, d, spectrum = _with_null_mode(n)
    assert np.linalg.norm(K @ d + 1e-7 * d) < 1e-12
    raw = ds.solvers.lowest_spectrum(K, 3, count=True)
    np.testing.assert_allclose(raw.eigenvalues, spectrum[:3], atol=1e-12)
    reduced_ = ds.solvers.lowest_spectrum(K, 3, count=True, vectors=True, deflate=3.0 * d)  # any scaling
    np.testing.assert_allclose(reduced_.eigenvalues, spectrum[[0, 2, 3]], rtol=1e-9, atol=1e-12)
    assert (raw.n_negative, reduced_.n_negative, reduced_.n_deflated) == (2, 1, 1)
    np.testing.assert_allclose(d @ reduced_.vectors, 0.0, atol=1e-10)  # eigenvectors in the complement


def test_lowest_spectrum_rejects_a_bad_deflation_basis():
    K = sp.identity(10, format="csr")
    with pytest.raises(ValueError, match="linearly dependent"):
        ds.solvers.lowest_spectrum(K, 2, deflate=np.ones((10, 2)))
    with pytest.raises(ValueError, match="n = 10 rows"):
        ds.solvers.lowest_spectrum(K, 2, deflate=np.ones(9))
