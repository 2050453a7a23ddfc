"""Chapter 4 diagnostic: the equal-sense tape under the thesis's solver protocol (plain Newton-Raphson).

    python validation/ch4_equal_thesis_protocol.py [H_MM]

The suite's equal-sense branch uses the default, energy-decreasing Newton
iteration, which leaves the symmetric branch at its stability limit (~1.6 deg,
~80 N mm).  Here the spec's adaptive schedule is run with ``solve(plain=True)``
(full Newton steps, no shift: it converges to unstable equilibria too) until
it fails, then the default solver continues from the last state.  Measured on
h = 1.4 mm (3,734 vertices): plain Newton follows the symmetric branch with 2
negative pivots up to 154.2 N mm at 3.25 deg, the default solver then drops to
57.6 N mm at 3.3 deg and reaches 27.4 N mm at 24 deg (thesis: 147 at ~3.5,
63 after the drop, 33 at 24).  About 6 minutes on 2 cores.
"""

import importlib.util
import math
import sys
from pathlib import Path

import ddg_shell as ds


def main(h: float = 1.4) -> None:
    spec = importlib.util.spec_from_file_location("ch4_suite", Path(__file__).with_name("ch4_tape_spring.py"))
    ch4 = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = ch4
    spec.loader.exec_module(ch4)
    targets = ch4.load_targets()[0]
    tape, schedule, rad = ch4.Tape(dict(targets["setup"]), h, "equal"), ch4.equal_schedule(), math.radians

    def show(x, res, theta):
        rec = tape.record(x, res, theta)
        print(f"  theta {rec['theta']:7.3f} deg  M {rec['M']:7.2f} N mm  negative pivots {rec['negative_pivots']}")
        return rec

    print(f"{tape.mesh.n_vertices} vertices; plain Newton on the spec's schedule:")
    run = ds.continuation(tape.set_angle, tape.shell, tape.constraints, 0.0, rad(30.0), rad(schedule["step"]),
                          min_step=rad(schedule["min_step"]), max_step=rad(schedule["max_step"]),
                          grow_after=schedule["grow_after"], stations=False, record=show,
                          solve_options=dict(max_iter=100, plain=True))
    x, theta = run.steps[-1].x, math.degrees(run.steps[-1].value)
    print(f"plain Newton stopped at {theta:.3f} deg ({run.reason}); default solver from there:")
    for angle in (theta + 0.05, 4.0, 5.0, 8.0, 16.0, 24.0):
        tape.set_angle(rad(angle))
        res = ds.solve(tape.shell, tape.constraints, x_init=x, max_iter=400)
        x = res.x if res.converged else x
        show(res.x, res, rad(angle))
    print(f"thesis (equal sense): {targets['equal_sense']}")


if __name__ == "__main__":
    main(float(sys.argv[1]) if len(sys.argv) > 1 else 1.4)
