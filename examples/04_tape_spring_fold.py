"""04 — A tape spring folded by opposite end rotations: snap-through and the propagation moment (spec 4.2).

Tape of length L = 100 mm (the spec's is 300 mm; shorter keeps this quick),
arc radius R = 10 mm, subtended angle 110 deg, t = 0.1 mm, E = 131 GPa
(N, mm, N/mm^2), nu = 0.3.  Both ends are clamped over two-row bands and
rotated by equal and opposite angles theta about the transverse axis, free to
slide axially.  The end moment M(theta) is the mean of the two bands'
reaction moments (they differ by the couple of the end shear forces once
the fold forms off-centre).
Expected: M rises almost linearly to a peak, snaps (a localized fold forms)
and settles on a plateau at Wuest's equal-area propagation moment
M* ~ 28 N mm (ddg_shell.references.tape_spring; within ~15 % on this mesh).

    python examples/04_tape_spring_fold.py [--h 2.0]
"""

import argparse
import math

import numpy as np

import ddg_shell as ds
from ddg_shell.references import tape_spring as ts


def main(h: float = 2.0, stop_deg: float = 7.0) -> dict:
    L, R, alpha, t, E, nu = 100.0, 10.0, math.radians(110.0), 0.1, 131e3, 0.3
    mesh = ds.mesh.tape_spring(L, R, alpha, h)                       # chart (x, arc length) -> 3D
    shell = ds.ShellEnergy(mesh, ds.Material(E, nu, t))
    ends = [ds.band_nodes(mesh, lambda X, s=s: np.isclose(X[:, 0], s * L / 2)) for s in (-1, 1)]
    rotations = [ds.PrescribedRotation(mesh, n, axis=(0, 1, 0), center=mesh.X[n].mean(0), slide=(1, 0, 0))
                 for n in ends]
    middle = int(np.argmin(np.hypot(*mesh.chart.T)))                  # pin x at mid-span (no rigid slide)
    constraints = rotations + [ds.Clamp(mesh, [middle], components=(0,))]

    def set_angle(theta):                                            # opposite sense: ends fold the same way
        rotations[0].angle, rotations[1].angle = -theta, theta

    def moments(x, res, theta):                                      # reaction moments about y (left, right)
        left, right = (res.reaction_moment(n, x[n].mean(axis=0))[1] for n in ends)
        return dict(M=0.5 * (right - left), M_diff=right + left)     # mean, and the end mismatch

    run = ds.continuation(set_angle, shell, constraints, 0.0, math.radians(stop_deg), math.radians(1.0),
                          min_step=math.radians(1.0) / 64, record=moments, keep_states=False)
    theta = np.degrees([s.value for s in run.steps])
    M = np.array([s.record["M"] for s in run.steps])
    M_diff = np.array([s.record["M_diff"] for s in run.steps])
    for a, m in zip(theta, M):
        print(f"theta = {a:6.3f} deg   M = {m:7.2f} N mm")
    print(f"largest difference between the two ends: {np.abs(M_diff).max():.2f} N mm")
    sec = ts.TapeSection(R=R, alpha=alpha, t=t, E=E, nu=nu)
    M_star = ts.maxwell_moment(sec).M_star
    print(f"{mesh.n_vertices} vertices: peak {M.max():.1f} N mm at {theta[M.argmax()]:.2f} deg; "
          f"M({theta[-1]:.1f} deg) = {M[-1]:.2f} N mm vs Wuest M* = {M_star:.2f} N mm "
          f"({100 * (M[-1] / M_star - 1):+.1f} %); {run.failed_solves} subdivided steps")
    return dict(theta=theta, M=M, M_star=M_star, completed=run.completed)


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--h", type=float, default=2.0, help="target edge length (mm)")
    main(parser.parse_args().h)
