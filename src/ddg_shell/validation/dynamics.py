"""Dynamics validation (issue 22): ``ddg-shell validate dynamics``.

Sections (each writes its table under ``OUT/dynamics/``; ``report.md`` links them):

1. Modal analysis of flat plates (``dynamics.plates``): the clamped circular
   plate's frequency parameters against Leissa (10.2158, 21.260 twice,
   34.877 twice, 39.771) and the simply supported square plate's against
   Navier's ``pi^2 (m^2 + n^2)``, over a mesh sequence, with the error
   plotted against the mesh and against run time.  The clamped plate's
   radius is the effective one of chapter 2 (``R_eff = R - band_width / 2``),
   so its error includes the band clamp's first-order offset.
"""

from __future__ import annotations

import json
import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ddg_shell.checkpoint import atomic_write_text
from ddg_shell.dynamics import plates
from ddg_shell.post import (Check, Column, SuiteResult, checks_table, convergence_plot, error_time_plot,
                            observed_order, write_table)

VERTEX_LIMIT = 10_000  # the mesh budget for the 1 % targets


@dataclass(frozen=True)
class Level:
    """Mesh sizes of one level: clamped disc (R = 1) and simply supported square (a = 1)."""

    disc: tuple
    square: tuple


LEVELS = {
    "test": Level(disc=(0.1, 0.05), square=(0.1, 0.05)),
    "quick": Level(disc=(0.1, 0.05, 0.035, 0.025, 0.02), square=(0.1, 0.05, 0.035, 0.025)),
    "full": Level(disc=(0.1, 0.05, 0.035, 0.025, 0.02, 0.0125), square=(0.1, 0.05, 0.035, 0.025, 0.0125)),
}

PLATE_COLUMNS = [Column("vertices", "vertices"), Column("h", "h", ".4g")] + [
    Column(f"lam{i}", f"lambda^2_{i + 1}", ".4f") for i in range(6)] + [
    Column("max_error", "max abs. error", ".3%"), Column("certificate", "certified by"),
    Column("seconds", "time [s]", ".1f")]


def plate_rows(study, sizes) -> list[dict]:
    """One row per mesh size: the six frequency parameters, the worst relative error, certificate, time."""
    rows = []
    for h in sizes:
        r = study(h)
        err = r["lam"] / r["reference"] - 1.0
        cert = r["result"].certificate if r["result"].certified else f"NOT certified ({r['result'].certificate})"
        rows.append(dict(vertices=r["vertices"], h=h, **{f"lam{i}": v for i, v in enumerate(r["lam"])},
                         errors=err.tolist(), max_error=float(np.abs(err).max()), certificate=cert,
                         certified=r["result"].certified, seconds=r["seconds"], a=r["a"]))
        print(f"    {study.__name__} h = {h:g}: {r['vertices']} vertices, max error {100 * np.abs(err).max():.3f} %, "
              f"{r['seconds']:.1f} s")
    return rows


def _finest_within(rows, limit=VERTEX_LIMIT) -> dict | None:
    within = [r for r in rows if r["vertices"] <= limit]
    return max(within, key=lambda r: r["vertices"]) if within else None


def plate_checks(disc: list[dict], square: list[dict]) -> list[Check]:
    """The 1 % targets at <= 10k vertices, the degenerate-pair count and the inertia certificates."""
    checks = []
    for rows, name, ref in ((disc, "clamped circular plate", "Leissa (1969) 10.2158, 21.260 (x2), 34.877 (x2), 39.771"),
                            (square, "simply supported square plate", "pi^2 (m^2 + n^2), Navier (closed form)")):
        best = _finest_within(rows)
        if best is None:
            checks.append(Check(f"{name}: first six frequencies", f"vs {ref}: all within 1 % at <= 10k vertices",
                                "no mesh at or below 10k vertices in this level", None))
            continue
        worst = int(np.argmax(np.abs(best["errors"])))
        checks.append(Check(
            f"{name}: first six frequencies", f"vs {ref}: every abs(lambda^2 / ref - 1) <= 1 % at the finest mesh "
            f"with <= 10k vertices", f"max {100 * best['max_error']:.3f} % (mode {worst + 1}) at "
            f"{best['vertices']:,} vertices", best["max_error"] <= 0.01,
            reference=float(plates.LEISSA_CLAMPED_CIRCULAR[worst] if "circular" in name else
                            plates.simply_supported_square_reference()[worst]),
            value=float(best[f"lam{worst}"]), mesh=f"{best['vertices']:,} vertices", seconds=best["seconds"],
            basis="published" if "circular" in name else "closed form"))
    fine = disc[-1]
    lam = np.array([fine[f"lam{i}"] for i in range(6)])
    split = max(abs(lam[2] / lam[1] - 1), abs(lam[4] / lam[3] - 1))
    apart = min(lam[1] / lam[0], lam[3] / lam[2], lam[5] / lam[4]) - 1
    checks.append(Check(
        "clamped circular plate: degenerate pairs", "vs Leissa (physics: the 1- and 2-diameter modes are double): "
        "modes 2-3 and 4-5 agree within 0.5 %, every other neighbour differs by more than 10 %",
        f"pair split {100 * split:.3f} %, smallest other gap {100 * apart:.1f} % at {fine['vertices']:,} vertices",
        split <= 0.005 and apart > 0.10, mesh=f"{fine['vertices']:,} vertices", seconds=fine["seconds"],
        basis="physics"))
    certified = all(r["certified"] for r in disc + square)
    checks.append(Check(
        "modal analysis: completeness certificate", "vs the inertia of K - sigma M (Sylvester): the count below a "
        "shift in the gap above the last mode equals the modes found, on every mesh",
        f"{sum(r['certified'] for r in disc + square)} of {len(disc + square)} certified", certified,
        basis="second method"))
    return checks


def plate_figures(out: Path, disc: list[dict], square: list[dict]) -> None:
    """Worst-mode error against L / h and against run time, both plates."""
    series = [dict(label=label, x=[1.0 / r["h"] for r in rows], y=[r["max_error"] for r in rows], fit=3)
              for rows, label in ((disc, "clamped circular (Leissa)"), (square, "simply supported square (Navier)"))]
    convergence_plot(out / "plate_convergence.png", series, xlabel="L / h (R or a over mesh size)",
                     ylabel="max relative error, 6 modes", title="Plate frequencies: mesh convergence")
    error_time_plot(out / "plate_error_vs_time.png",
                    [dict(label=s["label"], x=[r["seconds"] for r in rows], y=s["y"])
                     for s, rows in zip(series, (disc, square))], title="Plate frequencies: error vs run time")


def plate_section(out: Path, level: Level) -> tuple[list[str], list[Check], dict]:
    disc = plate_rows(plates.clamped_circular_plate, level.disc)
    square = plate_rows(plates.simply_supported_square_plate, level.square)
    plate_figures(out, disc, square)
    fine = disc[-1]
    p_disc = observed_order(np.array([r["h"] for r in disc[-3:]]), np.array([r["max_error"] for r in disc[-3:]]))
    lines = ["## 1. Plate frequencies", "",
             "![convergence](plate_convergence.png) ![error vs time](plate_error_vs_time.png)", "",
             "### Clamped circular plate (R = 1, t = 0.01, E = 1e7, nu = 0.3, rho = 1; gmsh disc)", "",
             f"lambda^2 = omega a^2 sqrt(rho t / D) with a = R_eff = R - band_width / 2 (chapter 2's effective "
             f"radius; band width two mean edge lengths: a = {fine['a']:.4f} on the finest mesh). "
             "Consistent P1 mass (operators.mass_matrix). "
             f"Observed order of the worst error over the last three meshes: p = {p_disc:.2f} (the band clamp's "
             "clamp line is an O(h) offset from R_eff; lambda^2 scales as a^2, so an offset of 0.5 % of R moves "
             "every parameter by 1 %).", "",
             write_table(disc, PLATE_COLUMNS, out / "clamped_circular_plate"), "",
             "### Simply supported square plate (a = 1, t = 0.01; boundary nodes pinned, rotations free)", "",
             write_table(square, PLATE_COLUMNS, out / "simply_supported_square_plate"), ""]
    return lines, plate_checks(disc, square), dict(disc=disc, square=square)


def run(level: str = "quick", out_dir: Path = Path("reports")) -> SuiteResult:
    """Run the dynamics validation at ``level`` ("test", "quick" or "full") into ``out_dir/dynamics/``."""
    if level not in LEVELS:
        raise ValueError(f"unknown level {level!r}; use one of {', '.join(LEVELS)}")
    lv = LEVELS[level]
    out = Path(out_dir) / "dynamics"
    out.mkdir(parents=True, exist_ok=True)
    t_start, load_start = time.perf_counter(), os.getloadavg()[0]
    lines, checks, numbers = [], [], {}
    for name, section in (("plates", plate_section),):
        t0 = time.perf_counter()
        sec_lines, sec_checks, sec_numbers = section(out, lv)
        lines += sec_lines
        checks += sec_checks
        numbers[name] = sec_numbers
        print(f"  {name}: {time.perf_counter() - t0:.1f} s")
    total = time.perf_counter() - t_start
    head = [f"# Dynamics (issue 22), level {level}", "",
            f"Run time {total:.0f} s on 2 cores (load average {load_start:.1f} at the start, "
            f"{os.getloadavg()[0]:.1f} at the end).", "", "## Checks", "", checks_table(checks), ""]
    atomic_write_text(out / "report.md", "\n".join(head + lines) + "\n")
    atomic_write_text(out / "results.json", json.dumps(
        {"level": level, "seconds": total, "numbers": numbers,
         "checks": [dict(name=c.name, passed=c.passed, measured=c.measured) for c in checks]}, indent=1,
        default=lambda v: v.tolist() if hasattr(v, "tolist") else str(v)))
    for c in checks:
        print(f"  [{c.verdict}] {c.name}: {c.measured}")
    return SuiteResult("dynamics", checks, total, out / "report.md")
