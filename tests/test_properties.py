"""Property-based tests over random meshes and random positions (hypothesis)."""

import warnings

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.spatial import Delaunay

import ddg_shell as ds
from ddg_shell.mesh import MeshQualityWarning


def _random_mesh(seed, n_points, curvature):
    rng = np.random.default_rng(seed)
    uv = np.vstack([[[0, 0], [1, 0], [1, 1], [0, 1]], rng.random((n_points, 2))])
    tri = Delaunay(uv).simplices
    e1, e2 = uv[tri[:, 1]] - uv[tri[:, 0]], uv[tri[:, 2]] - uv[tri[:, 0]]
    flip = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0] < 0
    tri[flip] = tri[flip][:, ::-1]
    z = curvature[0] * uv[:, 0] ** 2 + curvature[1] * uv[:, 1] ** 2 + curvature[2] * uv[:, 0] * uv[:, 1]
    return np.column_stack([uv, z]), tri


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**31 - 1), n_points=st.integers(3, 25),
       curvature=st.tuples(*[st.floats(-1, 1)] * 3), noise=st.floats(0, 0.05),
       nu=st.floats(-0.9, 0.49))
def test_energy_is_finite_or_a_clear_error_and_gradient_matches(seed, n_points, curvature, noise, nu):
    X, faces = _random_mesh(seed, n_points, curvature)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MeshQualityWarning)
        try:
            mesh = ds.ShellMesh(X, faces)
        except ds.MeshError:
            return  # a clear, typed error (e.g. a degenerate Delaunay sliver)
    shell = ds.ShellEnergy(mesh, ds.Material(1.0, nu, 0.05))
    rng = np.random.default_rng(seed)
    x = mesh.X + noise * rng.standard_normal(mesh.X.shape)
    energy, grad, _ = shell.evaluate(x, 1)
    assert np.isfinite(energy) or energy == np.inf
    if not np.isfinite(energy) or mesh.min_angles().min() < 5:
        return
    d = rng.standard_normal(x.shape)
    eps = 1e-6
    fd = (shell.energy(x + eps * d) - shell.energy(x - eps * d)) / (2 * eps)
    exact = float(np.sum(grad * d))
    # round-off floor of the central difference: a force scale (1 % stretch) times |d|
    force_scale = np.abs(shell.gradient(mesh.X * 1.01)).sum() * np.abs(d).max()
    assert abs(fd - exact) <= 1e-5 * abs(exact) + 1e-7 * force_scale
