"""The (V_f, d, |M|max) sweep of spec 5.4 as independent Dask tasks, resumable per cell.

Each cell is one optimization (``run_cell``) writing ``ROOT/<cell id>/``:
``record.jsonl``, ``state.npz`` and ``progress.log`` while it runs (``mma.optimize`` resumes from
them) and ``result.json`` + ``design.npz`` when done, all atomically; a cell whose
``result.json`` exists is not run again.  A finished cell is keyed on a
fingerprint of its whole ``CellSpec`` (V_f, d, bound, mesh size, geometry,
optimizer settings, filter kind and radius, bounds, exponent): a root reused with
another spec raises ``CheckpointMismatch`` naming the file instead of
handing back another problem's design (``DDG_SHELL_RESUME=discard``
recomputes); the solid-tape fold is keyed on the geometry and mesh size.  ``run_sweep`` runs the unconstrained
cells first and then the moment-constrained cells whose bound lies below the
unconstrained baseline of their (V_f, d) (spec Table 5.2: a bound above the
baseline is *inactive* and not run); a constrained cell whose optimizer ends
without a design meeting the bound (or loses an equilibrium) is *infeasible*.

Dask: ``dask.distributed`` on a ``LocalCluster`` (``n_workers`` processes, one
thread each) by default, or on a running scheduler given by its address.
An unconstrained cell starts from the uniform design and the folded
equilibrium of the solid tape (computed once per mesh and stored in
``ROOT/fold_<mesh>.npz``).  Constrained cells of one (V_f, d) run as one chain
(one Dask task) in order of decreasing bound, each starting from the design
and equilibria of the nearest looser bound already finished (the
unconstrained optimum first; ``start_from_baseline``): from a uniform start
CCSA first removed material down to V ~ 0.83 to cut the moment and then
recovered compliance only slowly (V_f 0.9, d 1, |M| <= 9 at h = 2 mm ended at
C = 0.510 mJ after 80 evaluations).
"""

from __future__ import annotations

import json
import os
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from ..checkpoint import (atomic_write_text, check_fingerprint, discard_requested, fingerprint, load_checkpoint,
                          load_npz, read_json, resume_from, save_checkpoint, save_npz)
from ..errors import optional_import
from .design import DesignField
from .mma import MMASettings, optimize
from .problem import StateError, TwoStateProblem
from .tape import TapeBoom, TapeGeometry

MOMENT_TOL = 1e-3  # relative slack on |M| <= |M|max for a design to count as feasible


@dataclass(frozen=True)
class CellSpec:
    """One optimization: volume fraction, design region, moment bound (None = unconstrained) and mesh."""

    Vf: float
    d: float
    moment_max: float | None = None
    h: float = 2.0
    geometry: TapeGeometry = field(default_factory=TapeGeometry)
    settings: MMASettings = field(default_factory=MMASettings)
    radius: float | None = None
    rho_min: float = 1e-2
    penal: float = 1.0
    start_from_baseline: bool = True
    filter: str = "cone"

    @property
    def key(self) -> str:
        bound = "inf" if self.moment_max is None else f"{self.moment_max:g}"
        return f"vf{self.Vf:.2f}_d{self.d:.2f}_M{bound}_h{self.h:g}{self.key_suffix}"

    @property
    def key_suffix(self) -> str:
        """``""`` for the cone filter, ``"_<filter>"`` otherwise (the filter is part of the cell's name)."""
        return "" if self.filter == "cone" else f"_{self.filter}"

    def unconstrained(self) -> "CellSpec":
        return replace(self, moment_max=None)


def mesh_key(spec: CellSpec) -> str:
    g = spec.geometry
    return f"h{spec.h:g}_L{g.L:g}_fold{g.fold_deg:g}"


def build(spec: CellSpec) -> TwoStateProblem:
    """Boom, design field and two-state problem of a cell."""
    boom = TapeBoom(spec.geometry, spec.h)
    design = DesignField(boom.mesh, spec.d, radius=spec.radius, rho_min=spec.rho_min, penal=spec.penal,
                         filter=spec.filter)
    return TwoStateProblem(boom, design)


def fold_problem(spec: CellSpec) -> dict:
    """``checkpoint.fingerprint`` of the solid-tape fold of ``spec``'s mesh (geometry and mesh size)."""
    return fingerprint(geometry=spec.geometry, h=spec.h)


def solid_fold(spec: CellSpec, root: Path) -> Path:
    """Folded equilibrium of the solid tape on the cell's mesh (computed once, stored under ``root``)."""
    path = Path(root) / f"fold_{mesh_key(spec)}.npz"
    if resume_from(path, fold_problem(spec)) is None:
        problem = build(spec)
        t0 = time.perf_counter()
        problem.fold_from_flat()
        save_checkpoint(path, dict(x=problem.x2), dict(problem=fold_problem(spec), time=time.perf_counter() - t0))
    return path


def cell_problem(spec: CellSpec) -> dict:
    """``checkpoint.fingerprint`` of a cell: every field of its spec."""
    return fingerprint(spec=spec)


def _start_design(spec: CellSpec, root: Path) -> Path | None:
    """``design.npz`` of the finished cell of the same (V_f, d, h, filter) with the nearest looser bound, or None."""
    best, best_bound = None, np.inf
    for path in root.glob(f"vf{spec.Vf:.2f}_d{spec.d:.2f}_M*_h{spec.h:g}{spec.key_suffix}/result.json"):
        r = read_json(path)
        bound = np.inf if r.get("moment_max") is None else r["moment_max"]
        design = path.parent / "design.npz"
        if r.get("status") == "ok" and bound > spec.moment_max and design.exists() and bound <= best_bound:
            if bound < best_bound or best is None:
                best, best_bound = design, bound
    return best


def run_chain(specs: list, root, fold_path=None) -> list[dict]:
    """Run constrained cells of one (V_f, d, h) in order of decreasing bound, each from the previous design."""
    return [run_cell(s, root, fold_path) for s in sorted(specs, key=lambda s: -s.moment_max)]


def run_cell(spec: CellSpec, root, fold_path=None, threads: int = 1, start=None) -> dict:
    """Optimize one cell (resuming its record) and return its result dict (also ``root/<key>/result.json``).

    ``start``: a ``design.npz`` (another cell's: design and both equilibria) to start from instead of the
    uniform design or the nearest looser bound; recorded in the result as ``start``.
    """
    for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
        os.environ.setdefault(var, str(threads))
    out = Path(root) / spec.key
    done = out / "result.json"
    discard = discard_requested()
    if done.exists() and not discard:
        result = read_json(done)
        check_fingerprint(done, result.get("problem"), cell_problem(spec))
        return result
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    problem = build(spec)
    xi_init = None
    if start is None and spec.moment_max is not None and spec.start_from_baseline:
        start = _start_design(spec, Path(root))
    if start is not None:
        f = load_npz(start)  # continue from the nearest looser bound's design (or the unconstrained one)
        xi_init = f["xi"]
        problem.warm_start(f["x_deployed"], f["x_folded"], xi_init)
    elif fold_path is not None and Path(fold_path).exists():
        problem.warm_start(x_folded=load_checkpoint(fold_path)[0]["x"])
    log = out / "progress.log"

    def progress(line: str) -> None:
        with open(log, "a") as handle:
            handle.write(line + "\n")

    try:
        res = optimize(problem, spec.Vf, spec.moment_max, spec.settings, out_dir=out, progress=progress,
                       xi_init=xi_init, resume="discard" if discard else "check")
    except StateError as err:
        res = None
        reason = f"equilibrium lost: {err}"
    result = dict(key=spec.key, Vf=spec.Vf, d=spec.d, moment_max=spec.moment_max, h=spec.h,
                  vertices=problem.boom.mesh.n_vertices, design_variables=problem.design.n,
                  radius=problem.design.radius, penal=spec.penal, rho_min=spec.rho_min, problem=cell_problem(spec),
                  start=None if start is None else str(start))
    if res is None:
        result.update(status="infeasible", reason=reason, C=None, M=None, volume=None, evaluations=0)
    else:
        ok = res.feasible and (spec.moment_max is None or res.M <= spec.moment_max * (1 + MOMENT_TOL))
        result.update(status="ok" if ok else "infeasible", reason=res.reason, C=res.C, M=res.M, volume=res.volume,
                      total_volume=problem.design.total_volume_fraction(res.xi), evaluations=res.evaluations,
                      optimizer_time=res.time, beta=res.beta)
        save_npz(out / "design.npz", dict(xi=res.xi, rho=problem.design.densities(res.xi),
                                          x_deployed=res.x_deployed, x_folded=res.x_folded), compressed=True)
    result["time"] = time.perf_counter() - t0
    atomic_write_text(done, json.dumps(result, indent=1))
    return result


def constrained_status(spec: CellSpec, baseline: dict) -> str | None:
    """'inactive' when the bound is not below the unconstrained baseline moment, None when the cell must run."""
    if baseline.get("status") != "ok" or baseline.get("M") is None:
        return None
    return "inactive" if spec.moment_max >= baseline["M"] else None


def _report(progress, r: dict) -> None:
    if progress:
        progress(f"  cell {r['key']}: {r['status']}, C {r.get('C')}, |M| {r.get('M')}, {r.get('time', 0):.0f} s")


def run_sweep(cells, root, scheduler: str | None = None, n_workers: int = 2, progress=print,
              eager: bool = False, starts: dict | None = None) -> list[dict]:
    """Run ``cells`` (CellSpecs) through Dask; returns one result dict per cell (inactive cells included).

    The unconstrained baseline of every constrained cell's (V_f, d) is added
    to the run when missing.  ``scheduler``: address of a running
    ``dask.distributed`` scheduler; default a ``LocalCluster`` with
    ``n_workers`` single-threaded worker processes.  ``eager``: submit the
    constrained cells together with their baselines (use spare workers; a
    cell found inactive afterwards keeps its result but is reported inactive)
    instead of after them.  ``starts``: {cell key: design.npz} starts of unconstrained cells (``run_cell``'s
    ``start``; e.g. the optimum of the same cell at another interpolation exponent).
    """
    distributed = optional_import("dask.distributed", "topopt", "the parallel topology sweep (run_sweep)")
    Client, LocalCluster = distributed.Client, distributed.LocalCluster

    root = Path(root)
    root.mkdir(parents=True, exist_ok=True)
    cells = list(cells)
    base_specs = {}
    for c in cells:
        base_specs.setdefault(c.unconstrained(), None)
    cluster = None
    if scheduler is None:
        cluster = LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True,
                               dashboard_address=None)
        client = Client(cluster)
    else:
        client = Client(scheduler)
    try:
        folds = {}
        for spec in base_specs:
            folds.setdefault(mesh_key(spec), spec)
        fold_futures = {k: client.submit(solid_fold, s, root, pure=False) for k, s in folds.items()}
        fold_paths = {k: f.result() for k, f in fold_futures.items()}
        base_list = list(base_specs)
        constrained = [c for c in cells if c.moment_max is not None]
        early = constrained if eager else []
        first = base_list + early
        starts = starts or {}
        futures = client.map(run_cell, first, [root] * len(first), [fold_paths[mesh_key(s)] for s in first],
                             [1] * len(first), [starts.get(s.key) for s in first], pure=False)
        done = {}
        for spec, fut in zip(first, futures):
            done[spec] = fut.result()
            _report(progress, done[spec])
        results = {}
        to_run = []
        for c in cells:
            if c.moment_max is None:
                results[c] = done[c]
                continue
            status = constrained_status(c, done[c.unconstrained()])
            if status == "inactive":
                results[c] = dict(done.get(c, {}), key=c.key, Vf=c.Vf, d=c.d, moment_max=c.moment_max, h=c.h,
                                  status="inactive", reason="bound above the unconstrained baseline |M|")
                results[c].setdefault("time", 0.0)
            elif c in done:
                results[c] = done[c]
            else:
                to_run.append(c)
        chains: dict = {}
        for c in to_run:  # one task per (V_f, d, h): bounds tighten along the chain
            chains.setdefault((c.Vf, c.d, c.h), []).append(c)
        groups = list(chains.values())
        futures = client.map(run_chain, groups, [root] * len(groups), [fold_paths[mesh_key(g[0])] for g in groups],
                             pure=False)
        for group, fut in zip(groups, futures):
            for r in fut.result():
                results[next(c for c in group if c.key == r["key"])] = r
                _report(progress, r)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    return [results[c] for c in cells]


def table_cells(Vfs, ds, bounds=(None,), **common) -> list[CellSpec]:
    """The grid of cells ``Vf x d x bounds`` with shared settings (``h``, ``geometry``, ...)."""
    return [CellSpec(Vf=v, d=d, moment_max=b, **common) for b in bounds for v in Vfs for d in ds]

