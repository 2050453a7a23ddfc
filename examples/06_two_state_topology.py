"""06 — Two-state topology optimization of a small tape-spring boom (spec chapter 5, in miniature).

A 60 mm tape (R = 10 mm, 110 deg, t = 0.1 mm, E = 131 GPa; N, mm) has one
density per face on its central design slab (mirror-symmetric, filtered,
energy density times rho).  Two equilibria per design: the deployed
cantilever under a tip load (compliance C) and the tape folded by end
rotations (here 20 deg per end; the spec folds a 300 mm tape to 90 deg),
whose reaction moment |M| is bounded.  Sensitivities come from one adjoint
solve per state; MMA (nlopt, extra `[topopt]`) updates the design.
Expected: with 70 % of the material and |M| capped at 70 % of the uniform
design's moment, the optimizer finds a feasible design whose compliance is
below the uniform design's (a few per cent at this size).

    python examples/06_two_state_topology.py [--evaluations 25]
"""

import argparse
import tempfile

from ddg_shell.topopt import DesignField, TapeBoom, TapeGeometry, TwoStateProblem
from ddg_shell.topopt.mma import MMASettings, optimize


def main(evaluations: int = 25, h: float = 4.0) -> dict:
    boom = TapeBoom(TapeGeometry(L=60.0, fold_deg=20.0), h=h)    # ~115 vertices at h = 4 mm
    design = DesignField(boom.mesh, d=1.0)                          # design slab |x| <= d (chart units)
    problem = TwoStateProblem(boom, design)
    uniform = problem.evaluate(design.initial(0.7), gradients=False)  # 70 % density everywhere
    bound = 0.7 * uniform.moment
    with tempfile.TemporaryDirectory() as record_dir:                # per-evaluation record (resumable)
        result = optimize(problem, 0.7, bound, MMASettings(max_eval=evaluations), out_dir=record_dir,
                          progress=None)
    print(f"{boom.mesh.n_vertices} vertices, {result.evaluations} evaluations, feasible: {result.feasible}")
    print(f"uniform design: C = {uniform.C:.4f} mJ, |M| = {uniform.moment:.3f} N mm")
    print(f"optimized:      C = {result.C:.4f} mJ ({100 * (result.C / uniform.C - 1):+.1f} %), "
          f"|M| = {result.M:.3f} N mm (bound {bound:.3f}), volume {result.volume:.3f}")
    return dict(C=result.C, C_uniform=uniform.C, M=result.M, bound=bound, volume=result.volume,
                feasible=result.feasible)


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--evaluations", type=int, default=25, help="MMA evaluation budget")
    main(parser.parse_args().evaluations)
