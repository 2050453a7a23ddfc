"""01 — Cantilever under a tip force, from a gmsh mesh (spec section 2.4).

A strip L = 10, b = 1, t = 0.1 (consistent units, e.g. mm), E = 1.2e6, nu = 0,
is clamped over a two-row band at x = 0 and loaded by a total tip force
P = 0.1 in -z.  Expected: the tip deflection matches Euler-Bernoulli
w = P L_eff^3 / (3 E I), with L_eff = L - w_band, to about 1 % on the
default ~250-vertex mesh (0.1 % at ~50k vertices, `--h 0.03`).

    python examples/01_cantilever.py [--h 0.25]
"""

import argparse

import numpy as np

import ddg_shell as ds


def main(h: float = 0.25) -> dict:
    L, b, t, E, P = 10.0, 1.0, 0.1, 1.2e6, 0.1
    mesh = ds.mesh.strip(L=L, b=b, h=h)                      # gmsh Frontal-Delaunay triangles
    shell = ds.ShellEnergy(mesh, ds.Material(E=E, nu=0.0, thickness=t))
    root = ds.band_nodes(mesh, lambda X: np.isclose(X[:, 0], 0.0))  # nodes within 2 mean edges of x = 0
    tip = np.nonzero(np.isclose(mesh.X[:, 0], L))[0]
    load = ds.NodalLoad.total(mesh, tip, (0.0, 0.0, -P))
    result = ds.solve(shell + load, ds.Clamp(mesh, root))

    w_band = 2.0 * mesh.mean_edge_length()
    L_eff = L - w_band                                      # free length beyond the band
    w_ref = P * L_eff**3 / (3.0 * E * b * t**3 / 12.0)
    w = -(result.x[tip, 2] - mesh.X[tip, 2]).mean()
    print(f"{mesh.n_vertices} vertices, {result.iterations} Newton iterations ({result.reason})")
    print(f"tip deflection {w:.5f}, Euler-Bernoulli {w_ref:.5f}, error {100 * (w / w_ref - 1):+.2f} %")
    return dict(w=w, w_ref=w_ref, converged=result.converged)


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--h", type=float, default=0.25, help="target edge length")
    main(parser.parse_args().h)
