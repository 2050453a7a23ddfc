"""01 — Cantilever under a tip force (spec section 2.4), clamped at its physical end.

A strip L = 10, b = 1, t = 0.1 (consistent units, e.g. mm), E = 1.2e6, nu = 0,
clamped at x = 0 and loaded by a total tip force P = 0.1 in -z.  The mesh is
a structured grid with its two-row clamp band placed outside the strip
(``strip(..., clamp_band="root")``): a band clamps 1.5 row spacings from its
outer edge (``ds.band_nodes``, ``benchmarks/clamp_line.py``), so x = 0 is the
clamp line and the reference is Euler-Bernoulli w = P L^3 / (3 E I) with the
physical length.  Expected: -0.13 % on the default 258-vertex mesh (-0.12 % at
830 vertices, ``--h 0.125``): geometric nonlinearity at w / L = 3 %; in the
linear range the same mesh is off by -0.015 % (benchmarks/clamp_line.py).

    python examples/01_cantilever.py [--h 0.25]
"""

import argparse

import ddg_shell as ds


def main(h: float = 0.25) -> dict:
    L, b, t, E, P = 10.0, 1.0, 0.1, 1.2e6, 0.1
    mesh = ds.mesh.strip(L=L, b=b, h=h, structured=True, clamp_band="root")  # band in x < 0
    shell = ds.ShellEnergy(mesh, ds.Material(E=E, nu=0.0, thickness=t))
    tip = mesh.tags["tip"].nodes                                              # the edge x = L
    load = ds.NodalLoad.total(mesh, tip, (0.0, 0.0, -P))
    result = ds.solve(shell + load, ds.Clamp(mesh, mesh.tags["root_band"]))

    w_ref = P * L**3 / (3.0 * E * b * t**3 / 12.0)
    w = -(result.x[tip, 2] - mesh.X[tip, 2]).mean()
    print(f"{mesh.n_vertices} vertices, {result.iterations} Newton iterations ({result.reason})")
    print(f"tip deflection {w:.5f}, Euler-Bernoulli {w_ref:.5f}, error {100 * (w / w_ref - 1):+.2f} %")
    return dict(w=w, w_ref=w_ref, converged=result.converged, n_vertices=mesh.n_vertices)


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--h", type=float, default=0.25, help="target edge length")
    main(parser.parse_args().h)
