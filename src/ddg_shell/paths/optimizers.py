"""Inertial first-order optimizers: FIRE and Quick-Min, with an adaptive time step.

Both move a state ``x`` of shape ``(m, n)`` (``m`` images of ``n`` unknowns;
``m = 1`` for a plain minimization) under a force ``F`` of the same shape
(``-gradient``, or the NEB force).  The dynamics use unit mass, so with
positions in mm and forces in N the time step ``dt`` has units sqrt(mm / N);
a step is stable for ``dt < 2 / sqrt(lambda_max)``, lambda_max the largest
curvature (N/mm) of the energy (``estimate_max_curvature`` gives it).

* ``FIRE`` (Bitzek et al., PRL 97, 170201, 2006): semi-implicit Euler with the
  velocity mixed toward the force direction, ``v <- (1 - a) v + a |v| F/|F|``;
  while the power ``P = F . v`` stays positive the step grows (after
  ``n_min`` steps) and ``a`` decays; when ``P <= 0`` the velocity is zeroed,
  half a step is taken back (Guenole et al. 2020) and ``dt`` is cut.
* ``QuickMin`` (Sheppard, Terrell & Henkelman, JCP 128, 134106, 2008): the
  velocity is projected on the force, ``v <- (v . F^) F^`` if ``v . F > 0`` else
  0, then integrated; here with the same time-step adaptation as FIRE.

Projections and powers are global (over all images together); each image's
displacement per step is capped at ``max_step`` (length units).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np


class InertialOptimizer:
    """Shared machinery: adaptive ``dt``, per-image step cap, state for checkpoints.

    Parameters
    ----------
    dt : initial time step (sqrt(length / force)).
    dt_max : largest time step (default ``10 dt``).
    max_step : largest displacement of one image per step (length units).
    n_min : number of consecutive downhill steps before ``dt`` may grow.
    f_inc, f_dec : time-step growth and cut factors.
    """

    name = "inertial"

    def __init__(self, dt: float, dt_max: float | None = None, max_step: float = 0.1, n_min: int = 5,
                 f_inc: float = 1.1, f_dec: float = 0.5):
        if not dt > 0:
            raise ValueError("dt must be positive")
        self.dt0 = float(dt)
        self.dt_max = 10.0 * self.dt0 if dt_max is None else float(dt_max)
        self.max_step = float(max_step)
        self.n_min = int(n_min)
        self.f_inc = float(f_inc)
        self.f_dec = float(f_dec)
        self.reset()

    def reset(self):
        """Zero the velocity and restore the initial time step."""
        self.v = None
        self.dt = self.dt0
        self.n_downhill = 0

    # -- to specialise: how the velocity is adjusted on a downhill step
    def _mix(self, v: np.ndarray, force: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def _on_uphill(self):
        pass

    def _on_downhill(self):
        pass

    def step(self, x: np.ndarray, force: np.ndarray) -> np.ndarray:
        """One step from ``x`` (m, n) under ``force`` (m, n); returns the new state."""
        if self.v is None or self.v.shape != x.shape:
            self.v = np.zeros_like(x)
        power = float(np.vdot(force, self.v))
        if power > 0.0:
            self.v = self._mix(self.v, force)
            self.n_downhill += 1
            if self.n_downhill > self.n_min:
                self.dt = min(self.dt * self.f_inc, self.dt_max)
            self._on_downhill()
        else:
            if self.n_downhill > 0 or np.any(self.v):
                x = x - 0.5 * self.dt * self.v  # step back half a step (overshoot correction)
                self.dt *= self.f_dec
            self.v = np.zeros_like(x)
            self.n_downhill = 0
            self._on_uphill()
        self.v = self.v + self.dt * force
        norms = self.dt * np.linalg.norm(self.v, axis=1, keepdims=True)
        self.v *= np.minimum(1.0, self.max_step / np.maximum(norms, 1e-300))  # cap the step, and the velocity
        return x + self.dt * self.v

    def halt(self):
        """Zero the velocity, keep the time step (the force field changed abruptly)."""
        if self.v is not None:
            self.v = np.zeros_like(self.v)
        self.n_downhill = 0

    def retreat(self):
        """The last step led somewhere unusable (infinite energy): stop and cut ``dt``."""
        self.halt()
        self.dt *= self.f_dec
        self._on_uphill()

    def state(self) -> dict:
        """Arrays and scalars that resume the optimizer exactly (for checkpoints)."""
        out = {"dt": self.dt, "n_downhill": self.n_downhill}
        if self.v is not None:
            out["v"] = self.v
        return out

    def load_state(self, state: dict):
        self.dt = float(state["dt"])
        self.n_downhill = int(state["n_downhill"])
        self.v = np.array(state["v"]) if "v" in state else None


class FIRE(InertialOptimizer):
    """Fast Inertial Relaxation Engine (Bitzek et al. 2006).

    Extra parameters: ``alpha_start`` (initial mixing, 0.1) and ``f_alpha``
    (its decay per accelerating step, 0.99).
    """

    name = "FIRE"

    def __init__(self, dt: float, dt_max: float | None = None, max_step: float = 0.1, n_min: int = 5,
                 f_inc: float = 1.1, f_dec: float = 0.5, alpha_start: float = 0.1, f_alpha: float = 0.99):
        self.alpha_start = float(alpha_start)
        self.f_alpha = float(f_alpha)
        super().__init__(dt, dt_max, max_step, n_min, f_inc, f_dec)

    def reset(self):
        super().reset()
        self.alpha = self.alpha_start

    def _mix(self, v, force):
        f_norm = np.linalg.norm(force)
        if f_norm == 0.0:
            return v
        return (1.0 - self.alpha) * v + self.alpha * np.linalg.norm(v) / f_norm * force

    def _on_downhill(self):
        if self.n_downhill > self.n_min:
            self.alpha *= self.f_alpha

    def _on_uphill(self):
        self.alpha = self.alpha_start

    def state(self):
        return {**super().state(), "alpha": self.alpha}

    def load_state(self, state):
        super().load_state(state)
        self.alpha = float(state["alpha"])


class QuickMin(InertialOptimizer):
    """Quick-Min: velocity projected on the force direction each step, adaptive ``dt``.

    ``per_image=True`` projects each image's velocity on its own force (and
    zeroes it where that image's power is negative) instead of projecting the
    whole band at once.
    """

    name = "QuickMin"

    def __init__(self, dt: float, dt_max: float | None = None, max_step: float = 0.1, n_min: int = 5,
                 f_inc: float = 1.1, f_dec: float = 0.5, per_image: bool = False):
        self.per_image = bool(per_image)
        super().__init__(dt, dt_max, max_step, n_min, f_inc, f_dec)

    def _mix(self, v, force):
        if self.per_image:
            vf = np.einsum("kn,kn->k", v, force)
            f2 = np.einsum("kn,kn->k", force, force)
            return (np.maximum(vf, 0.0) / np.maximum(f2, 1e-300))[:, None] * force
        f2 = float(np.vdot(force, force))
        if f2 == 0.0:
            return v
        return float(np.vdot(v, force)) / f2 * force


OPTIMIZERS = {"fire": FIRE, "quickmin": QuickMin, "quick-min": QuickMin}


def make_optimizer(name: str, dt: float, **options) -> InertialOptimizer:
    """``"fire"`` or ``"quickmin"`` (case-insensitive) with time step ``dt`` and options."""
    try:
        return OPTIMIZERS[name.lower()](dt, **options)
    except KeyError:
        raise ValueError(f"unknown optimizer {name!r}; use 'fire' or 'quickmin'") from None


def estimate_max_curvature(gradient, q: np.ndarray, iterations: int = 30, seed: int = 0) -> float:
    """Largest eigenvalue (force / length) of the Hessian at ``q`` by power iteration.

    Hessian-vector products are central differences of ``gradient`` (a
    callable ``q -> (n,)``), so only the gradient is needed.  The estimate is
    a lower bound that is usually within a few per cent after 30 iterations.
    """
    q = np.asarray(q, dtype=np.float64)
    rng = np.random.default_rng(seed)
    v = rng.standard_normal(q.shape)
    v /= np.linalg.norm(v)
    eps = 1e-6 * max(1.0, float(np.abs(q).max()))
    lam = 0.0
    for _ in range(iterations):
        hv = (gradient(q + eps * v) - gradient(q - eps * v)) / (2 * eps)
        lam = float(np.linalg.norm(hv))
        if lam == 0.0:
            break
        v = hv / lam
    return lam


@dataclass
class MinimizeResult:
    """Outcome of ``minimize``: final unknowns, energy, force norm history and why it stopped."""

    q: np.ndarray
    energy: float
    force_norm: float
    converged: bool
    iterations: int
    reason: str
    history: list = field(default_factory=list)
    time: float = 0.0


def minimize(problem, q0, optimizer: InertialOptimizer, *, tol: float = 1e-6, max_iter: int = 100000,
             print_every: int = 0) -> MinimizeResult:
    """Minimize ``problem.energy`` from ``q0`` with an inertial optimizer until ``|grad| <= tol``.

    Parameters
    ----------
    problem : object with ``energy(q)`` and ``gradient(q)`` (and optionally ``energy_gradient(q)``).
    q0 : (n,) start.
    optimizer : FIRE or QuickMin instance (its state is used as is; call ``reset()`` to restart).
    tol : force-norm tolerance (force units).
    print_every : print a progress line every so many iterations (0: silent).
    """
    t0 = time.perf_counter()
    evaluate = _energy_gradient(problem)
    x = np.asarray(q0, dtype=np.float64).reshape(1, -1).copy()
    energy, grad = evaluate(x[0])
    history = []
    for it in range(max_iter + 1):
        f_norm = float(np.linalg.norm(grad))
        history.append(f_norm)
        if f_norm <= tol:
            return MinimizeResult(x[0], energy, f_norm, True, it, "force below tolerance", history,
                                  time.perf_counter() - t0)
        if it == max_iter:
            break
        if print_every and it % print_every == 0:
            print(f"  {optimizer.name} {it:6d}: E = {energy:.10e}, |F| = {f_norm:.3e}, dt = {optimizer.dt:.3g}",
                  flush=True)
        x_new = optimizer.step(x, -grad.reshape(1, -1))
        e_new, g_new = evaluate(x_new[0])
        if not (np.isfinite(e_new) and np.all(np.isfinite(g_new))):
            optimizer.retreat()
            continue
        x, energy, grad = x_new, e_new, g_new
    return MinimizeResult(x[0], energy, history[-1], False, max_iter, f"no convergence in {max_iter} iterations",
                          history, time.perf_counter() - t0)


def _energy_gradient(problem):
    """``q -> (energy, gradient)`` using ``problem.energy_gradient`` when it exists."""
    both = getattr(problem, "energy_gradient", None)
    if both is not None:
        return lambda q: both(q)
    return lambda q: (problem.energy(q), problem.gradient(q))
