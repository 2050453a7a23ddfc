"""Per-face gradient contributions (``ShellEnergy.face_directional_derivatives``, the topology-optimization hook).

Each face's ``v . grad U_e`` must add up to ``v . grad U`` and match a central
difference of that face's energy along v (relative error < 1e-6).
"""

import numpy as np

import ddg_shell as ds


def test_face_directional_derivatives(cap_mesh):
    rng = np.random.default_rng(3)
    shell = ds.ShellEnergy(cap_mesh, ds.Material(E=2.0, nu=0.3, thickness=0.05),
                           density=rng.uniform(0.2, 1.0, cap_mesh.n_faces))
    x = cap_mesh.X + 0.02 * rng.standard_normal(cap_mesh.X.shape)
    v = rng.standard_normal(x.shape)
    d = shell.face_directional_derivatives(x, v)
    assert d.shape == (cap_mesh.n_faces,)
    assert abs(d.sum() - np.sum(v * shell.gradient(x))) < 1e-10 * np.abs(d).sum()
    eps = 1e-6
    fd = (shell.face_energies(x + eps * v).sum(axis=1) - shell.face_energies(x - eps * v).sum(axis=1)) / (2 * eps)
    assert np.abs(d - fd).max() < 1e-6 * np.abs(fd).max()
