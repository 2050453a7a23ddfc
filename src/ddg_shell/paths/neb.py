"""Nudged elastic band driver: relax a band with FIRE or Quick-Min, climbing image, checkpoints.

``NudgedElasticBand(problem, images, k_spring)`` holds a band ``(K + 1, n)``
in the free unknowns of ``problem`` (any object with ``energy(q)`` and
``gradient(q)``, optionally ``energy_gradient(q)``; e.g.
``ddg_shell.solvers.ReducedProblem``).  ``relax`` moves the interior images
under the NEB force (``forces.neb_forces``) until ``max_k |sigma_k| <= tol``.

Climbing image: with ``climb=True`` the highest interior image (re-chosen
every iteration) climbs once ``climb_after`` iterations have passed or the
plain-NEB residual has fallen below ``climb_below``, whichever comes first;
convergence is only declared with the climbing image on.  The optimizer's
velocity is zeroed when it switches on (the force field changes abruptly).

Progress: one line every ``print_every`` iterations.  Checkpoints:
``save(path)`` writes an ``.npz`` (band, energies, iteration, climbing state,
optimizer state, history) atomically every ``checkpoint_every`` iterations
and at the end; ``relax(..., resume=True)`` continues from an existing
checkpoint.  A checkpoint is keyed on a fingerprint
(``checkpoint.fingerprint``) of the problem, the initial band, the spring
stiffness, the climbing switch, the projector and the optimizer's type: one
written for another problem raises ``CheckpointMismatch`` naming the file
and what differs (``resume="discard"`` or ``DDG_SHELL_RESUME=discard``
starts afresh and overwrites it), a corrupt one ``CheckpointError``.

Output: ``relax(..., writer=post.PVDWriter(...))`` writes the relaxed band as one ParaView time series,
image k at time ``s_k`` (its arc length along the band over the band's length, 0 ... 1), with per-image
point field ``image_energy``; the problem must map unknowns to positions (``positions(q)``, ``forms``, as
``ReducedProblem`` does).  A progress bar (``ddg_shell.progress``: terminal only) shows the iteration and
the largest image force; its ETA extrapolates the fall of the force (on a log scale, the best so far) toward ``tol``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..checkpoint import fingerprint, resume_from, save_checkpoint
from ..progress import bar
from .forces import arc_length, neb_forces
from .optimizers import InertialOptimizer, _energy_gradient

HISTORY_EVERY = 50  # iterations between entries of NudgedElasticBand.history


@dataclass
class NEBResult:
    """Relaxed band and its read-outs.

    Attributes
    ----------
    images : (K + 1, n) band.
    energies : (K + 1,) energies.
    converged : whether ``max |sigma| <= tol`` with climbing on (if requested).
    reason : why it stopped.
    iterations : total iterations (including those before a resume).
    max_force : final ``max_k |sigma_k|`` (force units).
    climbing : index of the climbing image (None when climbing never switched on).
    climb_started : iteration at which climbing switched on (None if it did not).
    history : dict of arrays ``iteration``, ``max_force``, ``barrier`` (every ``HISTORY_EVERY`` iterations).
    time : wall time of this call (s).
    total_time : wall time of the relaxation over every call that continued this checkpoint (s).
    """

    images: np.ndarray
    energies: np.ndarray
    converged: bool
    reason: str
    iterations: int
    max_force: float
    climbing: int | None
    climb_started: int | None
    history: dict = field(default_factory=dict)
    time: float = 0.0
    total_time: float = 0.0

    @property
    def highest(self) -> int:
        """Index (1..K-1) of the highest-energy interior image."""
        return 1 + int(np.argmax(self.energies[1:-1]))

    @property
    def barrier(self) -> float:
        """``max_k E_k - E_0`` (energy units)."""
        return float(self.energies.max() - self.energies[0])

    @property
    def saddle(self) -> np.ndarray:
        """Unknowns of the climbing image (else the highest interior image): the saddle estimate."""
        return self.images[self.highest if self.climbing is None else self.climbing]

    def arc_length(self) -> np.ndarray:
        return arc_length(self.images)


class NudgedElasticBand:
    """A band of images between two fixed end states, relaxed by an inertial optimizer.

    Parameters
    ----------
    problem : object with ``energy(q)``, ``gradient(q)`` over the free unknowns.
    images : (K + 1, n) initial band (e.g. ``interpolation.interpolate``); rows 0 and K stay fixed.
    k_spring : spring stiffness k_s (force / length), eq. 6.2.
    climb : use the climbing image.
    project : optional linear projector ``(m, n) -> (m, n)`` onto an invariant
        subspace (e.g. a symmetry): applied to the initial band, to the forces
        and to the images after each step, so the band stays in the subspace.
    """

    def __init__(self, problem, images: np.ndarray, k_spring: float, climb: bool = True, project=None):
        images = np.array(images, dtype=np.float64)
        if images.ndim != 2 or len(images) < 3:
            raise ValueError("images must have shape (K + 1, n) with K >= 2")
        if not k_spring > 0:
            raise ValueError("k_spring must be positive")
        self.problem = problem
        self.project = project
        if project is not None:
            images[1:-1] = project(images[1:-1])
        self.images = images
        self.initial_images = images.copy()  # the band this relaxation started from (keys its checkpoints)
        self.k_spring = float(k_spring)
        self.climb = bool(climb)
        self._evaluate = _energy_gradient(problem)
        self.energies = np.array([self._evaluate(q)[0] for q in images])
        self.gradients = None  # interior gradients, set by _evaluate_interior
        self.iteration = 0
        self.elapsed = 0.0  # wall time (s) spent relaxing this band, over resumes (kept in the checkpoint)
        self.climbing_on = False
        self.climb_started = None
        self.history = {"iteration": [], "max_force": [], "barrier": []}

    @property
    def n_images(self) -> int:
        return len(self.images)

    def climbing_index(self) -> int:
        """Index (1..K-1) of the highest interior image."""
        return 1 + int(np.argmax(self.energies[1:-1]))

    def _evaluate_interior(self, interior: np.ndarray):
        pairs = [self._evaluate(q) for q in interior]
        return np.array([e for e, _ in pairs]), np.array([g for _, g in pairs])

    def forces(self) -> np.ndarray:
        """(K - 1, n) NEB forces at the current band (climbing image if on)."""
        if self.gradients is None:
            self.energies[1:-1], self.gradients = self._evaluate_interior(self.images[1:-1])
        climbing = self.climbing_index() if self.climbing_on else None
        force = neb_forces(self.images, self.energies, self.gradients, self.k_spring, climbing)
        return force if self.project is None else self.project(force)

    # ------------------------------------------------------------- relaxation
    def relax(self, optimizer: InertialOptimizer, *, tol: float = 1e-4, max_iter: int = 20000,
              climb_after: int | None = None, climb_below: float | None = None, print_every: int = 0,
              checkpoint: str | Path | None = None, checkpoint_every: int = 1000,
              resume: bool | str = False, label: str = "NEB", writer=None) -> NEBResult:
        """Relax the band until ``max_k |sigma_k| <= tol`` (force units).

        Parameters
        ----------
        optimizer : FIRE / QuickMin instance; it acts on the (K - 1, n) interior block.
        tol : convergence tolerance on the largest image force.
        max_iter : iteration cap (counted from the band's first iteration, across resumes).
        climb_after, climb_below : switch the climbing image on after this many
            iterations / once the residual is below this (default: ``climb_below = 10 tol``).
        print_every : progress line every so many iterations (0: silent).
        checkpoint : ``.npz`` path written every ``checkpoint_every`` iterations and at the end.
        resume : True (or "check"): if ``checkpoint`` exists and was written for this band's problem,
            continue from it (band, iteration, optimizer state); a checkpoint of another problem raises
            ``CheckpointMismatch``.  "discard": start afresh, overwriting it.  False: start afresh.
        label : prefix of the progress lines and label of the progress bar.
        writer : object with ``write(t, shell_or_mesh, x, **fields)`` (``post.PVDWriter``): the relaxed band
            is written to it, one image per time (module docstring).
        """
        t0 = time.perf_counter()
        if climb_below is None and climb_after is None:
            climb_below = 10.0 * tol
        if resume and checkpoint is not None and self.load(checkpoint, optimizer,
                                                           "check" if resume is True else resume):
            if print_every:
                print(f"  {label}: resumed from {checkpoint} at iteration {self.iteration}", flush=True)
        spent_before = self.elapsed
        force = self.forces()
        f_max = float(np.linalg.norm(force, axis=1).max())
        reason = f"no convergence in {max_iter} iterations"
        converged = False
        f_first, reached = f_max, 0.0
        with bar(label, 1.0) as meter:
            while True:
                if self.climb and not self.climbing_on and (
                        (climb_after is not None and self.iteration >= climb_after)
                        or (climb_below is not None and f_max <= climb_below)):
                    self.climbing_on, self.climb_started = True, self.iteration
                    optimizer.halt()
                    force = self.forces()
                    f_max = float(np.linalg.norm(force, axis=1).max())
                    if print_every:
                        print(f"  {label} {self.iteration:6d}: climbing image {self.climbing_index()} on",
                              flush=True)
                self._record(f_max)
                reached = max(reached, _log_fraction(f_first, f_max, tol))
                meter.update(reached, info=f"iteration {self.iteration}, max|F| {f_max:.3e} (tol {tol:.1e})")
                if print_every and self.iteration % print_every == 0:
                    self._print(f_max, optimizer, label)
                if f_max <= tol and (self.climbing_on or not self.climb):
                    converged, reason = True, "max image force below tolerance"
                    break
                if self.iteration >= max_iter:
                    break
                interior = optimizer.step(self.images[1:-1], force)
                if self.project is not None:
                    interior = self.project(interior)
                energies, gradients = self._evaluate_interior(interior)
                if not (np.all(np.isfinite(energies)) and np.all(np.isfinite(gradients))):
                    optimizer.retreat()  # keep the last finite band, cut the step
                else:
                    self.images[1:-1], self.energies[1:-1], self.gradients = interior, energies, gradients
                self.iteration += 1
                force = self.forces()
                f_max = float(np.linalg.norm(force, axis=1).max())
                if checkpoint is not None and self.iteration % checkpoint_every == 0:
                    self.elapsed = spent_before + time.perf_counter() - t0
                    self.save(checkpoint, optimizer)
        self._record(f_max, force=True)
        if print_every and self.iteration % print_every != 0:
            self._print(f_max, optimizer, label)
        self.elapsed = spent_before + time.perf_counter() - t0
        if checkpoint is not None:
            self.save(checkpoint, optimizer)
        history = {k: np.array(v) for k, v in self.history.items()}
        if writer is not None:
            self.write_band(writer)
        return NEBResult(self.images.copy(), self.energies.copy(), converged, reason, self.iteration, f_max,
                         self.climbing_index() if self.climbing_on else None, self.climb_started, history,
                         time.perf_counter() - t0, self.elapsed)

    def write_band(self, writer) -> None:
        """Write the band to ``writer``: image k at its normalized arc length (module docstring)."""
        s = arc_length(self.images)
        s = s / s[-1] if s[-1] > 0 else np.arange(len(s)) / (len(s) - 1)
        for k, q in enumerate(self.images):
            x = self.problem.positions(q)
            writer.write(float(s[k]), self.problem.forms, x,
                         image_energy=np.full(len(x), self.energies[k] - self.energies[0]))

    def _record(self, f_max, force=False):
        """Append to the history every ``HISTORY_EVERY`` iterations (and at the end)."""
        hist = self.history
        if (self.iteration % HISTORY_EVERY == 0 or force) and (not hist["iteration"]
                                                              or hist["iteration"][-1] != self.iteration):
            hist["iteration"].append(self.iteration)
            hist["max_force"].append(f_max)
            hist["barrier"].append(float(self.energies.max() - self.energies[0]))

    def _print(self, f_max, optimizer, label):
        barrier = float(self.energies.max() - self.energies[0])
        ci = f", climbing {self.climbing_index()}" if self.climbing_on else ""
        print(f"  {label} {self.iteration:6d}: max|sigma| = {f_max:.3e}, E_max - E_0 = {barrier:.6g}, "
              f"highest image {int(np.argmax(self.energies))}{ci}, dt = {optimizer.dt:.3g}", flush=True)

    # ------------------------------------------------------------ checkpoints
    def fingerprint(self, optimizer: InertialOptimizer | None = None) -> dict:
        """``checkpoint.fingerprint`` of what defines this relaxation (module docstring)."""
        return fingerprint(problem=self.problem, initial_images=self.initial_images, k_spring=self.k_spring,
                           climb=self.climb, project=self.project, optimizer=type(optimizer).__qualname__)

    def save(self, path, optimizer: InertialOptimizer | None = None):
        """Write the band (and optimizer state) to ``path`` (``.npz``, atomically)."""
        state = optimizer.state() if optimizer is not None else {}
        arrays = dict(images=self.images, energies=self.energies)
        arrays.update({f"opt_{k}": np.asarray(v) for k, v in state.items()})
        arrays.update({f"hist_{k}": np.asarray(v) for k, v in self.history.items()})
        meta = dict(problem=self.fingerprint(optimizer), iteration=self.iteration, k_spring=self.k_spring,
                    climbing_on=self.climbing_on, climb_started=self.climb_started, elapsed=self.elapsed,
                    optimizer=getattr(optimizer, "name", ""))
        save_checkpoint(path, arrays, meta)

    def load(self, path, optimizer: InertialOptimizer | None = None, resume: str = "check") -> bool:
        """Restore the band (and optimizer state) saved by ``save``; False when there is nothing to resume.

        ``path`` missing, or ``resume="discard"`` (or ``DDG_SHELL_RESUME=discard``): False, band untouched.
        Raises ``CheckpointMismatch`` (naming the file and what differs), leaving the band untouched, when
        the checkpoint was written for another problem, band, spring stiffness, projector or optimizer,
        and ``CheckpointError`` when it is corrupt.
        """
        saved = resume_from(path, self.fingerprint(optimizer), resume)
        if saved is None:
            return False
        data, meta = saved
        self.images = data["images"].copy()
        self.energies = np.array([self._evaluate(q)[0] for q in self.images])
        self.iteration = int(meta["iteration"])
        self.climbing_on = bool(meta["climbing_on"])
        self.climb_started = meta["climb_started"]
        self.elapsed = float(meta["elapsed"])
        self.history = {k[5:]: list(v) for k, v in data.items() if k.startswith("hist_")}
        state = {k[4:]: v for k, v in data.items() if k.startswith("opt_")}
        if optimizer is not None and state:
            optimizer.load_state(state)
        self.gradients = None
        return True


def _log_fraction(first: float, now: float, tol: float) -> float:
    """How far ``now`` has come from ``first`` toward ``tol`` on a log scale, in [0, 1]."""
    if not (first > tol > 0 and now > 0):
        return 1.0 if now <= tol else 0.0
    return float(np.clip(np.log(first / now) / np.log(first / tol), 0.0, 1.0))
