"""``converged=True`` is a promise: the reduced residual at the returned state is below a tolerance
that cannot grow with the error; mechanisms and unbalanced loads end with ``converged=False``."""

import warnings

import numpy as np
import pytest
import scipy.linalg
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import ddg_shell as ds
from ddg_shell.constraints import ConstraintMap
from ddg_shell.mesh import MeshQualityWarning
from test_properties import _random_mesh

E, NU, T = 1.2e6, 0.0, 0.1


@pytest.fixture(scope="module")
def strip():
    return ds.mesh.strip(L=10, b=1, h=0.5)


def _cantilever(mesh, force=(0, 0, -0.1)):
    shell = ds.ShellEnergy(mesh, ds.Material(E=E, nu=NU, thickness=T))
    tip = np.nonzero(np.isclose(mesh.X[:, 0], 10))[0]
    return shell, tip, shell + ds.NodalLoad.total(mesh, tip, force)


def reduced_residual(forms, constraints, x):
    """|P^T g(x)|, evaluated afresh (independent of the solver's bookkeeping)."""
    cmap = ConstraintMap.of(forms.n_vertices, constraints)
    return float(np.linalg.norm(cmap.reduce_vector(forms.gradient(x))))


def test_unsupported_loaded_cantilever_is_not_converged(strip):
    _, _, forms = _cantilever(strip)
    with pytest.warns(ds.MechanismWarning, match="not balanced"):
        result = ds.solve(forms)
    assert not result.converged
    assert "6 rigid-body modes free (3 translations, 3 rotations)" in result.reason
    assert "not balanced" in result.reason and "held by nothing" in result.reason
    assert result.free_modes == 6
    assert np.abs(result.x - strip.X).max() == 0.0  # no runaway: it stops before iterating


def test_part_cut_free_by_duplicate_vertices(strip):
    X, faces = strip.X.copy(), strip.faces.copy()
    # duplicate the vertices shared by the faces left and right of x = 5; the right faces get the copies
    right = X[faces].mean(axis=1)[:, 0] > 5.0
    cut = np.intersect1d(faces[right], faces[~right])
    copies = np.arange(len(X), len(X) + len(cut))
    remap = np.arange(len(X))
    remap[cut] = copies
    faces[right] = remap[faces[right]]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MeshQualityWarning)
        mesh = ds.ShellMesh(np.vstack([X, X[cut]]), faces)
    _, _, forms = _cantilever(mesh)
    root = ds.band_nodes(mesh, lambda P: np.isclose(P[:, 0], 0))
    with pytest.warns(ds.MechanismWarning):
        result = ds.solve(forms, ds.Clamp(mesh, root))
    assert not result.converged
    assert "1 piece of the mesh held by nothing" in result.reason and "not balanced" in result.reason


@pytest.mark.parametrize("held, modes", [("row", 1), ("node", 3)])
def test_hinge_and_ball_joint_are_reported(strip, held, modes):
    _, _, forms = _cantilever(strip)
    row = np.nonzero(np.isclose(strip.X[:, 0], 0))[0]
    with pytest.warns(ds.MechanismWarning):
        result = ds.solve(forms, ds.Clamp(strip, row if held == "row" else row[:1]))
    assert not result.converged and result.free_modes == modes
    assert f"{modes} rotation" in result.reason and "hinge" in result.reason


def test_hinged_strip_hangs_when_the_mechanism_is_allowed(strip):
    """A strip on a one-row pin (a hinge) swings down under a dead tip load: with allow_mechanism the
    solve finds the hanging equilibrium, tip straight below the hinge."""
    _, tip, forms = _cantilever(strip)
    row = np.nonzero(np.isclose(strip.X[:, 0], 0))[0]
    result = ds.solve(forms, ds.Clamp(strip, row), allow_mechanism=True, max_iter=200)
    assert result.converged, result.reason
    assert result.residual <= result.tolerance
    assert abs(result.x[tip, 0].mean()) < 0.05 and result.x[tip, 2].mean() == pytest.approx(-10.0, rel=0.01)


def test_balanced_free_body_converges_and_reports_its_modes(strip):
    """Equal and opposite end loads on an unsupported strip: a balanced load, an equilibrium up to
    rigid motions, reported as free modes."""
    shell = ds.ShellEnergy(strip, ds.Material(E=E, nu=NU, thickness=T))
    left = np.nonzero(np.isclose(strip.X[:, 0], 0))[0]
    right = np.nonzero(np.isclose(strip.X[:, 0], 10))[0]
    forms = shell + ds.NodalLoad.total(strip, right, (50.0, 0, 0)) + ds.NodalLoad.total(strip, left, (-50.0, 0, 0))
    result = ds.solve(forms)
    assert result.converged, result.reason
    assert result.free_modes == 6
    assert reduced_residual(forms, None, result.x) <= result.tolerance
    # the stretch of a free bar: F L / (E b t) = 50 * 10 / (1.2e6 * 0.1) = 4.17e-3
    stretch = result.x[right, 0].mean() - result.x[left, 0].mean() - 10.0
    assert stretch == pytest.approx(50 * 10 / (E * 1.0 * T), rel=0.02)


def test_a_bad_predictor_does_not_loosen_the_tolerance(strip):
    """A start whose residual is 10^3 x the load (a secant predictor overshooting) must not be accepted
    relative to that residual: the converged state is the same equilibrium as from a good start."""
    _, tip, forms = _cantilever(strip)
    clamp = ds.Clamp(strip, ds.band_nodes(strip, lambda X: np.isclose(X[:, 0], 0)))
    good = ds.solve(forms, clamp)
    assert good.converged
    bad_start = strip.X + 3.0 * (good.x - strip.X)
    assert reduced_residual(forms, clamp, bad_start) > 1e3 * 0.1
    bad = ds.solve(forms, clamp, x_init=bad_start)
    assert bad.converged, bad.reason
    assert reduced_residual(forms, clamp, bad.x) <= bad.tolerance <= 1e-6 * 0.1
    np.testing.assert_allclose(bad.x[tip], good.x[tip], atol=1e-6)


def test_load_path_with_secant_predictor_accepts_only_true_equilibria(strip):
    shell, tip, _ = _cantilever(strip)
    load = ds.NodalLoad.total(strip, tip, (0, 0, -1.0))
    clamp = ds.Clamp(strip, ds.band_nodes(strip, lambda X: np.isclose(X[:, 0], 0)))
    forms = shell + load

    def set_load(value):
        load.scale = value

    run = ds.continuation(set_load, forms, clamp, 0.0, 1.0, step=0.25, predictor="secant")
    assert run.completed and len(run.steps) >= 4
    for step in run.steps:
        set_load(step.value)
        assert reduced_residual(forms, clamp, step.x) <= step.result.tolerance <= 1e-6 * step.value


def test_failed_solve_returns_its_best_iterate(strip):
    """Two iterations of a large-deflection solve raise the residual (4e-2 -> ~3): the result is the
    start, the best iterate, with its own residual, energy and gradient."""
    _, _, forms = _cantilever(strip, force=(0, 0, -1.0))
    clamp = ds.Clamp(strip, ds.band_nodes(strip, lambda X: np.isclose(X[:, 0], 0)))
    result = ds.solve(forms, clamp, max_iter=2)
    assert not result.converged and "no convergence in 2 iterations" in result.reason
    best = min(result.residual_history)
    assert result.residual_history[-1] > best
    assert reduced_residual(forms, clamp, result.x) == pytest.approx(best, rel=1e-10) == result.residual
    assert result.energy == pytest.approx(forms.energy(result.x), rel=1e-12)


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**31 - 1), n_points=st.integers(4, 16),
       n_held=st.integers(0, 4), components=st.sampled_from([(0, 1, 2), (2,), (0, 1)]),
       load=st.tuples(*[st.floats(-1, 1)] * 3))
def test_converged_means_small_residual_and_mechanisms_are_caught(seed, n_points, n_held, components, load):
    """Random small problems: a converged result has a residual below its tolerance (re-evaluated), and a
    load with a component on a null vector of the constrained reference Hessian is never converged."""
    X, faces = _random_mesh(seed, n_points, (0.3, -0.2, 0.1))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MeshQualityWarning)
        try:
            mesh = ds.ShellMesh(X, faces)
        except ds.MeshError:
            return
    if mesh.min_angles().min() < 10:
        return
    rng = np.random.default_rng(seed)
    shell = ds.ShellEnergy(mesh, ds.Material(100.0, 0.3, 0.05))
    loaded = rng.choice(mesh.n_vertices, size=2, replace=False)
    forms = shell + ds.NodalLoad(mesh, loaded, 1e-3 * np.asarray(load))
    held = rng.choice(mesh.n_vertices, size=n_held, replace=False)
    constraints = [ds.Clamp(mesh, held, components=components)] if n_held else []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ds.MechanismWarning)
        result = ds.solve(forms, constraints, max_iter=40)
    assert reduced_residual(forms, constraints, result.x) == pytest.approx(result.residual, rel=1e-9, abs=1e-300)
    if result.converged:
        assert reduced_residual(forms, constraints, result.x) <= result.tolerance
    cmap = ConstraintMap.of(mesh.n_vertices, constraints)
    K = cmap.reduce_matrix(shell.hessian(mesh.X)).toarray()
    w, v = scipy.linalg.eigh(K)
    null = v[:, np.abs(w) <= 1e-9 * np.abs(w).max()]
    work = np.linalg.norm(null.T @ cmap.reduce_vector(forms.external_force()))
    if work > 1e-6 * np.linalg.norm(load) * 1e-3:
        assert not result.converged, (work, result.reason)


def test_loose_vertex_is_named(strip):
    """A vertex in no face carries no stiffness: loaded, the solve refuses and names it; unloaded, the
    rest solves normally and reports its three free translations."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MeshQualityWarning)
        mesh = ds.ShellMesh(np.vstack([strip.X, [[5.0, 3.0, 0.0]]]), strip.faces)
    loose = mesh.n_vertices - 1
    shell, tip, forms = _cantilever(mesh)
    clamp = ds.Clamp(mesh, ds.band_nodes(mesh, lambda X: np.isclose(X[:, 0], 0) & (X[:, 1] <= 1)))
    result = ds.solve(forms, clamp)
    assert result.converged and result.free_modes == 3
    with pytest.warns(ds.MechanismWarning, match=f"vertices \\[{loose}\\] belong to no face"):
        refused = ds.solve(forms + ds.NodalLoad(mesh, [loose], (0, 0, -0.1)), clamp)
    assert not refused.converged


def test_round_off_floor_does_not_depend_on_the_vertex_numbering(strip):
    """The floor is an expectation over the round-off step's signs: a renumbered mesh gets the same tolerance."""
    perm = np.random.default_rng(3).permutation(strip.n_vertices)
    inverse = np.argsort(perm)
    renumbered = ds.ShellMesh(strip.X[perm], inverse[strip.faces])
    tolerances = []
    for mesh in (strip, renumbered):
        _, tip, forms = _cantilever(mesh)
        root = ds.band_nodes(mesh, lambda X: np.isclose(X[:, 0], 0))
        result = ds.solve(forms, ds.Clamp(mesh, root), rtol=0.0, atol=0.0, max_iter=3)
        tolerances.append(result.tolerance)
    assert tolerances[0] > 0 and tolerances[1] == pytest.approx(tolerances[0], rel=1e-12)
