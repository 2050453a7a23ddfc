"""02 — A clamped square plate read from your own mesh file (meshio), clamp found by a coordinate query.

Square plate a = 1 (m), t = 0.01, E = 1e7 (Pa), nu = 0.3, all four edges
clamped over a two-row band, centre force P = 1e-4 (N) in -z.  Any triangle
mesh meshio reads (.msh, .vtu, .obj, .stl, ...) works; without an argument
the script first writes a structured 48 x 48 single-diagonal grid to
square_plate.vtu, as a user's mesher would (avoid grids whose diagonals
alternate: they lock twist, see ddg_shell.mesh.generators).  Expected: the centre deflection
matches Kirchhoff's clamped square plate, w = 0.00560 P a_eff^2 / D
(Timoshenko & Woinowsky-Krieger, Table 29), with a_eff = a - 3 s: a two-row
band clamps 1.5 row spacings s inside each edge (``ds.band_nodes``;
benchmarks/clamp_line.py): +1.03 % on this mesh (+3.16 / +1.03 / +0.44 / +0.32 % at
24 / 48 / 96 / 144 cells per side), within the table's three digits (+-0.9 %).

    python examples/02_plate_from_mesh_file.py [MESH_FILE]
"""

import sys

import meshio
import numpy as np

import ddg_shell as ds


def write_square_mesh(path: str, n: int = 48, a: float = 1.0) -> None:
    """A structured n x n grid of the square [-a/2, a/2]^2, every cell cut by the same diagonal."""
    g = np.linspace(-a / 2, a / 2, n + 1)
    points = np.array([[x, y, 0.0] for y in g for x in g])
    i, j = np.meshgrid(np.arange(n), np.arange(n))
    ll = (j * (n + 1) + i).ravel()
    lr, ul, ur = ll + 1, ll + n + 1, ll + n + 2
    tris = np.vstack([np.column_stack([ll, lr, ur]), np.column_stack([ll, ur, ul])])
    meshio.write(path, meshio.Mesh(points, [("triangle", tris)]))


def main(path: str | None = None) -> dict:
    a, t, E, nu, P = 1.0, 0.01, 1e7, 0.3, 1e-4
    if path is None:
        path = "square_plate.vtu"
        write_square_mesh(path, a=a)
    mesh = ds.mesh.read_mesh(path)                                   # a ShellMesh (checks orientation, quality)
    material = ds.Material(E=E, nu=nu, thickness=t)
    on_edge = lambda X: np.max(np.abs(X[:, :2]), axis=1) > a / 2 - 1e-9  # coordinate query: the four edges
    rim = ds.band_nodes(mesh, on_edge)                                # plus the next row: a two-row band
    centre = int(np.argmin(np.linalg.norm(mesh.X[:, :2], axis=1)))
    forms = ds.ShellEnergy(mesh, material) + ds.NodalLoad(mesh, [centre], (0.0, 0.0, -P))
    result = ds.solve(forms, ds.Clamp(mesh, rim))

    s = np.diff(np.unique(mesh.X[:, 0])).min()  # row spacing of the grid
    a_eff = a - 2 * 1.5 * s                     # the band's clamp line, 1.5 rows inside each edge
    w_ref = 0.00560 * P * a_eff**2 / material.bending_stiffness
    w = -(result.x[centre, 2] - mesh.X[centre, 2])
    print(f"{path}: {mesh.n_vertices} vertices, {len(rim)} clamped, {result.iterations} Newton iterations")
    print(f"centre deflection {w:.4e}, Kirchhoff {w_ref:.4e} (a_eff = {a_eff:.4f}), "
          f"error {100 * (w / w_ref - 1):+.2f} %")
    return dict(w=w, w_ref=w_ref, converged=result.converged)


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else None)
