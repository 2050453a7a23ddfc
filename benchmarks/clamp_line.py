"""Where a band clamp clamps: the effective clamp line of ``ds.band_nodes`` by a convergence study.

Usage: python benchmarks/clamp_line.py [--quick] [--out benchmarks/results/clamp_line.md]

Two problems whose closed forms depend on the clamped length as a high power,
each on structured grids (``structured=True``) and gmsh meshes, in the linear
range (loads small enough that w / L < 1e-4):

* cantilever strip L = 10, b = 1, t = 0.1, E = 1.2e6, nu = 0, tip force P:
  Euler-Bernoulli ``w = P L_c^3 / (3 E I)``, so ``L_c = (3 E I w / P)^(1/3)``;
* clamped disc R = 1, t = 0.01, E = 1e7, nu = 0.3 under uniform pressure q
  (nodal forces by lumped area): Kirchhoff ``w0 = q R_c^4 / (64 D)``, so
  ``R_c = (64 D w0 / q)^(1/4)``.

The clamp is the default two-row band (``band_nodes``: nodes within two mean
edge lengths of the edge).  Its inner edge lies at distance ``d_in`` from the
physical edge (the largest distance of a band node from it).  The measured
clamp line lies at distance ``d_c = L - L_c`` (``R - R_c``) from the physical
edge; the table gives ``(d_in - d_c) / s``, the clamp line's offset inside the
band's inner edge in units of the row spacing ``s`` (the grid spacing of a
structured mesh, the mean edge length of a gmsh mesh), and the error of the
closed form evaluated three ways: clamp line at the inner edge, mid-band, and
``d_in - s / 2``.  The offset converges as the free part's own
discretization error vanishes.

A second table checks ``strip(..., clamp_band="root")``, the band placed
outside the strip so that its clamp line is the physical edge ``x = 0``:
the cantilever's tip deflection against Euler-Bernoulli with the physical
length ``L``.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

import ddg_shell as ds

STRIP = dict(L=10.0, b=1.0, t=0.1, E=1.2e6, P=1e-3)
DISC = dict(R=1.0, t=0.01, E=1e7, nu=0.3, q=1e-3)
SIZES = {"strip": (0.5, 0.25, 0.125, 0.0625, 0.03125), "disc": (0.2, 0.1, 0.05, 0.025, 0.0125)}


def row_spacing(mesh: ds.mesh.ShellMesh, structured: bool, coordinate: np.ndarray) -> float:
    """Row spacing ``s``: the grid step of a structured mesh (smallest gap of ``coordinate``), else the mean edge."""
    if not structured:
        return mesh.mean_edge_length()
    gaps = np.diff(np.unique(np.round(coordinate, 12)))
    return float(gaps[gaps > 1e-9].min())


def cantilever(h: float, structured: bool, outside: bool = False) -> dict:
    """Tip deflection of the strip, its clamped length ``L_c`` and the band's inner-edge distance ``d_in``.

    ``outside``: the band is ``strip(..., clamp_band="root")``'s, outside ``x = 0``.
    """
    L, b, t, E, P = (STRIP[k] for k in ("L", "b", "t", "E", "P"))
    mesh = ds.mesh.strip(L=L, b=b, h=h, structured=structured, clamp_band="root" if outside else None)
    root = mesh.tags["root_band"] if outside else ds.band_nodes(mesh, mesh.tags["root"])
    tip = np.nonzero(np.isclose(mesh.X[:, 0], L))[0]
    shell = ds.ShellEnergy(mesh, ds.Material(E=E, nu=0.0, thickness=t))
    start = time.perf_counter()
    result = ds.solve(shell + ds.NodalLoad.total(mesh, tip, (0.0, 0.0, -P)), ds.Clamp(mesh, root))
    w = -(result.x[tip, 2] - mesh.X[tip, 2]).mean()
    EI = E * b * t**3 / 12.0
    return dict(n=mesh.n_vertices, converged=result.converged, seconds=time.perf_counter() - start, length=L,
                d_c=L - (3.0 * EI * w / P) ** (1.0 / 3.0), d_in=float(mesh.X[root, 0].max()),
                s=row_spacing(mesh, structured, mesh.X[:, 0]), power=3)


def plate(h: float, structured: bool) -> dict:
    """Centre deflection of the clamped disc under pressure, its clamped radius ``R_c`` and ``d_in``."""
    R, t, E, nu, q = (DISC[k] for k in ("R", "t", "E", "nu", "q"))
    mesh = ds.mesh.disc(R=R, h=h, structured=structured)
    r = np.linalg.norm(mesh.X[:, :2], axis=1)
    rim = ds.band_nodes(mesh, np.ones(mesh.n_vertices, bool))
    material = ds.Material(E=E, nu=nu, thickness=t)
    load = ds.NodalLoad.total(mesh, np.arange(mesh.n_vertices), (0.0, 0.0, -q * mesh.face_areas().sum()),
                              weights="area")
    start = time.perf_counter()
    result = ds.solve(ds.ShellEnergy(mesh, material) + load, ds.Clamp(mesh, rim))
    centre = int(np.argmin(r))
    w0 = -(result.x[centre, 2] - mesh.X[centre, 2])
    return dict(n=mesh.n_vertices, converged=result.converged, seconds=time.perf_counter() - start, length=R,
                d_c=R - (64.0 * material.bending_stiffness * w0 / q) ** 0.25, d_in=float(R - r[rim].min()),
                s=row_spacing(mesh, structured, r), power=4)


def error(row: dict, d: float) -> float:
    """Relative error of the closed form with the clamp line at distance ``d`` from the edge."""
    return ((row["length"] - row["d_c"]) / (row["length"] - d)) ** row["power"] - 1.0


def outside_band(sizes: tuple) -> list[str]:
    """Rows of the band-outside check: tip deflection vs Euler-Bernoulli with the physical length L."""
    lines = ["| mesh | vertices | s | error vs P L^3 / (3 E I) | solve |", "|---|---:|---:|---:|---:|"]
    for structured in (True, False):
        for h in sizes:
            row = cantilever(h, structured, outside=True)
            line = (f"| {'structured' if structured else 'gmsh'} | {row['n']:,} | {row['s']:.4g} | "
                    f"{100 * error(row, 0.0):+.4f} % | {row['seconds']:.1f} s"
                    f"{'' if row['converged'] else ' NOT CONVERGED'} |")
            print(line, flush=True)
            lines.append(line)
    return lines


def study(sizes: dict) -> list[str]:
    lines = ["| problem | mesh | vertices | s | d_in / s | d_c / s | offset (d_in - d_c) / s | error, clamp at inner edge "
             "| mid-band | at d_in - s/2 | solve |", "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for name, run in (("cantilever", cantilever), ("disc", plate)):
        for structured in (True, False):
            for h in sizes["strip" if name == "cantilever" else "disc"]:
                row = run(h, structured)
                s, d_in = row["s"], row["d_in"]
                line = (f"| {name} | {'structured' if structured else 'gmsh'} | {row['n']:,} | {s:.4g} | "
                        f"{d_in / s:.3f} | {row['d_c'] / s:.4f} | {(d_in - row['d_c']) / s:+.4f} | {100 * error(row, d_in):+.4f} % | "
                        f"{100 * error(row, d_in / 2):+.4f} % | {100 * error(row, d_in - s / 2):+.4f} % | "
                        f"{row['seconds']:.1f} s{'' if row['converged'] else ' NOT CONVERGED'} |")
                print(line, flush=True)
                lines.append(line)
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="the three coarsest meshes of each family")
    parser.add_argument("--out", default=str(Path(__file__).parent / "results" / "clamp_line.md"))
    args = parser.parse_args()
    sizes = {k: v[:3] for k, v in SIZES.items()} if args.quick else SIZES
    start = time.perf_counter()
    lines = study(sizes) + ["", "Band outside the strip (`strip(..., clamp_band=\"root\")`):", ""] \
        + outside_band(sizes["strip"])
    lines.append(f"\n{time.perf_counter() - start:.0f} s in all.")
    Path(args.out).write_text("# Effective clamp line of a two-row band clamp\n\n"
                              "`python benchmarks/clamp_line.py` (set-up in its docstring).\n\n" + "\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
