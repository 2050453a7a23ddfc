"""ddg_shell.paths on problems with known answers: Mueller-Brown saddles, quadratics, band geometry."""

import numpy as np
import pytest
import scipy.sparse as sp

from ddg_shell.errors import CheckpointMismatch
from ddg_shell import paths
from ddg_shell.paths.forces import improved_tangents, neb_forces


class MuellerBrown:
    """Mueller-Brown potential (Theor. Chim. Acta 53, 75, 1979) with exact gradient and Hessian."""

    A = np.array([-200.0, -100.0, -170.0, 15.0])
    a = np.array([-1.0, -1.0, -6.5, 0.7])
    b = np.array([0.0, 0.0, 11.0, 0.6])
    c = np.array([-10.0, -10.0, -6.5, 0.7])
    x0 = np.array([1.0, 0.0, -0.5, -1.0])
    y0 = np.array([0.0, 0.5, 1.5, 1.0])

    def _terms(self, q):
        dx, dy = q[0] - self.x0, q[1] - self.y0
        e = self.A * np.exp(self.a * dx**2 + self.b * dx * dy + self.c * dy**2)
        return e, 2 * self.a * dx + self.b * dy, self.b * dx + 2 * self.c * dy

    def energy(self, q):
        return float(self._terms(q)[0].sum())

    def gradient(self, q):
        e, px, py = self._terms(q)
        return np.array([(e * px).sum(), (e * py).sum()])

    def hessian(self, q):
        e, px, py = self._terms(q)
        hxy = (e * (px * py + self.b)).sum()
        return sp.csr_matrix([[(e * (px * px + 2 * self.a)).sum(), hxy], [hxy, (e * (py * py + 2 * self.c)).sum()]])


@pytest.fixture(scope="module")
def mb():
    return MuellerBrown()


@pytest.fixture(scope="module")
def mb_states(mb):
    """Minima A and C and the saddle S1 between A and the intermediate minimum (the path's highest point)."""
    qa = paths.minimize(mb, [-0.55, 1.44], paths.FIRE(1e-3, max_step=0.01), tol=1e-10).q
    qc = paths.minimize(mb, [0.62, 0.03], paths.FIRE(1e-3, max_step=0.01), tol=1e-10).q
    saddle = paths.refine_saddle(mb, [-0.82, 0.62])
    assert saddle.converged
    return qa, qc, saddle.q


def test_mueller_brown_reference_points(mb, mb_states):
    qa, qc, qs = mb_states
    np.testing.assert_allclose(qa, [-0.558, 1.442], atol=1e-3)  # literature values, 3 decimals
    np.testing.assert_allclose(qc, [0.623, 0.028], atol=1e-3)
    np.testing.assert_allclose(qs, [-0.822, 0.624], atol=1e-3)
    assert mb.energy(qs) == pytest.approx(-40.665, abs=1e-3)
    assert paths.certify_saddle(mb, qs).index1


@pytest.mark.parametrize("optimizer", [paths.FIRE, paths.QuickMin])
def test_climbing_image_neb_finds_the_mueller_brown_saddle(mb, mb_states, optimizer):
    qa, qc, qs = mb_states
    band = paths.NudgedElasticBand(mb, paths.interpolate(qa, qc, 7), k_spring=100.0)
    result = band.relax(optimizer(dt=2e-3, max_step=0.02), tol=1e-4, max_iter=20000)
    assert result.converged and result.climbing == result.highest
    np.testing.assert_allclose(result.saddle, qs, atol=1e-4)
    assert result.energies.max() == pytest.approx(mb.energy(qs), abs=1e-4)
    cert = paths.certify_saddle(mb, result.saddle)
    assert cert.index1 and cert.gradient_norm < 1e-3


@pytest.mark.parametrize("optimizer", [paths.FIRE, paths.QuickMin])
def test_optimizers_minimize_an_ill_conditioned_quadratic(optimizer):
    rng = np.random.default_rng(0)
    Q, _ = np.linalg.qr(rng.standard_normal((30, 30)))
    A = Q @ np.diag(np.geomspace(1.0, 100.0, 30)) @ Q.T
    b = rng.standard_normal(30)

    class Quadratic:
        def energy(self, q):
            return 0.5 * q @ A @ q - b @ q

        def gradient(self, q):
            return A @ q - b

    result = paths.minimize(Quadratic(), np.zeros(30), optimizer(dt=0.02, dt_max=0.1, max_step=1.0),
                            tol=1e-9, max_iter=50000)
    assert result.converged
    np.testing.assert_allclose(result.q, np.linalg.solve(A, b), atol=1e-8)


def test_tangent_follows_the_uphill_neighbour_and_forces_split():
    images = np.array([[0.0, 0.0], [1.0, 0.2], [2.0, 0.0], [3.0, 0.3], [4.0, 0.0]])
    energies = np.array([0.0, 1.0, 3.0, 2.0, 0.5])
    tau = improved_tangents(images, energies)
    np.testing.assert_allclose(tau[0], (images[2] - images[1]) / np.linalg.norm(images[2] - images[1]))
    np.testing.assert_allclose(tau[2], (images[3] - images[2]) / np.linalg.norm(images[3] - images[2]))
    np.testing.assert_allclose(np.linalg.norm(tau, axis=1), 1.0)
    g = np.array([[0.3, -1.0], [0.5, 2.0], [-0.4, 0.7]])
    ks = 2.0
    plain = neb_forces(images, energies, g, ks)
    lengths = np.linalg.norm(np.diff(images, axis=0), axis=1)
    spring = ks * (lengths[1:] - lengths[:-1])
    np.testing.assert_allclose(np.einsum("kn,kn->k", plain, tau), spring, atol=1e-14)  # only the spring is tangential
    climbing = neb_forces(images, energies, g, ks, climbing=2)
    np.testing.assert_allclose(climbing[1] @ tau[1], g[1] @ tau[1], atol=1e-14)  # inverted, no spring
    np.testing.assert_allclose(climbing[[0, 2]], plain[[0, 2]])


def test_interpolation_keeps_end_states_and_clips_the_bias():
    a, b = np.zeros((4, 3)), np.ones((4, 3))
    band = paths.interpolate(a, b, 5)
    np.testing.assert_allclose(band[:, 0, 0], [0.0, 0.25, 0.5, 0.75, 1.0])
    bias = paths.radial_bias(np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [4.0, 0.0]]), (0.0, 0.0), 0.5)
    np.testing.assert_allclose(bias[:, 0], [0.5, 0.375, 0.25, 0.0])
    biased = paths.interpolate(a, b, 5, offset=bias)
    np.testing.assert_allclose(biased[[0, -1]], band[[0, -1]])
    np.testing.assert_allclose(biased[3, :, 0], [1.0, 1.0, 1.0, 0.75])  # 0.75 + bias, clipped at 1


def test_checkpoint_resume_continues_the_same_band(mb, mb_states, tmp_path):
    qa, qc, _ = mb_states
    path = tmp_path / "band.npz"
    first = paths.NudgedElasticBand(mb, paths.interpolate(qa, qc, 7), k_spring=100.0)
    partial = first.relax(paths.FIRE(dt=2e-3, max_step=0.02), tol=1e-4, max_iter=150, checkpoint=path,
                          checkpoint_every=50)
    assert not partial.converged and path.exists()
    again = paths.NudgedElasticBand(mb, paths.interpolate(qa, qc, 7), k_spring=100.0)
    resumed = again.relax(paths.FIRE(dt=2e-3, max_step=0.02), tol=1e-4, max_iter=20000, checkpoint=path,
                          resume=True)
    straight = paths.NudgedElasticBand(mb, paths.interpolate(qa, qc, 7), k_spring=100.0).relax(
        paths.FIRE(dt=2e-3, max_step=0.02), tol=1e-4, max_iter=20000)
    assert resumed.converged and resumed.iterations == straight.iterations
    np.testing.assert_allclose(resumed.images, straight.images, atol=1e-12)
    # the checkpoint carries the first run's relaxation time: the total counts both runs (inequalities:
    # a call's wall time includes its relaxation time, so this holds on a loaded machine too)
    assert 0.0 < partial.total_time <= partial.time
    assert partial.total_time < resumed.total_time <= partial.total_time + resumed.time


def test_refine_saddle_converges_quadratically(mb, mb_states):
    _, _, qs = mb_states
    result = paths.refine_saddle(mb, qs + np.array([0.01, -0.01]), tol=1e-12)
    assert result.converged and len(result.residuals) <= 7
    np.testing.assert_allclose(result.q, qs, atol=1e-10)


def test_checkpoint_of_another_problem_is_refused_or_discarded(mb, mb_states, tmp_path):
    """A band checkpoint of another energy raises CheckpointMismatch naming the file; "discard" starts afresh."""
    qa, qc, _ = mb_states
    path = tmp_path / "band.npz"
    paths.NudgedElasticBand(mb, paths.interpolate(qa, qc, 7), k_spring=100.0).relax(
        paths.FIRE(dt=2e-3, max_step=0.02), tol=1e-4, max_iter=50, checkpoint=path)

    class Shifted(MuellerBrown):
        def energy(self, q):
            return super().energy(q) + 1.0

    band = paths.NudgedElasticBand(Shifted(), paths.interpolate(qa, qc, 7), k_spring=100.0)
    with pytest.raises(CheckpointMismatch, match=r"band\.npz: the problem differs .*changed: problem"):
        band.relax(paths.FIRE(dt=2e-3, max_step=0.02), tol=1e-4, max_iter=20000, checkpoint=path, resume=True)
    stiffer = paths.NudgedElasticBand(mb, paths.interpolate(qa, qc, 7), k_spring=200.0)
    with pytest.raises(CheckpointMismatch, match="changed: k_spring"):
        stiffer.load(path)
    result = band.relax(paths.FIRE(dt=2e-3, max_step=0.02), tol=1e-4, max_iter=20000, checkpoint=path,
                        resume="discard")
    assert result.converged and result.iterations > 50  # started afresh
