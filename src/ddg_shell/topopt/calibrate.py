"""Calibrate-then-predict for the interpolation exponent p (issue 17, section 2).

The spec's eq. 5.1 states ``rho W`` and no exponent.  ``calibrate_exponent``
fits one p by least squares on ``log |M|`` over a table's unconstrained cells
(``references.calibration.fit_scalar``: Gauss-Newton in ``log p`` with a
secant Jacobian, one whole sweep of the cells per model evaluation; from the
two starting sweeps its first step is the minimizer of the per-cell power-law
interpolant).  Every exponent is rounded to ``DIGITS`` decimals before it is
run, so a sweep's cells are named by a reproducible value and a re-run of the
fit finds them finished (the sweep's cells are checkpointed) instead of
computing a neighbouring p.  A fit stopped by its sweep budget (or, reading
stored sweeps, by a sweep not run) returns the best exponent run so far, with
``converged = False`` and the exponent it would have run next.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..references.calibration import fit_scalar

DIGITS = 3


def round_exponent(p: float) -> float:
    """The exponent as run: ``p`` rounded to ``DIGITS`` decimals."""
    return round(float(p), DIGITS)


@dataclass(frozen=True)
class ExponentFit:
    """``parameter``: the best exponent run (least ``cost`` = sum (log m - log y)^2); ``runs``: {p: results}
    in the order run; ``converged``: the Gauss-Newton step fell below ``xtol``; ``next``: the exponent the fit
    would run next when it did not converge (None otherwise)."""

    parameter: float
    cost: float
    runs: dict
    converged: bool
    next: float | None

    def costs(self, observed) -> dict:
        """{p: sum_i (log |M_i(p)| - log y_i)^2} of every sweep run."""
        y = np.log(np.asarray(observed, dtype=np.float64))
        return {p: float(np.sum((np.log([r["M"] for r in res]) - y) ** 2)) for p, res in self.runs.items()}


class _Unavailable(Exception):
    def __init__(self, p):
        self.p = p


def calibrate_exponent(sweep: Callable[[float], list | None], observed_M, p0: float, p1: float, *,
                       bounds: tuple = (1.0, 4.0), xtol: float = 0.02, max_sweeps: int = 4) -> ExponentFit:
    """Least-squares exponent on ``log |M|`` (module docstring).

    Parameters
    ----------
    sweep : p -> list of result dicts (``status``, ``M`` in N mm) of the calibration cells at exponent p,
        in the order of ``observed_M``, or None when that sweep is not available (stored results only).
        A cell without status "ok" makes the fit fail (ValueError: no |M| to fit).
    observed_M : (n,) the table's |M| (N mm) of those cells.
    p0, p1 : the two starting exponents (p0: the a-priori one).
    bounds, xtol : as ``fit_scalar``'s.
    max_sweeps : at most this many sweeps (``fit_scalar``'s ``max_eval``).

    Raises LookupError when fewer than the two starting sweeps are available.
    """
    runs: dict = {}
    calls = []

    def model(p: float) -> np.ndarray:
        q = round_exponent(p)
        if q not in runs:
            if len(runs) >= max_sweeps:
                raise _Unavailable(q)
            res = sweep(q)
            if res is None:
                raise _Unavailable(q)
            runs[q] = res
        calls.append(q)
        bad = [r.get("key") for r in runs[q] if r.get("status") != "ok"]
        if bad:
            raise ValueError(f"calibration sweep at p = {q:g}: cells {bad} have no design; no |M| to fit")
        return np.array([r["M"] for r in runs[q]], dtype=np.float64)

    converged, nxt = True, None
    try:
        fit_scalar(model, observed_M, round_exponent(p0), round_exponent(p1), bounds=bounds, xtol=xtol,
                   max_eval=max_sweeps + 1)
    except _Unavailable as stop:
        converged, nxt = False, stop.p
    if len(runs) < 2:
        raise LookupError(f"the calibration needs the sweeps at p = {p0:g} and {p1:g}; have {sorted(runs)}")
    partial = ExponentFit(0.0, 0.0, runs, converged, nxt)
    costs = partial.costs(observed_M)
    best = min(costs, key=costs.get)
    return ExponentFit(best, costs[best], runs, converged, nxt)
