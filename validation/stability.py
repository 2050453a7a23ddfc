"""Numerical stability on stiff and extreme cases (issue 8): ``ddg-shell validate stability``.

Every case reports: converged, Newton iterations, error against its reference,
the reduced Hessian's condition number (Lanczos estimates of its extreme
eigenvalues), the linear solver's relative residual, and wall time.  The
report lands in ``OUT/stability/report.md`` (+ ``table.csv``).

Cases
-----
* stiff: cantilever and clamped plate with t/L = 1e-2 ... 1e-5 (loads scaled
  with t^3 so the deflection stays the same fraction of the length);
* Poisson: the clamped plate at nu = 0, 0.3, 0.45, 0.49, 0.499;
* modulus: the cantilever with E = 1 ... 1e12 and P scaled with E (results
  must agree up to scaling: the spread of w / w_ref is reported);
* rest curvature: a strip rolled to radius rho = 1e-2 ... 1e4 x its length,
  unrolled by an isometric change of radius (imposed positions: bending
  energy vs D/2 (1/rho' - 1/rho)^2 area) and solved under a pure end moment;
* extreme: a strip end rotated through a full turn (moment vs E I theta / L_eff,
  exact for the elastica), a clamped disc crumpled by a large centre load, and a
  clamped cap pushed through eversion by displacement control, with fold-over
  detection (adjacent face normals more than 90 deg apart).
"""

from __future__ import annotations

import csv
import io
import time
from pathlib import Path

import numpy as np
import scipy.sparse.linalg as spla

import ddg_shell as ds
from ddg_shell.checkpoint import atomic_write_text
from ddg_shell.post import Check, SuiteResult
from ddg_shell.problems import cantilever, clamped_plate, tip_deflection
from ddg_shell.solvers import ReducedProblem, lowest_eigenvalues

# mesh sizes per level: cantilever strip, plate disc, rest-curvature strip divisions, full-turn strip, cap
SIZES = {
    "test": dict(strip=0.5, disc=0.2, arc=20, turn=0.5, cap=2.0),
    "quick": dict(strip=0.25, disc=0.1, arc=40, turn=0.25, cap=1.0),
    "full": dict(strip=0.0625, disc=0.025, arc=80, turn=0.125, cap=0.5),
}
COLUMNS = ["group", "case", "converged", "iterations", "rel_error", "condition", "lin_residual", "time_s", "note"]


class _Summary:
    """The fields of a SolveResult that a continuation row reports."""

    def __init__(self, converged, iterations, time_s, linear_residual):
        self.converged, self.iterations, self.time, self.linear_residual = converged, iterations, time_s, linear_residual


def condition_number(forms, constraints, x) -> float:
    """lambda_max / lambda_min of the reduced Hessian at x (Lanczos; inf if not positive definite)."""
    problem = ReducedProblem(forms, constraints)
    K = problem.hessian(problem.unknowns(x))
    lam_max = float(spla.eigsh(K, k=1, which="LA", return_eigenvectors=False, tol=1e-4)[0])
    lam_min = float(lowest_eigenvalues(K, 1)[0])
    return lam_max / lam_min if lam_min > 0 else np.inf


def fold_overs(shell: ds.ShellEnergy, x) -> int:
    """Number of interior edges whose two face normals are more than 90 degrees apart."""
    return len(shell.folded_edges(x))


def _row(group, case, result, rel_error, condition=np.nan, note=""):
    return dict(group=group, case=case, converged=bool(result.converged), iterations=int(result.iterations),
                rel_error=float(rel_error), condition=float(condition), lin_residual=float(result.linear_residual),
                time_s=float(result.time), note=note)


def _solve_by_load_steps(problem, n_steps):
    """Continuation in the load factor 0 -> 1 in ``n_steps`` equal steps; a summary of the run."""
    load = problem.forms.find(ds.NodalLoad)
    base = load.forces.copy()

    def set_factor(f):
        load.forces = base * f

    run = ds.continuation(set_factor, problem.forms, problem.constraints, 0.0, 1.0, step=1.0 / n_steps,
                          min_step=1.0 / n_steps / 16)
    last = run.steps[-1].result if run.steps else None
    summary = _Summary(run.completed, sum(s.result.iterations for s in run.steps), run.time,
                       last.linear_residual if last else np.nan)
    x = run.final_state if run.steps else problem.mesh.X
    return summary, x, run


def _solve_benchmark(problem, group, case, load_steps=1):
    """Solve (directly, or by load continuation when ``load_steps`` > 1) and compare with the reference."""
    if load_steps == 1:
        result = problem.solve()
        x, note = result.x, result.reason
    else:
        result, x, run = _solve_by_load_steps(problem, load_steps)
        note = f"{load_steps} load steps, {run.failed_solves} halvings; {run.reason}"
    ratio = tip_deflection(problem, x) / problem.reference
    cond = condition_number(problem.forms, problem.constraints, x) if result.converged else np.nan
    return _row(group, case, result, abs(ratio - 1), cond, f"w/w_ref = {ratio:.5f}; {note}"), ratio


def stiff_cases(level):
    h_strip, h_disc = SIZES[level]["strip"], SIZES[level]["disc"]
    rows = []
    for t_over_L in (1e-2, 1e-3, 1e-4, 1e-5):
        t = 10.0 * t_over_L
        # a single Newton solve from the flat strip, then (where it fails) load continuation
        rows.append(_solve_benchmark(cantilever(h_strip, t=t, P=0.1 * (t / 0.1) ** 3), "thin",
                                     f"cantilever t/L={t_over_L:g}")[0])
        if not rows[-1]["converged"]:
            rows.append(_solve_benchmark(cantilever(h_strip, t=t, P=0.1 * (t / 0.1) ** 3), "thin",
                                         f"cantilever t/L={t_over_L:g} (load steps)", load_steps=10)[0])
        t = 2.0 * t_over_L
        p = clamped_plate(h_disc, t=t, P=1e-4 * (t / 0.01) ** 3)
        rows.append(_solve_benchmark(p, "thin", f"plate t/(2R)={t_over_L:g}")[0])
    return rows


def poisson_cases(level):
    h_disc = SIZES[level]["disc"]
    return [_solve_benchmark(clamped_plate(h_disc, nu=nu), "poisson", f"plate nu={nu}")[0]
            for nu in (0.0, 0.3, 0.45, 0.49, 0.499)]


def modulus_cases(level):
    h_strip = SIZES[level]["strip"]
    rows, ratios = [], []
    for E in (1.0, 1e3, 1.2e6, 1e9, 1e12):
        row, ratio = _solve_benchmark(cantilever(h_strip, E=E, P=0.1 * E / 1.2e6), "modulus",
                                      f"cantilever E={E:g}")
        rows.append(row)
        ratios.append(ratio)
    spread = (max(ratios) - min(ratios)) / np.mean(ratios)
    for row in rows:
        row["note"] += f"; spread over E {spread:.1e}"
    return rows, spread


def _arc_strip(mesh: ds.ShellMesh, rho: float) -> np.ndarray:
    """Isometric image of the flat strip (x, y) on a cylinder of radius rho, axis along y."""
    phi = mesh.X[:, 0] / rho
    return np.column_stack([rho * np.sin(phi), mesh.X[:, 1], rho * (1 - np.cos(phi))])


def rest_curvature_cases(level):
    """Strips with rest radius rho = 1e-2 ... 1e4 x L: imposed isometric re-bending and a pure-moment solve.

    The strip is at most half a turn long (length min(L, pi rho)) and its edges
    subtend at most 0.05 rad, so every radius is resolved.
    """
    L, b, t, E = 1.0, 0.2, 0.005, 1e4
    n_along = SIZES[level]["arc"]
    rows = []
    for rho_over_L in (1e-2, 1e-1, 1.0, 1e2, 1e4):
        rho = rho_over_L * L
        length = min(L, np.pi * rho)
        h = min(length / n_along, 0.05 * rho)
        flat = ds.mesh.strip(length, min(b, length / 2), h, structured=True)
        mesh = flat.with_positions(_arc_strip(flat, rho))
        mat = ds.Material(E, 0.0, min(t, 0.01 * rho))  # thin: t / rho <= 0.01
        shell = ds.ShellEnergy(mesh, mat)
        interior = (mesh.adjacent_face >= 0).all(axis=1)
        # imposed: radius changed by 1 % keeping arc lengths (isometric); interior faces vs D/2 dk^2 A
        rho2 = 1.01 * rho
        t0 = time.perf_counter()
        eb = shell.face_energies(_arc_strip(flat, rho2))[interior, 1].sum()
        ref = mat.bending_stiffness / 2 * (1 / rho2 - 1 / rho) ** 2 * shell.face_area[interior].sum()
        rows.append(dict(group="rest curvature", case=f"rebend rho/L={rho_over_L:g}", converged=True, iterations=0,
                         rel_error=abs(eb / ref - 1), condition=np.nan, lin_residual=np.nan,
                         time_s=time.perf_counter() - t0, note=f"W_bend / (D/2 dk^2 A) = {eb / ref:.5f}"))
        # solve: clamp one end (two rows), pure moment by a couple on the last two node columns
        root = ds.band_nodes(mesh, np.isclose(flat.X[:, 0], 0.0), width=2.5 * h)
        columns = np.unique(flat.X[:, 0])
        last, before = (np.nonzero(flat.X[:, 0] == c)[0] for c in columns[-1:-3:-1])
        width = np.ptp(flat.X[:, 1])
        M = 1e-3 / length * mat.bending_stiffness * width  # a curvature change of 1e-3 / length
        load = ds.NodalLoad.couple(mesh, last, before, (0.0, M, 0.0))
        constraints = ds.Clamp(mesh, root)
        result = ds.solve(shell + load, constraints)
        mid = interior & (np.abs(flat.X[mesh.faces, 0].mean(axis=1) - length / 2) < length / 4)
        dk = np.mean((np.sum(shell.principal_curvatures(result.x), 1)
                      - np.sum(shell.principal_curvatures(mesh.X), 1))[mid])
        ratio = abs(dk) / (M / (mat.bending_stiffness * width))
        rows.append(_row("rest curvature", f"moment rho/L={rho_over_L:g}", result, abs(ratio - 1),
                         condition_number(shell + load, constraints, result.x),
                         f"|dk| / (M/(D b)) = {ratio:.4f}, {mesh.n_vertices} vertices"))
    return rows


def full_turn(level):
    """Strip end rotated through 360 deg (free to translate in x and z): M = E I theta / L_eff."""
    L, b, t, E = 10.0, 1.0, 0.1, 1.2e6
    mesh = ds.mesh.strip(L, b, SIZES[level]["turn"])
    w_band = 2 * mesh.mean_edge_length()
    left = ds.band_nodes(mesh, lambda X: np.isclose(X[:, 0], 0.0), width=w_band)
    right = ds.band_nodes(mesh, lambda X: np.isclose(X[:, 0], L), width=w_band)
    shell = ds.ShellEnergy(mesh, ds.Material(E, 0.0, t))
    centre = np.array([L, 0.0, 0.0])
    block = ds.RigidBlock(mesh, right, directions=[(1, 0, 0), (0, 0, 1)], axis=(0, -1, 0), center=centre)
    constraints = [ds.Clamp(mesh, left), block]

    def set_angle(deg):
        block.angle = np.radians(deg)

    def record(x, res, deg):
        return {"M": res.reaction_moment(left, (0, 0, 0))[1], "folds": fold_overs(shell, x)}

    run = ds.continuation(set_angle, shell, constraints, 0.0, 360.0, step=10.0, record=record)
    EI = E * b * t**3 / 12
    theta = np.radians(run.values)
    M_ref = EI * theta / (L - 2 * w_band)
    err = np.max(np.abs(run.series("M") / M_ref - 1)) if run.steps else np.inf
    reached = run.values[-1] if run.steps else 0.0
    return [_continuation_row("strip end turned 360 deg", run, err, f"reached {reached:g} deg")]


def _continuation_row(case, run, rel_error, detail):
    """Table row of a continuation run: converged = completed with finite energies at every step."""
    energies = [s_.result.energy for s_ in run.steps]
    ok = run.completed and bool(np.all(np.isfinite(energies)))
    summary = _Summary(ok, sum(s_.result.iterations for s_ in run.steps), run.time,
                       run.steps[-1].result.linear_residual if run.steps else np.nan)
    folds = max(run.series("folds")) if run.steps else 0
    return _row("extreme", case, summary, rel_error, np.nan,
                f"{len(run.steps)} steps, {run.failed_solves} halvings; {detail}; max fold-overs {folds}; {run.reason}")


def crumpled_disc(level):
    """Clamped disc under a centre load 1e6 times the spec's (linear-theory deflection ~2000 t)."""
    p = clamped_plate(SIZES[level]["disc"])
    load = p.forms.find(ds.NodalLoad)
    base = load.forces.copy()

    def set_factor(f):
        load.forces = base * f

    run = ds.continuation(set_factor, p.forms, p.constraints, 0.0, 1e6, step=1e6 / 20, min_step=1e6 / 20 / 2**12,
                          record=lambda x, res, f: {"w": tip_deflection(p, x), "folds": fold_overs(p.shell, x)})
    w = run.series("w")
    return [_continuation_row("disc crumpled by 1e6 x P", run, np.nan,
                              f"w/t = {w[-1] / p.info['t'] if len(w) else 0:.1f}")]


def everted_cap(level):
    """Clamped cap (R = 10, 60 deg, t = 0.5) pushed through eversion by prescribing the apex displacement."""
    R, theta, t = 10.0, np.radians(60), 0.5
    mesh = ds.mesh.spherical_cap(R, theta, SIZES[level]["cap"])
    rim = ds.band_nodes(mesh, np.ones(mesh.n_vertices, bool))
    apex = np.array([ds.mesh.vertices_near(mesh, [0, 0, R * (1 - np.cos(theta))])])
    shell = ds.ShellEnergy(mesh, ds.Material(1.05, 0.49, t))
    push = ds.Clamp(mesh, apex, components=(2,))
    depth = 2 * R * (1 - np.cos(theta))

    def set_depth(d):
        push.displacement[:] = (0.0, 0.0, -d)

    run = ds.continuation(set_depth, shell, [ds.Clamp(mesh, rim), push], 0.0, depth, step=depth / 20,
                          record=lambda x, res, d: {"F": res.reactions(apex)[0, 2], "folds": fold_overs(shell, x)})
    F = run.series("F") if run.steps else np.zeros(1)
    pushed = run.values[-1] if run.steps else 0.0
    return [_continuation_row("cap everted by apex displacement", run, np.nan,
                              f"apex pushed {pushed:.2f} of {depth:.2f}; force range [{F.min():.3g}, {F.max():.3g}]")]


def _markdown(rows) -> str:
    head = "| " + " | ".join(COLUMNS) + " |\n|" + "---|" * len(COLUMNS) + "\n"
    lines = []
    for r in rows:
        cells = [r["group"], r["case"], "yes" if r["converged"] else "**NO**", str(r["iterations"]),
                 f"{r['rel_error']:.2e}", f"{r['condition']:.2e}", f"{r['lin_residual']:.1e}", f"{r['time_s']:.2f}",
                 r["note"]]
        lines.append("| " + " | ".join(cells) + " |")
    return head + "\n".join(lines) + "\n"


def run(level: str = "quick", out_dir: Path = Path("reports")) -> SuiteResult:
    """Run every stability case at ``level`` and write ``out_dir/stability``; truthy when all pass."""
    out = Path(out_dir) / "stability"
    t0 = time.perf_counter()
    rows = []
    for name, fn in (("stiff", stiff_cases), ("poisson", poisson_cases), ("rest curvature", rest_curvature_cases),
                     ("full turn", full_turn), ("crumpled disc", crumpled_disc), ("everted cap", everted_cap)):
        t1 = time.perf_counter()
        rows += fn(level)
        print(f"  {name}: {time.perf_counter() - t1:.1f} s")
    modulus_rows, spread = modulus_cases(level)
    rows += modulus_rows
    total = time.perf_counter() - t0
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=COLUMNS)
    writer.writeheader()
    writer.writerows(rows)
    atomic_write_text(out / "table.csv", buffer.getvalue())
    failed = [r["case"] for r in rows if not r["converged"]]
    report = (f"# Numerical stability (level {level})\n\nRun time {total:.0f} s. Condition numbers are "
              "lambda_max/lambda_min of the reduced Hessian at the solution (Lanczos); linear residuals are "
              "|K dq + r|/|r| of the last Newton step. Errors are against the analytical reference of each case "
              "(Euler-Bernoulli, Kirchhoff plate, pure bending); the Kirchhoff and beam references use L_eff / R_eff "
              f"as in spec 2.4.\n\nSpread of w/w_ref over E = 1 ... 1e12: {spread:.1e}.\n\n"
              + _markdown(rows)
              + ("\nAll cases converged.\n" if not failed else f"\nNot converged: {', '.join(failed)} (single solves, where listed, are rescued by their load-stepped rows).\n"))
    atomic_write_text(out / "report.md", report)
    print(_markdown(rows))
    return SuiteResult("stability", checks(rows, spread), total, out / "report.md")


def checks(rows: list[dict], spread: float) -> list[Check]:
    """One check per case (it converged; its error against the reference is shown) and the modulus-spread check.

    A single Newton solve that fails is followed by a load-stepped solve of the same case
    (``"<case> (load steps)"``, the documented remedy for very thin shells); the case passes if that converges.
    """
    stepped = {r["case"][: -len(" (load steps)")]: r for r in rows if r["case"].endswith(" (load steps)")}
    out = []
    for r in rows:
        rescue = stepped.get(r["case"])
        passed = bool(r["converged"]) or (rescue is not None and bool(rescue["converged"]))
        criterion = "Newton converged" + ("" if rescue is None else " (or, failing that, with load steps)")
        out.append(Check(f"{r['group']}: {r['case']}", criterion,
                         f"rel. error {r['rel_error']:.2e}, {r['iterations']} its, condition {r['condition']:.1e}",
                         passed, r["note"], seconds=r["time_s"]))
    out.append(Check("modulus scaling", "spread of w/w_ref over E = 1 ... 1e12 < 1e-6", f"{spread:.1e}",
                     bool(spread < 1e-6)))
    return out
