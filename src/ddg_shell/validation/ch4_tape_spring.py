"""Spec chapter 4 and appendix C: a tape spring bent by equal and opposite end rotations.

Run as ``ddg-shell validate ch4 [--level quick|full] [--out DIR]``; the CLI calls
``run(level, out_dir)``, which writes ``DIR/ch4/report.md`` with its PNG plots,
VTU shapes and CSV curves, and returns True when the level's acceptance checks
pass.  The set-up and the published figures are read at run time from
``thesis_targets.json`` (keys ``ch4_tape_spring`` and ``appendix_c_wuest``).

Set-up (spec 4.2)
-----------------
``L = 300 mm``, ``R = 10 mm``, ``alpha = 110 deg``, ``t = 0.1 mm``,
``E = 131000 N/mm^2``, ``nu = 0.3``; the trough opens towards +z
(``ds.mesh.tape_spring``).  Each end is clamped over a two-row band that moves
rigidly: rotated by ``theta`` about the transverse axis (y) through the band's
centroid and free to slide along x.  Opposite sense (edges in tension, the
sense that flattens the section): the end at ``x = +L/2`` turns by ``+theta``
about +y, the one at ``x = -L/2`` by ``-theta``; equal sense is the reverse.
With both ends sliding the shell keeps one rigid mode, the translation along
x; it is removed by fixing ``u_x`` of one node, the mesh vertex nearest to the
centre of the mid-length cross-section.  The energy is invariant under that
translation, so the pin selects one state of each family of equivalent
states and its reaction is zero at equilibrium (reported as a check).

End moment
----------
``M(theta)`` is the mean of the two ends' reaction moments about y (about the
band centroids, signed positive in the imposed sense): the work-conjugate of
``theta``, ``2 M = dE/dtheta``, checked against the energy on every smooth
step.  The two ends differ by ``F_z x (chord)`` when the tape carries a
vertical shear force ``F_z`` (a fold off-centre or asymmetric); the
difference is reported.

Protocols
---------
Opposite sense: ``theta`` 0 -> 90 deg per end in 0.5 deg stations and back
(``ds.continuation`` with stations: a failed step is subdivided, a station is
never skipped).  Equal sense: adaptive, 0.125 deg per end to start, doubled
after three successes up to 0.5 deg, halved on a failure down to ~0.002 deg,
no imperfection, no arc length, no damping, solved as the spec does by plain
Newton-Raphson (``thesis_protocol_branch``): it stays on the symmetric branch
past its stability limit (~1.6 deg, where the default energy-decreasing
iteration leaves it) up to the branch's limit point, where it fails; the
default solver continues from there and drops to the twisted branch.  The
default solver alone is run too, as a diagnostic.  Newton starts every step from
the secant extrapolation of the last two converged states, falling back to the
last state when that fails (``ds.continuation``'s default predictor); the spec
starts from the last state.  Measured on the equal-sense h = 1.4 mm run: from
the last state alone, the post-buckling steps need 20-50 Newton iterations and
repeated halvings (7.3 deg after 250 s of CPU, against 29 deg after 480 s with
the secant), and the branch reached differs (M = 53 instead of 46 N mm at 7.2 deg).

Long runs write their curve as they go (``DIR/ch4/progress_*.csv``), a
continuation checkpoint after every converged step
(``DIR/ch4/checkpoints/branch_*.npz``) and each finished branch to
``DIR/ch4/branch_*.npz``; with ``DDG_SHELL_RESUME=1`` a finished branch found
there is reused and an interrupted one resumes from its last converged step,
both only for the same problem (mesh, material, constraints, range and
schedule: a saved branch of another problem raises ``CheckpointMismatch``);
``DDG_SHELL_RESUME=discard`` recomputes and overwrites them.  ``python -m ddg_shell.validation.ch4_tape_spring branch ...`` computes one
branch (to run meshes in separate processes); see ``main``.  CPU time of the
full level (measured, one thread): opposite h = 2 / 1.4 / 1 / 0.7 mm, load and
unload, 100 / 175 / 355 / 835 s; equal sense h = 1.4 mm: default solver 480 s
(much of it in the step halvings where tracking ends near 29 deg), spec
protocol 680 s of wall time at about half a core (the halvings at the limit
point cost 100 plain-Newton iterations each); the symmetric diagnostic 20 s;
about 40 minutes in all.  A shared 2-core machine stretches that to two
hours or more in one process (wall time at a quarter of a core), so run the
parts in parallel, each under an hour there, and assemble:

    python -m ddg_shell.validation.ch4_tape_spring branch opposite 0.7 --out DIR   # one process each
    python -m ddg_shell.validation.ch4_tape_spring branch opposite 1 --out DIR
    python -m ddg_shell.validation.ch4_tape_spring branch opposite 2 --out DIR     # then 1.4, equal 1.4, symmetric 2
    DDG_SHELL_RESUME=1 ddg-shell validate ch4 --level full --out DIR
"""


import argparse
import json
import math
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

import ddg_shell as ds
from ddg_shell.checkpoint import (atomic_write_text, fingerprint, remove_checkpoint, resume_env, resume_from,
                                 save_checkpoint)
from ddg_shell.references.targets import thesis_targets_path
from ddg_shell.post import pyplot, save_figure, write_figure, write_state
from ddg_shell.post.report import (Check, Column, SuiteResult, checks_table, level_settings, markdown_table,
                                   relative_error, write_table)
from ddg_shell.references import tape_spring as wuest
from ddg_shell.solvers.linear import LinearSolver, get_linear_solver, pardiso_available

# ----------------------------------------------------------------------------- levels

@dataclass(frozen=True)
class Level:
    """What one validation level runs.

    meshes : target edge lengths h (mm) of the opposite-sense meshes, coarse to fine.
    opposite_stop : last loading angle per end (deg); unload : run the unloading branch back to 0.
    equal_h : mesh of the equal-sense run (None: not run); equal_stop : its last angle (deg).
    symmetric_h : mesh of the equal-sense diagnostic on a mirror-symmetric structured mesh (None: not run).
    plateau : (from, to) angles (deg) of the plateau mean.
    tolerances : relative tolerances of the peak and plateau checks.
    """

    meshes: tuple
    opposite_stop: float
    unload: bool
    equal_h: float | None
    equal_stop: float
    symmetric_h: float | None
    plateau: tuple
    peak_rtol: float
    plateau_rtol: float


LEVELS = {
    # a coarse mesh through the snap and into the plateau (30 s on an idle core, a few minutes on a loaded one)
    "quick": Level(meshes=(2.0,), opposite_stop=25.0, unload=False, equal_h=None, equal_stop=0.0,
                   symmetric_h=None, plateau=(20.0, 25.0), peak_rtol=0.20, plateau_rtol=0.10),
    "full": Level(meshes=(2.0, 1.4, 1.0, 0.7), opposite_stop=90.0, unload=True, equal_h=1.4, equal_stop=30.0,
                  symmetric_h=2.0, plateau=(20.0, 90.0), peak_rtol=0.10, plateau_rtol=0.10),
}
QUICK_BUDGET_S = 600.0
MAX_NEWTON = 100  # Newton iterations per continuation step (the snap needs 30-60 on these meshes)
EQUAL_SCHEDULE = dict(start=0.125, max=0.5, grow_after=3, floor=0.002)  # deg per end (spec 4.2)
DROP_FRACTION = 0.2  # a one-step fall of more than this fraction of the peak is a "discrete drop"
EIG_SHIFT = 1e-9  # eigenvalue-search shift relative to mean |diag K| (see solvers.reduced.lowest_eigenvalues)
SCAN_STEP = 0.25  # deg per end between the stability checks of the equal-sense fundamental branch
SMOOTH_ITERATIONS = 8  # a continuation step with more Newton iterations is treated as a jump
FOLD_LEVEL = 0.5  # fold band: centreline kappa_l above FOLD_LEVEL / R
SNAPSHOT_ANGLES = (0.5, 45.0, 90.0)  # Fig. 4.3 (a), (d), (e); (b), (c) are the peak and post-snap states


# ----------------------------------------------------------------------------- reference data
def targets_path() -> Path:
    """Location of ``thesis_targets.json`` (``ddg_shell.references.targets``)."""
    return thesis_targets_path()


def load_targets() -> tuple[dict, dict]:
    """``(ch4_tape_spring, appendix_c_wuest)`` entries of the thesis targets."""
    data = json.loads(targets_path().read_text())
    return data["ch4_tape_spring"], data["appendix_c_wuest"]


def section_of(setup: dict) -> wuest.TapeSection:
    """The tape's cross-section and material from the targets' ``setup`` entry."""
    return wuest.TapeSection(R=setup["R"], alpha=math.radians(setup["alpha_deg"]), t=setup["t"],
                             E=setup["E"], nu=setup["nu"])


# ----------------------------------------------------------------------------- linear solver
def make_solver() -> LinearSolver:
    """The linear solver of a continuation run: PARDISO at every size when installed (it keeps the analysis of
    the fixed sparsity pattern, ``solvers.linear``), else the core default."""
    return get_linear_solver("pardiso" if pardiso_available() else None)


# ----------------------------------------------------------------------------- the tape and its loading
class Tape:
    """Mesh, shell energy and end constraints of the spec 4.2 tape spring.

    Parameters
    ----------
    setup : the targets' ``setup`` dict (L, R, alpha_deg, t, E, nu; mm, N/mm^2).
    h : target edge length (mm).
    sense : "opposite" or "equal".
    structured : as for ``ds.mesh.tape_spring``: True for a single-diagonal grid,
        "alternate" for alternating diagonals, which with an even number of cells
        across is mirror-symmetric about the centreline (a diagnostic; that
        pattern is too stiff in twist, see ``ddg_shell.mesh.generators``).
    """

    def __init__(self, setup: dict, h: float, sense: str, structured: bool | str = False):
        if sense not in ("opposite", "equal"):
            raise ValueError(f"sense must be 'opposite' or 'equal'; got {sense!r}")
        self.setup, self.h, self.sense = setup, h, sense
        self.L, self.R = float(setup["L"]), float(setup["R"])
        self.alpha = math.radians(setup["alpha_deg"])
        self.mesh = ds.mesh.tape_spring(self.L, self.R, self.alpha, h, structured=structured)
        self.shell = ds.ShellEnergy(self.mesh, ds.Material(setup["E"], setup["nu"], setup["t"]))
        X, L = self.mesh.X, self.L
        self.left = ds.band_nodes(self.mesh, lambda P: np.isclose(P[:, 0], -L / 2))  # two rows (default)
        self.right = ds.band_nodes(self.mesh, lambda P: np.isclose(P[:, 0], L / 2))
        self.rot_left = ds.PrescribedRotation(self.mesh, self.left, axis=(0, 1, 0), center=X[self.left].mean(0),
                                              slide=(1, 0, 0))
        self.rot_right = ds.PrescribedRotation(self.mesh, self.right, axis=(0, 1, 0),
                                               center=X[self.right].mean(0), slide=(1, 0, 0))
        self.pin = int(np.argmin(np.hypot(self.mesh.chart[:, 0], self.mesh.chart[:, 1])))
        self.constraints = [self.rot_left, self.rot_right, ds.Clamp(self.mesh, [self.pin], components=(0,))]
        self.sign = 1.0 if sense == "opposite" else -1.0  # rotation of the +x end about +y

    def set_angle(self, theta: float) -> None:
        """Rotate the ends by ``theta`` (radians per end) in this tape's sense."""
        self.rot_right.angle = self.sign * theta
        self.rot_left.angle = -self.sign * theta

    def end_moments(self, x: np.ndarray, res) -> tuple[float, float]:
        """(left, right) reaction moments about y at the band centroids (N mm), positive in the imposed sense."""
        m_left = res.reaction_moment(self.left, x[self.left].mean(axis=0))[1]
        m_right = res.reaction_moment(self.right, x[self.right].mean(axis=0))[1]
        return -self.sign * m_left, self.sign * m_right

    def record(self, x: np.ndarray, res, theta: float) -> dict:
        """Scalars stored per converged step (moments N mm, forces N, energy mJ)."""
        m_left, m_right = self.end_moments(x, res)
        force = res.reactions(self.right).sum(axis=0)
        return dict(theta=math.degrees(theta), M=0.5 * (m_left + m_right), M_left=m_left, M_right=m_right,
                    energy=res.energy, iterations=res.iterations,
                    negative_pivots=-1 if res.negative_pivots is None else res.negative_pivots,
                    shear_z=force[2], lateral_y=force[1], pin_force=float(res.reactions([self.pin])[0, 0]))


# ----------------------------------------------------------------------------- branches
RECORD_KEYS = ("theta", "M", "M_left", "M_right", "energy", "iterations", "negative_pivots", "shear_z",
               "lateral_y", "pin_force")


@dataclass
class Branch:
    """One continuation run: per-step records, outcome and the states kept for pictures.

    ``data[key]`` are (n,) arrays over the converged steps (``RECORD_KEYS``;
    theta in degrees); ``states`` maps a step index to its (N, 3) positions.
    """

    name: str
    h: float
    n_vertices: int
    start: float
    stop: float
    data: dict
    completed: bool
    reason: str
    failed_solves: int
    time: float
    states: dict = field(default_factory=dict)
    x_final: np.ndarray | None = None
    problem: dict = field(default_factory=dict)  # ``checkpoint.fingerprint`` of the run (``branch_problem``)

    @property
    def theta(self) -> np.ndarray:
        return self.data["theta"]

    @property
    def M(self) -> np.ndarray:
        return self.data["M"]

    def save(self, path: Path) -> None:
        """Write the branch to ``path`` (compressed ``.npz``, atomically)."""
        meta = dict(name=self.name, h=self.h, n_vertices=self.n_vertices, start=self.start, stop=self.stop,
                    completed=self.completed, reason=self.reason, failed_solves=self.failed_solves,
                    time=self.time, state_index=sorted(self.states), problem=self.problem)
        arrays = {f"data_{k}": v for k, v in self.data.items()}
        arrays.update({f"state_{i}": x for i, x in self.states.items()})
        if self.x_final is not None:
            arrays["x_final"] = self.x_final
        save_checkpoint(path, arrays, meta, compressed=True)

    @classmethod
    def from_checkpoint(cls, arrays: dict, meta: dict) -> "Branch":
        """The branch in a checkpoint written by ``save`` (``checkpoint.load_checkpoint``'s pair)."""
        data = {k[5:]: v for k, v in arrays.items() if k.startswith("data_")}
        states = {i: arrays[f"state_{i}"] for i in meta.pop("state_index")}
        return cls(data=data, states=states, x_final=arrays.get("x_final"), **meta)


def branch_problem(tape: Tape, start: float, stop: float, schedule: dict, x_init, keep, plain: bool) -> dict:
    """``checkpoint.fingerprint`` of a branch run: the tape at ``start`` (mesh, shell, constraints), the
    range (deg), schedule, initial state, state selection and solver mode."""
    tape.set_angle(math.radians(start))
    return fingerprint(shell=tape.shell, constraints=tape.constraints, x_init=x_init, keep=keep,
                       settings=dict(start=start, stop=stop, schedule=schedule, plain=plain, max_newton=MAX_NEWTON))


class ProgressLog:
    """Writes each converged step to a CSV file (and a line to stdout every ``every`` steps)."""

    def __init__(self, path: Path, label: str, every: int = 10):
        self.path, self.label, self.every, self.count = path, label, every, 0
        path.write_text(",".join(RECORD_KEYS) + "\n")
        self.t0 = time.perf_counter()

    def __call__(self, rec: dict) -> None:
        self.count += 1
        with open(self.path, "a") as handle:
            handle.write(",".join(repr(float(rec[k])) for k in RECORD_KEYS) + "\n")
        if self.count % self.every == 0:
            print(f"  [{self.label}] step {self.count}: theta {rec['theta']:.3f} deg, M {rec['M']:.2f} N mm, "
                  f"{rec['iterations']} its, {time.perf_counter() - self.t0:.0f} s", flush=True)


def run_branch(tape: Tape, name: str, start: float, stop: float, schedule: dict, out: Path,
               x_init=None, keep=None, plain: bool = False) -> Branch:
    """Continue ``theta`` from ``start`` to ``stop`` (deg per end) and return the branch.

    ``schedule``: ``step`` (deg), ``max_step``, ``min_step`` (deg), ``stations``
    (bool), ``grow_after``.  ``keep(theta, M) -> indices`` chooses the states
    stored for pictures (the last state is kept as ``x_final``).  ``plain``:
    solve each step by plain Newton-Raphson (``ds.solve(plain=True)``: full
    steps, no shift; it converges to saddles too) instead of the default
    energy-decreasing iteration.  The converged
    curve is written step by step to ``out/progress_<name>.csv`` and checkpointed after every step to
    ``out/checkpoints/branch_<name>.npz``.  With ``DDG_SHELL_RESUME=1`` a finished branch saved as
    ``out/branch_<name>.npz`` is loaded instead and an interrupted one resumes from its checkpoint, both
    only when saved for this problem (``branch_problem``; another problem's raises ``CheckpointMismatch``
    naming the file).  Otherwise (or with ``DDG_SHELL_RESUME=discard``) the branch is recomputed and both
    files overwritten.
    """
    cache = out / f"branch_{name}.npz"
    checkpoint = out / "checkpoints" / f"branch_{name}.npz"
    problem = branch_problem(tape, start, stop, schedule, x_init, keep, plain)
    resume = "check" if resume_env() == "1" else "discard"
    saved = resume_from(cache, problem, resume)
    if saved is not None:
        print(f"  [{name}] reusing {cache}")
        return Branch.from_checkpoint(*saved)
    log = ProgressLog(out / f"progress_{name}.csv", name)

    def record(x, res, value):
        rec = tape.record(x, res, value)
        log(rec)
        return rec

    print(f"  [{name}] {tape.mesh.n_vertices} vertices, theta {start:g} -> {stop:g} deg", flush=True)
    rad = math.radians
    run = ds.continuation(tape.set_angle, tape.shell, tape.constraints, rad(start), rad(stop),
                          rad(schedule["step"]), x_init=x_init, min_step=rad(schedule["min_step"]),
                          max_step=rad(schedule["max_step"]), grow_after=schedule.get("grow_after", 3),
                          stations=schedule["stations"], record=record, checkpoint=checkpoint, resume=resume,
                          solve_options=dict(linear_solver=make_solver(), max_iter=MAX_NEWTON, plain=plain))
    data = {k: np.array([s.record[k] for s in run.steps], dtype=float) for k in RECORD_KEYS}
    x_final = run.steps[-1].x if run.steps else (tape.mesh.X if x_init is None else x_init)
    reason = run.reason
    if not run.completed:  # the continuation counts in radians; say where it stopped in degrees
        last = data["theta"][-1] if run.steps else start
        reason = (f"no converged step beyond θ = {last:.4f}° per end: {run.reason} "
                  f"(continuation parameter in rad)")
    branch = Branch(name, tape.h, tape.mesh.n_vertices, start, stop, data, run.completed, reason,
                    run.failed_solves, run.time, x_final=x_final, problem=problem)
    if keep is not None and run.steps:
        branch.states = {int(i): run.steps[int(i)].x for i in keep(branch.theta, branch.M)}
    if not run.completed:
        print(f"  [{name}] STOPPED: {reason}", flush=True)
    branch.save(cache)
    remove_checkpoint(checkpoint)  # the finished branch supersedes it
    return branch


def thesis_protocol_branch(tape: Tape, name: str, stop: float, out: Path) -> Branch:
    """Equal sense under the spec's protocol: plain Newton-Raphson, then the default solver where it fails.

    Spec 4.2 marches the adaptive schedule with Newton-Raphson alone (no
    damping, no arc length).  Plain Newton (``run_branch(plain=True)``) keeps
    converging on the symmetric branch after it has become a saddle, up to the
    branch's limit point, where no step down to the schedule's floor converges.
    From that last state the default, energy-decreasing iteration continues on
    the same schedule and falls to the stable, twisted branch: the discrete drop.
    The joined branch carries ``data["plain"]`` (1 for the plain-Newton steps).
    """
    schedule = equal_schedule()
    first = run_branch(tape, f"{name}_plain", 0.0, stop, schedule, out, keep=keep_equal, plain=True)
    first.data["plain"] = np.ones_like(first.theta)
    if first.completed or not len(first.theta):
        return first
    second = run_branch(tape, f"{name}_descent", float(first.theta[-1]), stop, schedule, out,
                        x_init=first.x_final, keep=keep_equal)
    second.data["plain"] = np.zeros_like(second.theta)
    n = len(first.theta)
    data = {k: np.concatenate([first.data[k], second.data[k]]) for k in first.data}
    states = dict(first.states) | {n + i: x for i, x in second.states.items()}
    reason = (f"plain Newton to {first.theta[-1]:.3f}° ({first.reason}); then the default solver: "
              + (second.reason if not second.completed else f"reached {stop:g}°"))
    return Branch(name, tape.h, tape.mesh.n_vertices, 0.0, stop, data, second.completed, reason,
                  first.failed_solves + second.failed_solves, first.time + second.time, states=states,
                  x_final=second.x_final, problem=second.problem)


def opposite_schedule(setup: dict) -> dict:
    """0.5 deg stations (spec), subdivided on failure down to step / 2^10, never skipped."""
    step = float(setup["step_deg_per_end"])
    return dict(step=step, max_step=step, min_step=step / 2**10, stations=True, grow_after=3)


def equal_schedule() -> dict:
    """Spec 4.2 equal-sense schedule; the floor is the last halving of 0.125 deg that is >= ~0.002 deg."""
    s = EQUAL_SCHEDULE
    halvings = math.floor(math.log2(s["start"] / s["floor"]) + 0.5)  # 0.125 / 2^6 = 0.00195 deg
    return dict(step=s["start"], max_step=s["max"], min_step=s["start"] / 2**halvings * (1 - 1e-9),
                stations=False, grow_after=s["grow_after"])


# ----------------------------------------------------------------------------- curve analysis
def peak(branch: Branch) -> tuple[int, float, float]:
    """(index, M, theta) of the largest end moment."""
    i = int(np.argmax(branch.M))
    return i, float(branch.M[i]), float(branch.theta[i])


def drops(branch: Branch, fraction: float = DROP_FRACTION) -> np.ndarray:
    """Indices i where M falls by more than ``fraction`` of the peak from step i to i + 1."""
    return np.nonzero(np.diff(branch.M) < -fraction * peak(branch)[1])[0]


def plateau_mean(branch: Branch, lo: float, hi: float) -> float:
    """Mean end moment over the converged steps with lo <= theta <= hi (deg)."""
    sel = (branch.theta >= lo - 1e-9) & (branch.theta <= hi + 1e-9)
    return float(branch.M[sel].mean()) if sel.any() else float("nan")


def work(branch: Branch, origin: float = 0.0) -> float:
    """``int 2 M dtheta`` (mJ) along the branch from ``origin`` (trapezoidal; theta in radians)."""
    theta = np.radians(np.concatenate([[origin], branch.theta]))
    M = np.concatenate([[0.0 if origin == 0.0 else branch.M[0]], branch.M])
    return float(2.0 * np.trapezoid(M, theta))


def hysteresis(load: Branch, unload: Branch) -> dict:
    """Energy dissipated over the load-unload cycle (mJ), twice the area of the per-end M-theta loop.

    The trapezoidal rule across a snap step does not know where in the step
    the snap happened; ``bounds`` takes it at either end of each step whose
    moment jumps by more than ``DROP_FRACTION`` of the peak.
    """
    w_load = work(load)
    theta_u = np.radians(np.concatenate([[load.theta[-1]], unload.theta]))
    M_u = np.concatenate([[load.M[-1]], unload.M])
    w_unload = float(-2.0 * np.trapezoid(M_u, theta_u))  # work returned while theta decreases
    loop = w_load - w_unload
    slack = 0.0
    for theta, M in ((np.radians(np.concatenate([[0.0], load.theta])), np.concatenate([[0.0], load.M])),
                     (theta_u, M_u)):
        jumps = np.nonzero(np.abs(np.diff(M)) > DROP_FRACTION * load.M.max())[0]
        slack += float(np.sum(np.abs(np.diff(M)[jumps]) * np.abs(np.diff(theta)[jumps])))  # 2 x half a box
    return dict(energy=loop, loading_work=w_load, fraction=loop / w_load, bounds=(loop - slack, loop + slack))


def energy_consistency(branch: Branch) -> float:
    """Largest ``|2 int M dtheta - dE| / |dE|`` over smooth steps (moments vs energy; trapezoidal).

    A step is smooth when M changes by less than 5 % of its maximum and Newton
    needed at most ``SMOOTH_ITERATIONS`` iterations (a step that jumps to a
    new equilibrium dissipates energy and is excluded).
    """
    theta, M, E = np.radians(branch.theta), branch.M, branch.data["energy"]
    dW = 2.0 * 0.5 * (M[1:] + M[:-1]) * np.diff(theta)
    dE = np.diff(E)
    smooth = np.abs(np.diff(M)) < 0.05 * np.abs(M).max()  # no jump of the moment ...
    smooth &= branch.data["iterations"][1:] <= SMOOTH_ITERATIONS  # ... and no search for a new equilibrium
    smooth &= np.abs(dE) > 1e-6 * np.abs(E).max()
    return float(np.max(np.abs(dW[smooth] - dE[smooth]) / np.abs(dE[smooth]))) if smooth.any() else float("nan")


def snap_states(branch: Branch) -> tuple[int, int]:
    """(pre, post) step indices around the largest one-step drop of M."""
    i = int(np.argmin(np.diff(branch.M)))
    return i, i + 1


def nearest_index(branch_theta: np.ndarray, theta: float) -> int:
    return int(np.argmin(np.abs(branch_theta - theta)))


def keep_opposite(theta: np.ndarray, M: np.ndarray) -> list[int]:
    """States of Fig. 4.3: 0.5, peak, post-snap, 45 and 90 deg (those reached)."""
    i_drop = int(np.argmin(np.diff(M))) if len(M) > 1 else 0
    picks = {nearest_index(theta, a) for a in SNAPSHOT_ANGLES if theta[-1] >= a - 1e-9}
    picks |= {int(np.argmax(M)), i_drop, min(i_drop + 1, len(M) - 1)}
    return sorted(picks)


def keep_equal(theta: np.ndarray, M: np.ndarray) -> list[int]:
    """Every state (an equal-sense branch has at most a few hundred steps; Fig. 4.8 picks from them)."""
    return list(range(len(theta)))


def event_pair(branch: Branch) -> tuple[int, int]:
    """(before, after) stored step indices of the equal-sense event (Fig. 4.8): the first discrete drop,
    else the peak, and the first stored state at least 1 deg later (the spec's pairs span 1 deg)."""
    d = drops(branch)
    k = int(d[0]) if d.size else int(np.argmax(branch.M))
    later = [i for i in sorted(branch.states) if i > k and branch.theta[i] >= branch.theta[k] + 1.0 - 1e-9]
    after = later[0] if later else min([i for i in branch.states if i > k], default=k)
    return k, after


# ----------------------------------------------------------------------------- stability of the pre-buckling branch
def stability_scan(tape: Tape, angles) -> list[dict]:
    """Lowest eigenvalue of the reduced Hessian along the fundamental branch, and its mode.

    Solves at each angle (deg per end, increasing, warm-started) and returns
    one dict per angle: ``theta``, ``M`` (N mm), ``eig`` (N/mm, the lowest
    eigenvalue of ``P^T H P``), ``lateral`` (share of ``u_y^2`` in the mode),
    ``twist`` (correlation of the mode's ``u_z`` with the arc coordinate s
    across the section where the mode is largest: +-1 for a rigid twist of
    the section) and ``x_max`` (reference x of the largest mode amplitude).
    A zero crossing of ``eig`` is a bifurcation (or limit) point of the branch.
    """
    from scipy.sparse.linalg import ArpackNoConvergence

    from ddg_shell.solvers.reduced import ReducedProblem, lowest_eigenvalues

    rows, x, solver = [], tape.mesh.X, make_solver()
    chart = tape.mesh.chart
    for theta in angles:
        tape.set_angle(math.radians(theta))
        res = ds.solve(tape.shell, tape.constraints, x_init=x, linear_solver=solver, max_iter=MAX_NEWTON)
        x = res.x
        problem = ReducedProblem(tape.shell, tape.constraints)
        try:
            w, v = lowest_eigenvalues(problem.hessian(problem.unknowns(x)), 2, return_vectors=True,
                                      shift=EIG_SHIFT, tol=1e-8)
        except ArpackNoConvergence:  # eigenvalues cluster at the shift: past the point of interest
            break
        mode = (problem.cmap.P @ v[:, 0]).reshape(-1, 3)
        i_max = int(np.argmax(np.linalg.norm(mode, axis=1)))
        section = np.abs(chart[:, 0] - chart[i_max, 0]) <= tape.h
        rows.append(dict(theta=theta, M=float(np.mean(tape.end_moments(x, res))), eig=float(w[0]),
                         lateral=float(np.sum(mode[:, 1] ** 2) / np.sum(mode**2)),
                         twist=float(np.corrcoef(mode[section, 2], chart[section, 1])[0, 1]),
                         x_max=float(chart[i_max, 0]), converged=res.converged))
        if len(rows) > 1 and (rows[-1]["eig"] <= 0 or rows[-1]["eig"] >= rows[-2]["eig"]):
            break  # past the critical point (on the unstable or on a new branch)
    return rows


def critical_angle(rows: list[dict]) -> float:
    """Angle where the lowest eigenvalue reaches zero, by linear extrapolation of its last two falling values."""
    eig = np.array([r["eig"] for r in rows])
    theta = np.array([r["theta"] for r in rows])
    falling = np.concatenate([[True], np.diff(eig) < 0]) & (eig > 0)
    n = int(np.argmin(falling)) if not falling.all() else len(eig)  # the leading run of falling, positive values
    if n < 2:
        return float("nan")
    a, b = n - 2, n - 1
    return float(theta[b] - eig[b] * (theta[b] - theta[a]) / (eig[b] - eig[a]))


def extrapolate(x, y, at: float) -> float:
    """``y(at)`` on the straight line through the last two points (NaN with fewer, or at NaN)."""
    if len(x) < 2 or not np.isfinite(at):
        return float("nan")
    (x0, x1), (y0, y1) = x[-2:], y[-2:]
    return float(y1 + (y1 - y0) * (at - x1) / (x1 - x0))


# ----------------------------------------------------------------------------- fold geometry
def material_curvatures(tape: Tape, x: np.ndarray) -> np.ndarray:
    """(F, 2) normal curvatures (1/mm) along the chart's x and s directions, spec sign convention.

    From the discrete second fundamental form ``b`` and the metric ``a`` of each
    face (its covariant basis), mapped to the flat chart (x, s), which is
    isometric to the reference: ``B = J^-T b J^-1``, ``G = J^-T a J^-1`` with
    ``J`` the chart edge vectors; ``kappa_d = B_dd / G_dd``.  Sign: the spec's
    Figs. 4.4-4.5 read the rest cross-section as ``-1/R``, the opposite of the
    core's convention (normals towards the arc's centre, curvature positive
    towards the normal), so the core's values are negated.
    """
    mesh, shell = tape.mesh, tape.shell
    c = mesh.chart[mesh.faces]  # (F, 3, 2)
    J = np.stack([c[:, 1] - c[:, 0], c[:, 2] - c[:, 0]], axis=2)  # columns: chart edge vectors
    Jinv = np.linalg.inv(J)

    def to_chart(m3):
        m = np.stack([np.stack([m3[:, 0], m3[:, 1]], 1), np.stack([m3[:, 1], m3[:, 2]], 1)], 1)
        return np.einsum("fai,fab,fbj->fij", Jinv, m, Jinv)

    B, G = to_chart(shell.second_fundamental_form(x)), to_chart(shell.metric(x))
    return -np.stack([B[:, 0, 0] / G[:, 0, 0], B[:, 1, 1] / G[:, 1, 1]], axis=1)


def binned_median(coord: np.ndarray, values: np.ndarray, width: float) -> tuple[np.ndarray, np.ndarray]:
    """Medians of ``values`` in bins of ``width`` along ``coord``: (bin centres, medians), empty bins dropped."""
    k = np.floor(coord / width).astype(int)
    keys = np.unique(k)
    return (keys + 0.5) * width, np.array([np.median(values[k == key]) for key in keys])


def face_chart_range(tape: Tape, column: int) -> tuple[np.ndarray, np.ndarray]:
    """(F,) min and max of a chart coordinate (0: x, 1: s) over each face's vertices."""
    c = tape.mesh.chart[tape.mesh.faces][:, :, column]
    return c.min(axis=1), c.max(axis=1)


@dataclass
class FoldGeometry:
    """Centreline longitudinal and fold-centre transverse curvature profiles (1/mm) and derived figures."""

    x: np.ndarray  # bin centres along the reference centreline (mm)
    kappa_l: np.ndarray
    s: np.ndarray  # bin centres across the width at the fold centre (arc length, mm)
    kappa_t: np.ndarray
    x_centre: float  # fold centre (mm, reference x)
    kappa_l_fold: float  # median kappa_l inside the fold band
    half_width_R: float  # fold half-width in units of R
    kappa_t_centre: float  # median kappa_t over |s/(alpha R)| < 0.2
    kappa_t_edge: float  # mean of the outermost bin medians on the two sides
    principal_centre: tuple  # median principal curvatures at the fold centre (spec sign)
    section: np.ndarray  # (k, 2) deformed cross-section at the fold centre: (lateral, depth) mm
    section_ref: np.ndarray  # (k, 2) the same nodes at rest


def fold_geometry(tape: Tape, x: np.ndarray, bin_width: float = 1.0) -> FoldGeometry:
    """Spec Figs. 4.4-4.5: kappa_l(x) on faces straddling s = 0 and kappa_t(s) on faces straddling the fold centre."""
    kap = material_curvatures(tape, x)
    R, width = tape.R, tape.alpha * tape.R
    s_lo, s_hi = face_chart_range(tape, 1)
    x_lo, x_hi = face_chart_range(tape, 0)
    on_centreline = (s_lo <= 0.0) & (s_hi >= 0.0)
    xc = 0.5 * (x_lo + x_hi)
    xb, kl = binned_median(xc[on_centreline], kap[on_centreline, 0], bin_width)
    band = kl > FOLD_LEVEL / R
    if band.any():
        x_centre = float(np.mean(xb[band]))
        half_width = 0.5 * (xb[band].max() - xb[band].min() + bin_width) / R
        kl_fold = float(np.median(kl[band]))
    else:
        x_centre, half_width, kl_fold = 0.0, 0.0, float("nan")
    across = (x_lo <= x_centre) & (x_hi >= x_centre)
    sc = tape.mesh.chart[tape.mesh.faces][:, :, 1].mean(axis=1)
    sb, kt = binned_median(sc[across], kap[across, 1], max(width / 40, tape.h / 2))
    centre = np.abs(sb / width) < 0.2
    principal = np.sort(-tape.shell.principal_curvatures(x)[across], axis=1)
    section, section_ref = cross_section(tape, x, x_centre)
    return FoldGeometry(xb, kl, sb, kt, x_centre, kl_fold, half_width,
                        float(np.median(kt[centre])) if centre.any() else float("nan"),
                        float(0.5 * (kt[0] + kt[-1])) if len(kt) > 1 else float("nan"),
                        tuple(np.median(principal[np.abs(sc[across] / width) < 0.2], axis=0)),
                        section, section_ref)


def cross_section(tape: Tape, x: np.ndarray, x_centre: float) -> tuple[np.ndarray, np.ndarray]:
    """Nodes within half an edge length of reference ``x_centre``: deformed and rest (lateral, depth) (mm).

    The deformed section is drawn in its own plane: lateral = global y, depth
    along the mean face normal there with its y-part removed, measured from
    the centreline node; the rest section likewise (its depth axis is z).
    """
    mesh = tape.mesh
    nodes = np.nonzero(np.abs(mesh.chart[:, 0] - x_centre) <= 0.5 * tape.h)[0]
    nodes = nodes[np.argsort(mesh.chart[nodes, 1])]
    faces = np.isin(mesh.faces, nodes).any(axis=1)
    normal = mesh.face_normals(x)[faces].mean(axis=0)
    normal[1] = 0.0
    normal /= np.linalg.norm(normal)
    mid = nodes[np.argmin(np.abs(mesh.chart[nodes, 1]))]
    deformed = np.column_stack([x[nodes, 1], (x[nodes] - x[mid]) @ normal])
    rest = np.column_stack([mesh.X[nodes, 1], mesh.X[nodes, 2] - mesh.X[mid, 2]])
    return deformed, rest


def dihedral_change(mesh, x: np.ndarray) -> np.ndarray:
    """(F,) bending strain per face: mean |change of dihedral angle| (rad) over its interior edges (Fig. 4.3)."""
    f, i = np.nonzero(mesh.adjacent_face >= 0)
    g = mesh.adjacent_face[f, i]
    a, b = mesh.faces[f, (i + 1) % 3], mesh.faces[f, (i + 2) % 3]

    def angles(pos):
        n = mesh.face_normals(pos)
        e = pos[b] - pos[a]
        e /= np.linalg.norm(e, axis=1, keepdims=True)
        cross = np.cross(n[f], n[g])
        return np.arctan2(np.einsum("ij,ij->i", cross, e), np.einsum("ij,ij->i", n[f], n[g]))

    change = np.abs(angles(x) - angles(mesh.X))
    total = np.bincount(f, weights=change, minlength=mesh.n_faces)
    count = np.bincount(f, minlength=mesh.n_faces)
    return total / np.maximum(count, 1)


# ----------------------------------------------------------------------------- plots
def _draw_shell(ax, mesh, x, values, vmax, select=None, view=(0.0, -90.0)):
    """Faces of ``x`` projected on a 2D axis (painter's order), coloured by ``values`` in [0, vmax].

    ``view`` = (elevation, azimuth) in degrees, as for matplotlib's 3D axes
    ((0, -90): looking along +y, the x-z side view); ``select``: (F,) bool mask.
    """
    from matplotlib.collections import PolyCollection
    import matplotlib.cm as cm

    elev, azim = np.radians(view)
    towards_viewer = np.array([np.cos(elev) * np.cos(azim), np.cos(elev) * np.sin(azim), np.sin(elev)])
    right = np.array([-np.sin(azim), np.cos(azim), 0.0])
    up = np.cross(towards_viewer, right)
    faces = mesh.faces if select is None else mesh.faces[select]
    vals = values if select is None else values[select]
    tris = x[faces]
    order = np.argsort(tris.mean(axis=1) @ towards_viewer)  # farthest first
    flat = np.stack([tris @ right, tris @ up], axis=-1)[order]
    ax.add_collection(PolyCollection(flat, facecolors=cm.viridis(np.clip(vals[order] / vmax, 0, 1)),
                                     edgecolors="none"))
    ax.autoscale_view()
    ax.set_aspect("equal")
    ax.set_axis_off()


def plot_states(path: Path, tape: Tape, states: list[tuple[str, np.ndarray]], fold_x: float) -> None:
    """Fig. 4.3: side views (top row) and the fold region (bottom row), faces coloured by |d dihedral|."""
    plt = pyplot()
    import matplotlib.cm as cm
    from matplotlib.colors import Normalize

    strains = [dihedral_change(tape.mesh, x) for _, x in states]
    vmax = max(np.percentile(s, 99.5) for s in strains) or 1.0
    n = len(states)
    fig, axs = plt.subplots(2, n, figsize=(3.0 * n, 5.2), squeeze=False,
                            gridspec_kw=dict(height_ratios=(1.3, 1)))
    zoom = np.abs(tape.mesh.chart[tape.mesh.faces][:, :, 0].mean(1) - fold_x) < 4 * tape.R
    for k, ((label, x), strain) in enumerate(zip(states, strains)):
        _draw_shell(axs[0, k], tape.mesh, x, strain, vmax)
        axs[0, k].set_title(label, fontsize=8)
        _draw_shell(axs[1, k], tape.mesh, x, strain, vmax, select=zoom, view=(25.0, -60.0))
    axs[1, 0].set_title(f"fold region, |x - {fold_x:.0f}| < 4R", fontsize=8, loc="left")
    fig.colorbar(cm.ScalarMappable(Normalize(0, vmax), "viridis"), ax=axs.ravel().tolist(), shrink=0.6,
                 label="|Δ dihedral| [rad]")
    write_figure(fig, path, dpi=120)


def plot_moment_rotation(path, load, unload, plateau, refs, title):
    """Fig. 4.2: loading (blue) and unloading (red) branches with plateau and analytical levels."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7, 4.2))
    ax.plot(load.theta, load.M, "b.-", ms=3, lw=1, label="loading")
    if unload is not None:
        ax.plot(unload.theta, unload.M, "r.-", ms=3, lw=1, label="unloading")
    i, Mp, tp = peak(load)
    ax.plot([tp], [Mp], "ko", mfc="none")
    ax.annotate(f"peak {Mp:.0f} N mm at {tp:.1f}°", (tp, Mp), (tp + 5, Mp * 0.9), fontsize=8)
    ax.axhline(plateau, color="b", ls=":", lw=1, label=f"plateau mean {plateau:.1f} N mm")
    for (value, label), style in zip(refs, ("k--", "g-.")):
        ax.axhline(value, color=style[0], ls=style[1:], lw=1, label=label)
    ax.set(xlabel="θ per end [deg]", ylabel="end moment M [N mm]", title=title)
    save_figure(fig, ax, path, legend_fontsize=8)


def plot_mesh_convergence(path, loads: list[Branch], target_peak: float):
    """Fig. 4.6: loading branches for each mesh and the peak against vertex count."""
    plt = pyplot()
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(10, 4), gridspec_kw=dict(width_ratios=(2, 1)))
    for b in loads:
        ax.plot(b.theta, b.M, ".-", ms=2, lw=1, label=f"{b.n_vertices} vertices (h = {b.h:g} mm)")
    ax.set(xlabel="θ per end [deg]", ylabel="M [N mm]", xlim=(0, 30), title="loading branches")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    nv = [b.n_vertices for b in loads]
    bx.semilogx(nv, [peak(b)[1] for b in loads], "o-", label="peak moment")
    bx.set_xticks(nv, [str(n) for n in nv], fontsize=7)  # the vertex counts themselves, no minor labels
    bx.minorticks_off()
    bx.axhline(target_peak, color="k", ls="--", lw=1, label=f"thesis {target_peak:g} N mm")
    bx.set(xlabel="vertices", ylabel="peak M [N mm]", title="peak convergence")
    bx.grid(True, alpha=0.3, which="both")
    bx.legend(fontsize=8)
    fig.tight_layout()
    write_figure(fig, path, dpi=130)


def plot_fold_curvatures(path, fold: FoldGeometry, tape: Tape, post: FoldGeometry | None, theta: float):
    """Figs. 4.4-4.5: kappa_l along the centreline, kappa_t across the fold centre, the flattened section."""
    plt = pyplot()
    R, width = tape.R, tape.alpha * tape.R
    fig, axs = plt.subplots(1, 3, figsize=(14, 3.8))
    axs[0].plot(fold.x / R, fold.kappa_l, "b-", lw=1, label=f"θ = {theta:g}°")
    if post is not None:
        axs[0].plot(post.x / R, post.kappa_l, "g-", lw=0.8, alpha=0.7, label="just after the snap")
    axs[0].axhline(1 / R, color="k", ls="--", lw=1, label="1/R")
    axs[0].set(xlabel="x / R (reference)", ylabel="κ_l [1/mm]", title="centreline κ_l (1-mm bin medians)",
               xlim=(fold.x_centre / R - 6, fold.x_centre / R + 6))
    axs[1].plot(fold.s / width, fold.kappa_t, "b.-", lw=1, label="discrete (bin medians)")
    if np.isfinite(fold.kappa_l_fold):
        s_fine = np.linspace(-width / 2, width / 2, 801)
        axs[1].plot(s_fine / width, wuest.wuest_transverse_curvature(section_of(tape.setup), fold.kappa_l_fold, s_fine),
                    "0.5", lw=0.8, label=f"Wuest at κ_l = {fold.kappa_l_fold:.3f}")
    axs[1].axhline(-1 / R, color="k", ls="--", lw=1, label="rest −1/R")
    axs[1].axvspan(-0.2, 0.2, color="0.9")
    axs[1].set(xlabel="s / (α R)", ylabel="κ_t [1/mm]", title=f"κ_t at the fold centre (x = {fold.x_centre:.1f} mm)")
    axs[2].plot(fold.section[:, 0], fold.section[:, 1], "b-", label="deformed (fold centre)")
    axs[2].plot(fold.section_ref[:, 0], fold.section_ref[:, 1], "k:", label="undeformed arc")
    axs[2].set(xlabel="y [mm]", ylabel="depth [mm]", title="cross-section at the fold centre")
    for ax in axs:
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    write_figure(fig, path, dpi=130)


def plot_equal(path, eq: Branch, default: Branch, scan: list[dict]):
    """Fig. 4.7: the equal-sense response (spec protocol, drops marked; default solver), lowest Hessian eigenvalue."""
    plt = pyplot()
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(11, 4), gridspec_kw=dict(width_ratios=(2, 1)))
    ax.plot(default.theta, default.M, "-", color="0.6", lw=1, label="default solver alone")
    ax.plot(eq.theta, eq.M, "r.-", ms=3, lw=1, label=f"spec protocol ({eq.n_vertices} vertices)")
    saddle = eq.data["negative_pivots"] > 0
    ax.plot(eq.theta[saddle], eq.M[saddle], "kx", ms=4, label="converged to a saddle (negative pivots)")
    for i in drops(eq):
        ax.annotate("", (eq.theta[i + 1], eq.M[i + 1]), (eq.theta[i], eq.M[i]),
                    arrowprops=dict(arrowstyle="->", color="k"))
        ax.annotate(f"drop {eq.M[i]:.0f} → {eq.M[i + 1]:.0f} N mm\nat {eq.theta[i]:.2f}°", (eq.theta[i], eq.M[i]),
                    (eq.theta[i] + 3, eq.M[i] - 20), fontsize=8)
    ax.set(xlabel="θ per end [deg]", ylabel="M [N mm]", title="equal-sense bending")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    if scan:
        bx.plot([r["theta"] for r in scan], [r["eig"] for r in scan], "ko-", ms=3)
        bx.axhline(0, color="k", lw=0.5)
        bx.axvline(critical_angle(scan), color="r", ls=":", lw=1, label=f"zero at {critical_angle(scan):.2f}°")
        bx.set(xlabel="θ per end [deg]", ylabel="lowest eigenvalue of PᵀHP [N/mm]",
               title="fundamental branch stability")
        bx.grid(True, alpha=0.3)
        bx.legend(fontsize=8)
    fig.tight_layout()
    write_figure(fig, path, dpi=130)


def plot_combined(path, opp: Branch, eq: Branch, tape_opp: Tape, tape_eq: Tape):
    """Fig. 4.8: signed theta and M_y of both senses, the two events annotated, before/after shapes below."""
    plt = pyplot()
    fig = plt.figure(figsize=(11, 6.5))
    grid = fig.add_gridspec(2, 4, height_ratios=(2.2, 1))
    ax = fig.add_subplot(grid[0, :])
    sel = opp.theta <= 15
    ax.plot(opp.theta[sel], opp.M[sel], "b.-", ms=3, lw=1, label=f"opposite sense ({opp.n_vertices} vertices)")
    sel = eq.theta <= 15
    ax.plot(-eq.theta[sel], -eq.M[sel], "r.-", ms=3, lw=1, label=f"equal sense ({eq.n_vertices} vertices)")
    i, j = snap_states(opp)
    ax.annotate("snap-through", (opp.theta[i], opp.M[i]), (40, -20), textcoords="offset points",
                arrowprops=dict(arrowstyle="->"), fontsize=8)
    k, k_after = event_pair(eq)
    ax.annotate("flexural-torsional event", (-eq.theta[k], -eq.M[k]), (-40, -40), textcoords="offset points",
                ha="right", arrowprops=dict(arrowstyle="->"), fontsize=8)
    ax.axhline(0, color="k", lw=0.5)
    ax.axvline(0, color="k", lw=0.5)
    ax.set(xlabel="signed θ per end [deg]", ylabel="signed M_y [N mm]")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="upper left")
    pairs = [(f"equal: θ = {eq.theta[k]:.2f}°", tape_eq, eq.states.get(k)),
             (f"equal: θ = {eq.theta[k_after]:.2f}°", tape_eq, eq.states.get(k_after)),
             (f"opposite: θ = {opp.theta[i]:.1f}°", tape_opp, opp.states.get(i)),
             (f"opposite: θ = {opp.theta[j]:.1f}°", tape_opp, opp.states.get(j))]
    for n, (label, tape, x) in enumerate(pairs):
        if x is None:
            continue
        sub = fig.add_subplot(grid[1, n])
        strain = dihedral_change(tape.mesh, x)
        _draw_shell(sub, tape.mesh, x, strain, max(np.percentile(strain, 99.5), 1e-6), view=(25.0, -60.0))
        sub.set_title(label, fontsize=8)
    fig.tight_layout()
    write_figure(fig, path, dpi=120)


def plot_wuest(path, sec: wuest.TapeSection, mx: wuest.MaxwellResult, plateau: float | None):
    """Appendix C: Wuest's M(kappa_l), the Maxwell line and lobes, Calladine, and our plateau."""
    plt = pyplot()
    kappa, M = wuest.wuest_curve(sec)
    kappa, M = kappa[1:], M[1:]  # log axis: leave out kappa = 0
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(kappa * sec.R, M, "k-", lw=1, label="Wuest M(κ_l)")
    k1, _, k3 = mx.kappa
    sel = (kappa >= k1) & (kappa <= k3)
    ax.fill_between(kappa[sel] * sec.R, M[sel], mx.M_star, color="0.8")
    ax.axhline(mx.M_star, color="b", lw=1, label=f"Maxwell M* = {mx.M_star:.2f} N mm")
    ax.axhline(wuest.calladine_opposite(sec), color="g", ls="-.", lw=1,
               label=f"(1+ν)Dα = {wuest.calladine_opposite(sec):.2f} N mm")
    if plateau is not None:
        ax.axhline(plateau, color="r", ls=":", lw=1, label=f"discrete plateau {plateau:.1f} N mm")
    ax.set(xscale="log", xlabel="κ_l R", ylabel="M [N mm]", ylim=(0, 1.1 * mx.peak[1]), xlim=(1e-4, kappa[-1] * sec.R),
           title=f"Wuest, R = {sec.R:g} mm, α = {sec.alpha:.3f} rad (shaded lobes: equal areas)")
    save_figure(fig, ax, path, legend_fontsize=8)


# ----------------------------------------------------------------------------- output helpers
def write_curve(path: Path, branch: Branch) -> None:
    """The branch's per-step records as CSV."""
    cols = [Column(k, k) for k in RECORD_KEYS]
    rows = [{k: float(branch.data[k][i]) for k in RECORD_KEYS} for i in range(len(branch.theta))]
    write_table(rows, cols, path.with_suffix(""))


def write_state_vtu(path: Path, tape: Tape, x: np.ndarray) -> None:
    """VTU of a state: the standard fields (``post.write_state``), bending strain |d dihedral|, curvatures along x, s."""
    kap = material_curvatures(tape, x)
    write_state(path, tape.shell, x, cell_data={"bending_strain": dihedral_change(tape.mesh, x),
                                                "kappa_x": kap[:, 0], "kappa_s": kap[:, 1]})


def _within(measured, reference, rtol) -> bool:
    return bool(np.isfinite(measured) and abs(measured - reference) <= rtol * abs(reference))


# ----------------------------------------------------------------------------- the chapter
def analytical_references(appendix: dict, sec: wuest.TapeSection) -> dict:
    """Calladine's moments and Wuest's Maxwell construction at the spec geometry and at Seffen & Pellegrino's."""
    mx = wuest.maxwell_moment(sec)
    sp_geo = appendix["seffen_pellegrino_geometry"]
    sp_sec = wuest.TapeSection(R=sp_geo["R"], alpha=sp_geo["alpha_rad"], t=sp_geo["t"], E=sec.E, nu=sec.nu)
    return dict(section=sec, maxwell=mx, calladine_opp=wuest.calladine_opposite(sec),
                calladine_eq=wuest.calladine_equal(sec), D=sec.D, sp_maxwell=wuest.maxwell_moment(sp_sec))


def appendix_section(refs: dict, appendix: dict) -> str:
    """Markdown for appendix C: Calladine, Wuest at 1/R and the Maxwell moments against the spec."""
    mx, sp_mx, R = refs["maxwell"], refs["sp_maxwell"], refs["section"].R
    sp_geo = appendix["seffen_pellegrino_geometry"]
    rows = [
        dict(q="D = E t³/(12(1−ν²)) [N mm]", ours=refs["D"], ref=None, src="—"),
        dict(q="(1+ν)Dα, Calladine opposite [N mm]", ours=refs["calladine_opp"], ref=None, src="—"),
        dict(q="(1−ν)Dα, Calladine equal [N mm]", ours=refs["calladine_eq"], ref=None, src="—"),
        dict(q="Wuest M(κ_l = 1/R) [N mm]", ours=mx.M_at_1_over_R, ref=appendix["M_at_kappa_1_over_R_Nmm"],
             src="spec C.1"),
        dict(q="Wuest peak M [N mm] (at κ_l R)", ours=f"{mx.peak[1]:.1f} ({mx.peak[0] * R:.4f})", ref=None, src="—"),
        dict(q="Maxwell M*, spec geometry [N mm]", ours=mx.M_star, ref=appendix["maxwell_M_star_Nmm"],
             src="spec C.1"),
        dict(q=f"Maxwell M*, R = {sp_geo['R']:g}, α = {sp_geo['alpha_rad']:g} rad [N mm]", ours=sp_mx.M_star,
             ref=sp_geo["M_star_Nmm"], src="spec C.1"),
        dict(q="  the same against Seffen & Pellegrino Fig. 16", ours=sp_mx.M_star, ref=sp_geo["their_fig16"],
             src="[SP99] Fig. 16"),
    ]
    for r in rows:
        r["diff"] = relative_error(r["ours"], r["ref"]) * 100 if isinstance(r["ours"], float) and r["ref"] else None
    table = markdown_table(rows, [Column("q", "quantity"), Column("ours", "ours", ".3f"),
                                  Column("ref", "reference", ".3f"), Column("src", "source"),
                                  Column("diff", "diff [%]", "+.2f")])
    return "\n".join([
        "## Appendix C: analytical references (computed, `ddg_shell.references.tape_spring`)", "",
        table, "",
        f"Maxwell crossings κ_l R = {mx.kappa[0] * R:.5f}, {mx.kappa[1] * R:.4f}, {mx.kappa[2] * R:.4f}; "
        f"trough {mx.trough[1]:.2f} N mm at κ_l R = {mx.trough[0] * R:.4f}.", "",
        "The BVP is solved in closed form (even solutions cosh·cos, sinh·sin, scaled against overflow) and "
        "checked against `scipy.integrate.solve_bvp` to 1e-7 in the tests. The pre-peak lobe of the Maxwell "
        "construction is narrow (peak at κ_l ≈ 0.011/R), so M* depends on how finely it is sampled: the sweep "
        "here is uniform in √κ_l with 8001 points and converged to 5 digits (2001 → 32001 points change M* by "
        "< 1e-5 relative), whereas a uniform sweep of 300-600 points up to 3/R gives 27.7-28.1 N mm. Our "
        "converged M* is therefore about 1 % above the spec's 28.0 N mm; the spec's value is consistent with a "
        "coarser discrete search. At Seffen & Pellegrino's geometry the same code gives "
        f"{sp_mx.M_star:.2f} N mm, {relative_error(sp_mx.M_star, sp_geo['their_fig16']) * 100:+.1f} % from their Fig. 16 "
        f"({sp_geo['their_fig16']:g}) and {relative_error(sp_mx.M_star, sp_geo['M_star_Nmm']) * 100:+.1f} % from the "
        f"spec's {sp_geo['M_star_Nmm']:g}.", "",
        "![Wuest](appendix_c_wuest.png)", ""])


def opposite_runs(setup: dict, lv: Level, out: Path) -> list[dict]:
    """Load (and unload) every mesh of the level; one dict per mesh with its tape, branches and timings."""
    results = []
    for h in lv.meshes:
        t0 = time.perf_counter()
        tape = Tape(setup, h, "opposite")
        t_build = time.perf_counter() - t0
        load = run_branch(tape, f"opposite_h{h:g}_load", 0.0, lv.opposite_stop, opposite_schedule(setup), out,
                          keep=keep_opposite)
        unload = None
        if lv.unload and load.completed:
            unload = run_branch(tape, f"opposite_h{h:g}_unload", lv.opposite_stop, 0.0, opposite_schedule(setup),
                                out, x_init=load.x_final, keep=lambda th, M: [len(th) - 1])
        results.append(dict(h=h, tape=tape, load=load, unload=unload, t_build=t_build))
    return results


def mesh_row(r: dict, lv: Level, setup: dict) -> dict:
    load, unload, tape = r["load"], r["unload"], r["tape"]
    _, Mp, tp = peak(load)
    plateau_sel = (load.theta >= lv.plateau[0]) & (load.theta <= lv.plateau[1])
    asym = np.abs(load.data["M_left"] - load.data["M_right"])
    row = dict(h=r["h"], vertices=tape.mesh.n_vertices, dofs=3 * tape.mesh.n_vertices,
               band=len(tape.left), peak=Mp, theta_peak=tp, plateau=plateau_mean(load, *lv.plateau),
               asym_peak=asym[np.argmax(load.M)],
               asym_max=float(max(asym.max(), np.abs(unload.data["M_left"] - unload.data["M_right"]).max()
                                  if unload is not None and len(unload.theta) else 0.0)),
               asym_plateau=float(asym[plateau_sel].max()) if plateau_sel.any() else float("nan"),
               shear=float(np.abs(load.data["shear_z"]).max()),
               steps=len(load.theta) + (len(unload.theta) if unload else 0),
               subdivisions=load.failed_solves + (unload.failed_solves if unload else 0),
               max_its=int(load.data["iterations"].max()),
               saddles=int(np.sum(load.data["negative_pivots"] > 0)
                           + (np.sum(unload.data["negative_pivots"] > 0) if unload else 0)),
               t_load=load.time, t_unload=unload.time if unload else None,
               completed=load.completed and (unload.completed if unload is not None else not lv.unload),
               energy_check=energy_consistency(load),
               pin=float(np.abs(load.data["pin_force"]).max()))
    if unload is not None and unload.completed:
        hy = hysteresis(load, unload)
        row.update(hysteresis=hy["energy"], hyst_lo=hy["bounds"][0], hyst_hi=hy["bounds"][1],
                   work=hy["loading_work"], hyst_fraction=hy["fraction"],
                   back_to_rest=float(np.abs(unload.x_final - tape.mesh.X).max()))
    return row


MESH_COLUMNS = [Column("h", "h [mm]", "g"), Column("vertices", "vertices", "d"), Column("dofs", "DOFs", "d"),
                Column("peak", "peak M [N mm]", ".1f"), Column("theta_peak", "θ_peak [deg]", ".1f"),
                Column("plateau", "plateau [N mm]", ".2f"), Column("hysteresis", "hysteresis [mJ]", ".1f"),
                Column("hyst_fraction", "of loading work", ".2f"),
                Column("asym_peak", "abs(M_L−M_R) at the peak [N mm]", ".2f"),
                Column("asym_plateau", "max abs(M_L−M_R), plateau [N mm]", ".2f"),
                Column("asym_max", "max abs(M_L−M_R), all steps [N mm]", ".2f"),
                Column("shear", "max abs(F_z) [N]", ".3f"), Column("steps", "steps", "d"),
                Column("subdivisions", "subdivided steps", "d"), Column("max_its", "max Newton its", "d"),
                Column("saddles", "converged saddles", "d"),
                Column("energy_check", "max abs(2∫M dθ − ΔE)/ΔE", ".1e"), Column("t_load", "load [s]", ".0f"),
                Column("t_unload", "unload [s]", ".0f")]


def opposite_section(results, lv, setup, ch4, refs, out) -> tuple[str, list[Check], dict]:
    """Figs. 4.2-4.6, the per-mesh table and the opposite-sense checks (on the finest mesh)."""
    rows = [mesh_row(r, lv, setup) for r in results]
    table = write_table(rows, MESH_COLUMNS, out / "opposite_meshes")
    finest = results[-1]
    tape, load, unload = finest["tape"], finest["load"], finest["unload"]
    for r in results:
        write_curve(out / f"curve_opposite_h{r['h']:g}_load.csv", r["load"])
        if r["unload"] is not None:
            write_curve(out / f"curve_opposite_h{r['h']:g}_unload.csv", r["unload"])
    best = rows[-1]
    mx = refs["maxwell"]
    plot_moment_rotation(out / "fig_4_2_moment_rotation.png", load, unload, best["plateau"],
                         [(mx.M_star, f"Wuest Maxwell M* = {mx.M_star:.1f}"),
                          (refs["calladine_opp"], f"(1+ν)Dα = {refs['calladine_opp']:.1f}")],
                         f"opposite sense, {tape.mesh.n_vertices} vertices")
    plot_mesh_convergence(out / "fig_4_6_mesh_convergence.png", [r["load"] for r in results],
                          ch4["opposite_sense"]["peak_moment_Nmm"])
    i_pre, i_post = snap_states(load)
    labels = {nearest_index(load.theta, 0.5): "(a) near reference", int(np.argmax(load.M)): "(b) peak (pre-snap)",
              i_post: "(c) just after the snap"}
    for a, tag in ((45.0, "(d) further folded"), (90.0, "(e) fully folded")):
        if load.theta[-1] >= a - 1e-9:
            labels[nearest_index(load.theta, a)] = tag
    states = [(f"{labels[i]}\nθ = {load.theta[i]:.1f}°, M = {load.M[i]:.0f}", load.states[i])
              for i in sorted(labels) if i in load.states]
    fold = fold_geometry(tape, load.x_final)
    post = fold_geometry(tape, load.states[i_post]) if i_post in load.states else None
    plot_states(out / "fig_4_3_states.png", tape, states, fold.x_centre)
    for k, i in enumerate(sorted(labels)):
        if i in load.states:
            write_state_vtu(out / f"state_{k}_theta{load.theta[i]:.1f}.vtu", tape, load.states[i])
    plot_fold_curvatures(out / "fig_4_4_4_5_fold.png", fold, tape, post, float(load.theta[-1]))
    checks = opposite_checks(best, fold, load, lv, ch4, refs)
    summary = dict(row=best, fold=fold, post=post, load=load, unload=unload, tape=tape)
    text = "\n".join([
        "## Opposite sense (Figs. 4.2-4.6)", "",
        f"Meshes: unstructured gmsh, target edge h; ends clamped over two rows ({best['band']} nodes per band on "
        f"the finest), rotated about y through the band centroid, sliding along x; u_x of vertex {tape.pin} "
        f"(nearest the centre of the mid-length section, reference {np.round(tape.mesh.X[tape.pin], 2).tolist()}) "
        f"fixed to remove the free axial translation (its reaction stays below {best['pin']:.1e} N). "
        f"θ = 0 → {lv.opposite_stop:g}° per end in {setup['step_deg_per_end']}° stations"
        + (" and back." if lv.unload else " (loading only at this level)."), "",
        table, "",
        "M is the mean of the two end moments (the work conjugate of θ; the column 'max abs(2∫M dθ − ΔE)/ΔE' "
        "checks it against the energy on smooth steps; 'converged saddles' counts converged states whose reduced "
        "Hessian has negative pivots). The ends differ by F_z × chord where the tape carries "
        "a vertical shear force F_z; a fold that forms slightly off-centre or asymmetric needs one.", "",
        "![moment-rotation](fig_4_2_moment_rotation.png)", "",
        "![states](fig_4_3_states.png)", "",
        "![mesh convergence](fig_4_6_mesh_convergence.png)", "",
        "### Fold geometry at the last loading state (Figs. 4.4-4.5)", "",
        fold_table(fold, tape, post, ch4, float(load.theta[-1])), "",
        "Curvatures are the normal curvatures of the discrete second fundamental form along the chart "
        "directions x and s (sign as in the spec: rest κ_t = −1/R); 'theory' is 1/R for κ_l, 0 for κ_t at the "
        "centre, Wuest's u''(s) at the measured fold κ_l for the edges (its edge boundary layer, of width "
        f"(Rt)^½/(3(1−ν²))^¼ = {boundary_layer(tape):.2f} mm, is narrower than the elements) and, for the "
        "half-width, the arc θR that turns the section by 2θ at κ_l = 1/R. κ_l(x) is the median over faces "
        "straddling the reference centreline s = 0 in 1-mm bins of reference x, κ_t(s) the median over faces "
        "straddling the fold centre in bins of max(αR/40, h/2). The fold band is where κ_l > "
        f"{FOLD_LEVEL}/R.", "",
        "![fold](fig_4_4_4_5_fold.png)", ""])
    return text, checks, summary


def boundary_layer(tape: Tape) -> float:
    """Width ``1/lam`` (mm) of Wuest's free-edge boundary layer in a fold (``kappa_l = 1/R``)."""
    nu, t = tape.setup["nu"], tape.setup["t"]
    return math.sqrt(tape.R * t) / (3.0 * (1.0 - nu**2)) ** 0.25


def fold_table(fold: FoldGeometry, tape: Tape, post, ch4, theta: float) -> str:
    """Fold geometry at the last loading angle ``theta`` (deg), against the thesis and theory."""
    opp = ch4["opposite_sense"]
    R = tape.R
    rows = [dict(q="κ_l in the fold (median of bins) [1/mm]", ours=fold.kappa_l_fold,
                 thesis=opp["fold_kappa_l_per_mm"],
                 ref=1 / R),
            dict(q="fold half-width / R", ours=fold.half_width_R, thesis=opp["fold_band_abs_x_over_R"],
                 ref=math.radians(theta)),
            dict(q="κ_t at the fold centre, abs(s/(αR)) < 0.2 [1/mm]", ours=fold.kappa_t_centre,
                 thesis=opp["kappa_t_center_per_mm"], ref=0.0),
            dict(q="κ_t at the edges (outermost bins) [1/mm]", ours=fold.kappa_t_edge,
                 thesis=opp["kappa_t_edge_per_mm"], ref=float(np.mean(wuest.wuest_transverse_curvature(
                     section_of(tape.setup), fold.kappa_l_fold, np.abs(fold.s[[0, -1]]))))
                 if np.isfinite(fold.kappa_l_fold) else None),
            dict(q="principal curvatures at the fold centre [1/mm]",
                 ours=f"{fold.principal_centre[0]:.4f}, {fold.principal_centre[1]:.4f}", thesis=None, ref=None),
            dict(q="fold centre x [mm]", ours=fold.x_centre, thesis=None, ref=0.0)]
    if post is not None:
        rows.append(dict(q="κ_l in the fold just after the snap [1/mm]", ours=post.kappa_l_fold, thesis=None,
                         ref=1 / R))
        rows.append(dict(q="fold half-width just after the snap / R", ours=post.half_width_R, thesis=None, ref=None))
    return markdown_table(rows, [Column("q", "quantity"), Column("ours", f"ours (θ = {theta:g}°)", ".4f"),
                                 Column("thesis", "thesis (θ = 90°)", ".4f"), Column("ref", "theory", ".4f")])


def opposite_checks(best, fold, load, lv, ch4, refs) -> list[Check]:
    opp = ch4["opposite_sense"]
    k_fold = 1.0 / refs["section"].R  # the fold curvature of the theory, 1/R
    mx = refs["maxwell"].M_star
    checks = [
        Check("opposite: peak moment", f"within {lv.peak_rtol:.0%} of {opp['peak_moment_Nmm']} N mm",
              f"{best['peak']:.1f} N mm ({relative_error(best['peak'], opp['peak_moment_Nmm']):+.1%})",
              _within(best["peak"], opp["peak_moment_Nmm"], lv.peak_rtol), f"h = {best['h']:g} mm",
              basis="published"),
        Check("opposite: angle of the peak", f"within 2° of {opp['peak_theta_deg']}°",
              f"{best['theta_peak']:.2f}°", abs(best["theta_peak"] - opp["peak_theta_deg"]) <= 2.0, basis="published"),
        Check("opposite: plateau vs Wuest Maxwell", f"mean over {lv.plateau[0]:g}-{lv.plateau[1]:g}° within "
              f"{lv.plateau_rtol:.0%} of M* = {mx:.2f} N mm", f"{best['plateau']:.2f} N mm "
              f"({relative_error(best['plateau'], mx):+.1%})", _within(best["plateau"], mx, lv.plateau_rtol),
              basis="closed form"),
        Check("opposite: every station converged", "no step given up", f"{best['steps']} steps, "
              f"{best['subdivisions']} subdivided", bool(best["completed"]), basis="physics"),
    ]
    if load.theta[-1] >= 90.0 - 1e-9:
        checks += [
            Check("fold: κ_l in the fold", "within 10% of 1/R", f"{fold.kappa_l_fold:.4f} 1/mm "
                  f"({relative_error(fold.kappa_l_fold, k_fold):+.1%})", _within(fold.kappa_l_fold, k_fold, 0.10),
                  basis="closed form"),
            Check("fold: κ_t at the fold centre", "abs(κ_t) < 10% of 1/R", f"{fold.kappa_t_centre:+.4f} 1/mm",
                  bool(abs(fold.kappa_t_centre) < 0.1 * k_fold), basis="closed form"),
        ]
    return checks


def equal_measures(eq: Branch) -> dict:
    """Peak, discrete drops, the moment after the first drop and at 24 deg, and the end of an equal-sense branch."""
    i_peak, Mp, tp = peak(eq)
    d = drops(eq)
    fall = int(np.argmin(np.diff(eq.M))) if len(eq.M) > 1 else 0  # the largest one-step fall of M
    end_theta = float(eq.theta[-1])
    return dict(i_peak=i_peak, peak=Mp, theta_peak=tp, drops=d, fall=fall,
                after_fall=float(eq.M[fall + 1]) if len(eq.M) > 1 else float("nan"),
                after_drop=float(eq.M[d[0] + 1]) if d.size else float("nan"),
                end_theta=end_theta, at24=float(np.interp(24.0, eq.theta, eq.M)) if end_theta >= 24.0 else float("nan"),
                saddles=int(np.sum(eq.data["negative_pivots"] > 0)))


def equal_rows(runs: dict, target: dict) -> list[dict]:
    """Rows of the equal-sense table, one column per run (``runs``: column name -> Branch)."""
    m = {k: equal_measures(b) for k, b in runs.items()}

    def row(q, thesis, value):
        return dict(q=q, thesis=thesis, **{k: value(runs[k], m[k]) for k in runs})

    def first_saddle(b, e):
        neg = b.data["negative_pivots"] > 0
        return f"{e['saddles']}" + (f", first at {b.theta[np.argmax(neg)]:.3f}°" if neg.any() else "")

    return [row("peak moment [N mm]", target["peak_moment_Nmm"], lambda b, e: e["peak"]),
            row("θ at the peak [deg]", target["peak_theta_deg"], lambda b, e: e["theta_peak"]),
            row(f"discrete drops (a one-step fall > {DROP_FRACTION:.0%} of the peak)", 1.0,
                lambda b, e: float(e["drops"].size)),
            row("largest one-step fall: θ from → to [deg]", None,
                lambda b, e: f"{b.theta[e['fall']]:.3f} → {b.theta[e['fall'] + 1]:.3f}"),
            row("  moment before → after it [N mm]", target["post_drop_Nmm"],
                lambda b, e: f"{b.M[e['fall']]:.1f} → {e['after_fall']:.1f}"),
            row("moment at 24° [N mm]", target["moment_at_24deg_Nmm"], lambda b, e: e["at24"]),
            row("end of tracking θ [deg]", 24.0, lambda b, e: e["end_theta"]),
            row("steps / failed (halved) steps", None, lambda b, e: f"{len(b.theta)} / {b.failed_solves}"),
            row("converged states that are saddles (negative pivots > 0)", None, first_saddle),
            row("smallest / largest step [deg]", None,
                lambda b, e: f"{np.diff(b.theta).min():.4f} / {np.diff(b.theta).max():.3f}" if len(b.theta) > 1
                else "—"),
            row("max abs(M_L − M_R) [N mm]", None,
                lambda b, e: float(np.abs(b.data["M_left"] - b.data["M_right"]).max())),
            row("max abs(lateral reaction F_y) [N]", None, lambda b, e: float(np.abs(b.data["lateral_y"]).max())),
            row("run time [s]", None, lambda b, e: b.time)]


def equal_checks(eq: Branch, target: dict) -> list[Check]:
    """The issue's equal-sense acceptance on the spec-protocol branch."""
    e = equal_measures(eq)
    d, fall, Mp = e["drops"], e["fall"], e["peak"]
    return [
        Check("equal: one discrete drop between 2 and 5°", f"exactly one one-step fall > {DROP_FRACTION:.0%} of the "
              "peak, at 2-5°", f"{d.size} such drop(s); largest fall {eq.M[fall] - e['after_fall']:.1f} N mm "
              f"({(eq.M[fall] - e['after_fall']) / Mp:.0%} of the peak) at {eq.theta[fall]:.2f}°",
              bool(d.size == 1 and 2.0 <= eq.theta[d[0]] <= 5.0), basis="published"),
        Check("equal: peak moment", f"within 15% of {target['peak_moment_Nmm']} N mm",
              f"{Mp:.1f} N mm ({relative_error(Mp, target['peak_moment_Nmm']):+.1%}) at {e['theta_peak']:.2f}°",
              _within(Mp, target["peak_moment_Nmm"], 0.15), basis="published"),
        Check("equal: moment after the drop", f"within 20% of {target['post_drop_Nmm']} N mm, just after the first "
              "discrete drop",
              f"{e['after_drop']:.1f} N mm ({relative_error(e['after_drop'], target['post_drop_Nmm']):+.1%})" if d.size
              else f"no discrete drop (after the largest one-step fall: {e['after_fall']:.1f} N mm)",
              _within(e["after_drop"], target["post_drop_Nmm"], 0.20), basis="published"),
        Check("equal: moment at 24°", f"within 20% of {target['moment_at_24deg_Nmm']} N mm",
              f"{e['at24']:.1f} N mm ({relative_error(e['at24'], target['moment_at_24deg_Nmm']):+.1%})"
              if np.isfinite(e["at24"]) else f"not reached (tracking ended at {e['end_theta']:.2f}°)",
              _within(e["at24"], target["moment_at_24deg_Nmm"], 0.20), basis="published"),
        Check("equal: tracked past the drop to 24°", "as far as the solver goes, at least to 24° (the thesis' end)",
              f"ended at {e['end_theta']:.3f}°: {eq.reason}; {eq.failed_solves} failed (halved) steps",
              bool(e["end_theta"] >= 24.0 - 1e-9), basis="published"),
    ]


def equal_section(setup, lv, ch4, out, opp_summary) -> tuple[str, list[Check], Branch]:
    """Figs. 4.7-4.8 and the equal-sense checks; returns the default-solver branch (for the symmetric diagnostic).

    Two runs on one mesh and the spec's schedule: the spec's protocol (plain
    Newton-Raphson, then the default solver from where it fails;
    ``thesis_protocol_branch``), which the checks use, and the default solver
    alone, which leaves the symmetric branch at its stability limit.
    """
    tape = Tape(setup, lv.equal_h, "equal")
    proto = thesis_protocol_branch(tape, f"equal_h{lv.equal_h:g}_protocol", lv.equal_stop, out)
    default = run_branch(tape, f"equal_h{lv.equal_h:g}", 0.0, lv.equal_stop, equal_schedule(), out, keep=keep_equal)
    write_curve(out / f"curve_equal_h{lv.equal_h:g}_protocol.csv", proto)
    write_curve(out / f"curve_equal_h{lv.equal_h:g}.csv", default)
    target = ch4["equal_sense"]
    tp = equal_measures(default)["theta_peak"]
    scan = stability_scan(tape, np.arange(SCAN_STEP, tp + 1.0 + 1e-9, SCAN_STEP))  # stops past the zero
    theta_cr = critical_angle(scan)
    M_cr = extrapolate([r["theta"] for r in scan], [r["M"] for r in scan], theta_cr)
    columns = {"spec protocol": proto, "default solver": default}
    table = markdown_table(equal_rows(columns, target),
                           [Column("q", "quantity")] + [Column(k, k, ".2f") for k in columns]
                           + [Column("thesis", "thesis", ".1f")])
    plot_equal(out / "fig_4_7_equal_sense.png", proto, default, scan)
    if opp_summary is not None:
        plot_combined(out / "fig_4_8_combined.png", opp_summary["load"], proto, opp_summary["tape"], tape)
    for i in sorted(set(event_pair(proto)) | {equal_measures(proto)["i_peak"]}):
        if i in proto.states:
            write_state_vtu(out / f"equal_state_theta{proto.theta[i]:.3f}.vtu", tape, proto.states[i])
    n_plain = int(proto.data["plain"].sum())
    text = "\n".join([
        "## Equal sense (Figs. 4.7-4.8)", "",
        f"Mesh h = {lv.equal_h:g} mm ({tape.mesh.n_vertices} vertices); schedule: {EQUAL_SCHEDULE['start']}° per end, "
        f"doubled after {EQUAL_SCHEDULE['grow_after']} successes up to {EQUAL_SCHEDULE['max']}°, halved on a failed "
        f"Newton solve down to {equal_schedule()['min_step']:.5f}°; no imperfection, no arc length, no damping.", "",
        "**Spec protocol** (the checks): every step solved by plain Newton-Raphson (full steps, no shift, no line "
        "search: `ds.solve(plain=True)`), which converges to the nearest equilibrium whether stable or not. It "
        f"follows the symmetric branch for {n_plain} steps, past its stability limit (states with negative pivots are "
        "saddles), up to the branch's limit point, where no step down to the floor converges; from that last state the "
        "default (energy-decreasing) solver continues on the same schedule and falls to the stable twisted branch in "
        f"one step. Tracking: {proto.reason} ({proto.time:.0f} s).", "",
        "**Default solver** (a diagnostic): the energy-decreasing iteration alone (a shifted Newton step wherever the "
        "Hessian is indefinite) cannot stay on a saddle, so it leaves the symmetric branch at its stability limit, "
        f"at a lower moment and without a discrete drop. Tracking: {default.reason} ({default.time:.0f} s).", "",
        table, "",
        f"Stability of the fundamental (unbuckled) branch: every {SCAN_STEP}° until it turns, the lowest "
        "eigenvalue of the reduced Hessian and its mode (right panel). It falls linearly with θ and reaches "
        f"zero at θ ≈ {theta_cr:.2f}° (M ≈ {M_cr:.0f} N mm, linear extrapolation); the mode is a rigid twist of "
        "the cross-section (u_z antisymmetric across the width, corr(u_z, s) = "
        + (f"{scan[-1]['twist']:+.3f}" if scan else "—") + " at its largest section) with a lateral sway (u_y "
        "share " + (f"{scan[-1]['lateral']:.2f}" if scan else "—") + "), one half-wave along "
        "the tape: the flexural-torsional bifurcation. The thesis' peak (147 N mm at ~3.5°) lies past it, on the "
        "unstable symmetric branch, which is where a plain Newton iteration without imperfections stays.", "",
        "![equal sense](fig_4_7_equal_sense.png)", "",
        "![combined](fig_4_8_combined.png)", ""])
    return text, equal_checks(proto, target), default


def symmetric_branch(setup: dict, h: float, stop: float, out: Path) -> Branch:
    """Equal sense on the mirror-symmetric structured mesh, same schedule (a diagnostic of saddle tracking)."""
    tape = Tape(setup, h, "equal", structured="alternate")
    return run_branch(tape, f"equal_structured_h{h:g}", 0.0, stop, equal_schedule(), out, keep=keep_equal)


def symmetric_section(setup: dict, lv: Level, eq: Branch, out: Path) -> str:
    """The equal-sense run repeated on a structured mesh that is mirror-symmetric about the centreline.

    On such a mesh the loading and the iterates stay symmetric to round-off,
    the gradient has no component along the (antisymmetric) flexural-torsional
    mode, and the shifted Newton iteration converges to the symmetric
    equilibrium even after it has become a saddle (negative pivots > 0), until
    round-off grows enough for the iterates to fall off it.
    """
    sym = symmetric_branch(setup, lv.symmetric_h, lv.equal_stop, out)
    write_curve(out / f"curve_equal_structured_h{lv.symmetric_h:g}.csv", sym)
    mesh = ds.mesh.tape_spring(float(setup["L"]), float(setup["R"]), math.radians(setup["alpha_deg"]),
                               lv.symmetric_h, structured="alternate")
    from scipy.spatial import cKDTree

    gap, image = cKDTree(mesh.X).query(mesh.X * [1.0, -1.0, 1.0])
    faces = {tuple(f) for f in np.sort(mesh.faces, axis=1)}
    mirrored = all(tuple(f) in faces for f in np.sort(image[mesh.faces], axis=1))
    neg = sym.data["negative_pivots"]
    unstable = np.nonzero(neg > 0)[0]
    _, Mp, tp = peak(sym)
    d = drops(sym)
    rows = [dict(q="mesh mirror-symmetric about the centreline (vertices within [mm]; faces onto faces)",
                 ours=f"{gap.max():.1e}; {'yes' if mirrored else 'no'}"),
            dict(q="peak moment [N mm] / θ [deg]", ours=f"{Mp:.1f} / {tp:.2f}"),
            dict(q="first converged state with negative pivots (a saddle): θ [deg]",
                 ours=f"{sym.theta[unstable[0]]:.3f}" if unstable.size else "none"),
            dict(q="converged saddle states (negative pivots > 0)", ours=f"{unstable.size} of {len(sym.theta)}"),
            dict(q="discrete drops: from → to [N mm] at θ [deg]",
                 ours="; ".join(f"{sym.M[i]:.1f} → {sym.M[i + 1]:.1f} at {sym.theta[i]:.3f}" for i in d) or "none"),
            dict(q="moment at 24° [N mm]",
                 ours=f"{np.interp(24.0, sym.theta, sym.M):.1f}" if sym.theta[-1] >= 24 else "not reached"),
            dict(q="tracking", ours=sym.reason), dict(q="run time [s]", ours=f"{sym.time:.0f}")]
    plot_equal_pair(out / "fig_4_7b_equal_symmetric_mesh.png", eq, sym)
    return "\n".join([
        f"### Diagnostic: the default solver on a mirror-symmetric mesh (structured, h = "
        f"{lv.symmetric_h:g} mm, {sym.n_vertices} vertices)", "",
        markdown_table(rows, [Column("q", "quantity"), Column("ours", "value")]), "",
        "What to expect: on a mesh that is mirror-symmetric about the centreline the gradient has no component "
        "along the antisymmetric flexural-torsional mode, so the shifted Newton iteration can keep converging "
        "to the symmetric (fundamental) equilibrium after it has lost stability (converged states with negative "
        "pivots are saddles), until round-off asymmetry grows and one step falls off to the buckled branch in a "
        "single discrete drop, at a larger angle and moment than the stability limit. On the unstructured mesh, "
        "whose asymmetry is of the order of the discretization error, the iterates leave the fundamental branch "
        "at its stability limit. Compare the rows above with the thesis' single drop (147 → 63 N mm at 3.5°). "
        "The alternating-diagonal pattern that makes this mesh mirror-symmetric is also too stiff in twist "
        "(`ddg_shell.mesh.generators`: a clamped plate stays 25-27 % too stiff under refinement), which raises the "
        "moments of this twisting mode further.", "",
        "![equal sense, symmetric mesh](fig_4_7b_equal_symmetric_mesh.png)", ""])


def plot_equal_pair(path, eq: Branch, sym: Branch):
    """The equal-sense curves on the unstructured and on the mirror-symmetric mesh; saddle states marked."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(eq.theta, eq.M, "r.-", ms=3, lw=1, label=f"unstructured ({eq.n_vertices} vertices)")
    ax.plot(sym.theta, sym.M, "m.-", ms=3, lw=1, label=f"structured, mirror-symmetric ({sym.n_vertices} vertices)")
    saddle = sym.data["negative_pivots"] > 0
    ax.plot(sym.theta[saddle], sym.M[saddle], "kx", ms=5, label="converged to a saddle (negative pivots)")
    ax.set(xlabel="θ per end [deg]", ylabel="M [N mm]", title="equal sense: effect of mesh symmetry")
    save_figure(fig, ax, path, legend_fontsize=8)


def table_4_1(summary, refs, ch4) -> str:
    row = summary["row"]
    r, o = ch4["references"], ch4["opposite_sense"]
    mx = refs["maxwell"].M_star
    lines = [
        dict(q="Plateau M*", ref=r["wuest_maxwell_Nmm"], src="Wuest (Maxwell), spec value", thesis=o["plateau_Nmm"],
             ours=row["plateau"]),
        dict(q="Plateau M*", ref=mx, src="Wuest (Maxwell), computed here", thesis=o["plateau_Nmm"],
             ours=row["plateau"]),
        dict(q="Plateau M*", ref=refs["calladine_opp"],
             src=f"Calladine (1+ν)Dα, computed here (spec {r['calladine_(1+nu)D_alpha_Nmm']:g})",
             thesis=o["plateau_Nmm"], ours=row["plateau"]),
        dict(q="Peak M_max", ref=r["canales_fea_peak_Nmm"], src="Canales Fig. 3.3 (FEA)",
             thesis=o["peak_moment_Nmm"], ours=row["peak"]),
        dict(q="θ at peak [deg]", ref=r["canales_fea_peak_theta_deg"], src="Canales Fig. 3.3",
             thesis=o["peak_theta_deg"], ours=row["theta_peak"]),
    ]
    if "hysteresis" in row:
        lines.append(dict(q="Hysteresis energy [mJ]", ref=None, src="—", thesis=o["hysteresis_energy_mJ"],
                          ours=row["hysteresis"]))
    for line in lines:
        line["d_ref"] = relative_error(line["ours"], line["ref"]) * 100 if line["ref"] else None
        line["d_thesis"] = relative_error(line["ours"], line["thesis"]) * 100
    return markdown_table(lines, [Column("q", "quantity"), Column("ref", "reference", ".2f"), Column("src", "source"),
                                  Column("thesis", "thesis computed", ".1f"), Column("ours", "ours", ".2f"),
                                  Column("d_ref", "ours vs ref [%]", "+.1f"),
                                  Column("d_thesis", "ours vs thesis [%]", "+.1f")])


def run(level: str = "quick", out_dir: Path = Path("reports")) -> SuiteResult:
    """Run the chapter-4 validation at ``level`` and write ``out_dir/ch4``; truthy when all checks pass."""
    lv = level_settings(LEVELS, level)
    t_start = time.perf_counter()
    out = Path(out_dir) / "ch4"
    out.mkdir(parents=True, exist_ok=True)
    ch4, appendix = load_targets()
    setup = ch4["setup"]
    sec = section_of(setup)
    refs = analytical_references(appendix, sec)
    sections = [appendix_section(refs, appendix)]
    results = opposite_runs(setup, lv, out)
    text, checks, summary = opposite_section(results, lv, setup, ch4, refs, out)
    plot_wuest(out / "appendix_c_wuest.png", sec, refs["maxwell"], summary["row"]["plateau"])
    sections.insert(0, "## Table 4.1 (finest mesh: h = {h:g} mm, {v} vertices)\n\n".format(
        h=summary["row"]["h"], v=summary["row"]["vertices"]) + table_4_1(summary, refs, ch4) + "\n")
    sections.insert(1, text)
    if lv.equal_h is not None:
        eq_text, eq_checks, eq = equal_section(setup, lv, ch4, out, summary)
        sections.append(eq_text)
        checks += eq_checks
        if lv.symmetric_h is not None:
            sections.append(symmetric_section(setup, lv, eq, out))
    elapsed = time.perf_counter() - t_start
    if level == "quick":
        checks.append(Check("quick level run time", f"< {QUICK_BUDGET_S:.0f} s", f"{elapsed:.0f} s",
                            elapsed < QUICK_BUDGET_S, basis="budget"))
    write_report(out, level, elapsed, checks, sections)
    for c in checks:
        print(f"  {c.verdict:4s}  {c.name}: {c.measured} ({c.criterion})")
    return SuiteResult("ch4", checks, elapsed, out / "report.md")


def write_report(out: Path, level: str, elapsed: float, checks: list[Check], sections: list[str]) -> None:
    header = [
        f"# Chapter 4: tape spring under end rotation (level `{level}`)", "",
        f"Run time {elapsed:.0f} s on this machine"
        + (" (DDG_SHELL_RESUME=1: saved branches were reused; each branch's own wall time is in the tables)"
           if os.environ.get("DDG_SHELL_RESUME") == "1" else "")
        + f" (OMP/MKL/NUMBA threads = "
        f"{os.environ.get('OMP_NUM_THREADS', 'default')}/{os.environ.get('MKL_NUM_THREADS', 'default')}/"
        f"{os.environ.get('NUMBA_NUM_THREADS', 'default')}; 15-minute load average at the end "
        f"{os.getloadavg()[2]:.1f} on {os.cpu_count()} cores: wall times are those of a shared machine). "
        "Curves: `curve_*.csv`; shapes: `*.vtu` "
        "(cell data `bending_strain` = |Δ dihedral|, `kappa_x`, `kappa_s`).", "",
        "## Acceptance checks", "", checks_table(checks), ""]
    atomic_write_text(out / "report.md", "\n".join(header + sections))


# ----------------------------------------------------------------------------- one branch from the command line
def main(argv=None) -> int:
    """``python -m ddg_shell.validation.ch4_tape_spring branch {opposite,equal} H --out DIR``: compute one mesh's branches.

    Saves ``DIR/ch4/branch_*.npz`` exactly as ``run`` would (opposite: load to
    90° and unload; equal: the full-level range), so that a later
    ``DDG_SHELL_RESUME=1 ddg-shell validate ch4 --level full`` reuses them.
    """
    parser = argparse.ArgumentParser(prog="ch4_tape_spring.py")
    sub = parser.add_subparsers(dest="command", required=True)
    br = sub.add_parser("branch")
    br.add_argument("sense", choices=("opposite", "equal", "symmetric"))
    br.add_argument("h", type=float)
    br.add_argument("--out", default="reports")
    br.add_argument("--level", default="full", choices=sorted(LEVELS))
    args = parser.parse_args(argv)
    lv = LEVELS[args.level]
    out = Path(args.out) / "ch4"
    out.mkdir(parents=True, exist_ok=True)
    setup = load_targets()[0]["setup"]
    if args.sense == "opposite":
        opposite_runs(setup, Level(meshes=(args.h,), opposite_stop=lv.opposite_stop, unload=lv.unload, equal_h=None,
                                   equal_stop=0.0, symmetric_h=None, plateau=lv.plateau, peak_rtol=lv.peak_rtol,
                                   plateau_rtol=lv.plateau_rtol), out)
    elif args.sense == "equal":
        tape = Tape(setup, args.h, "equal")
        thesis_protocol_branch(tape, f"equal_h{args.h:g}_protocol", lv.equal_stop, out)
        run_branch(tape, f"equal_h{args.h:g}", 0.0, lv.equal_stop, equal_schedule(), out, keep=keep_equal)
    else:
        symmetric_branch(setup, args.h, lv.equal_stop, out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
