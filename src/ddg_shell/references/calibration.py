"""Calibrate-then-predict: least-squares fit of one unstated model parameter to part of a published table.

When a published number cannot be reached with the parameters the source
states, it is not tuned away: one parameter the source leaves open (or gets
wrong) is fitted on a small, named part of the table (the calibration
entries), and the model then *predicts* the rest of the table with that
value.  Agreement on the held-out entries is the validation; the calibration
entries agree by construction.

``fit_scalar`` minimizes the relative misfit

    S(p) = sum_i (log m_i(p) - log y_i)^2

of a positive model response ``m(p)`` (one value per calibration entry) over
one positive parameter ``p``: Gauss-Newton in ``s = log p`` with the
Jacobian ``dr/ds`` taken from the secant of the last two evaluations, so each
iteration costs one model evaluation (a model evaluation may be a whole
continuation run per entry).  With one entry it is the secant method on
``log m - log y``, which converges superlinearly where ``m`` is close to a power
law in ``p``.  Logarithms make the fit independent of the units of ``y`` and
weight entries that span decades alike.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np


@dataclass(frozen=True)
class Calibration:
    """Result of ``fit_scalar``.

    ``parameter``: the fitted p (the best evaluated one, so that ``values`` are
    the model's own numbers there); ``values`` (n,): m(p); ``observed`` (n,);
    ``cost``: S(p); ``evaluations``: model calls made by the fit (calls passed
    in through ``evaluated`` not counted); ``history``: every (p, m(p)) in the
    order evaluated.
    """

    parameter: float
    values: np.ndarray
    observed: np.ndarray
    cost: float
    evaluations: int
    history: list = field(default_factory=list)

    @property
    def residuals(self) -> np.ndarray:
        """Relative residuals ``m_i(p) / y_i - 1`` (n,)."""
        return self.values / self.observed - 1.0


def _log_residual(values, observed, p) -> np.ndarray:
    values = np.atleast_1d(np.asarray(values, dtype=np.float64))
    if values.shape != observed.shape:
        raise ValueError(f"model returned shape {values.shape} at p = {p:g}; expected {observed.shape}")
    if not np.all(np.isfinite(values) & (values > 0)):
        raise ValueError(f"model returned non-positive or non-finite values {values.tolist()} at p = {p:g}; "
                         "the log-misfit fit needs positive responses")
    return np.log(values) - np.log(observed)


def fit_scalar(model: Callable[[float], np.ndarray], observed, p0: float, p1: float, *,
               bounds: tuple = (0.0, np.inf), xtol: float = 1e-3, max_eval: int = 10,
               max_factor: float = 4.0, evaluated: dict | None = None) -> Calibration:
    """Least-squares fit of one positive parameter to positive observations (module docstring).

    Parameters
    ----------
    model : p -> (n,) positive responses, one per calibration entry.
    observed : (n,) the table's values for those entries (same units as the model's).
    p0, p1 : two distinct positive starting parameters (the secant needs two).
    bounds : (lower, upper) for p; steps are clipped into it (lower > 0 or 0 for none).
    xtol : stop when a Gauss-Newton step changes p by less than this fraction.
    max_eval : at most this many model calls; RuntimeError beyond.
    max_factor : a single step changes p by at most this factor.
    evaluated : {p: m(p)} already known (e.g. the stated-parameter run); p0 / p1 found there are not rerun.

    Raises ValueError when the model does not depend on p (zero secant slope
    at two distinct points) or returns non-positive values.
    """
    y = np.atleast_1d(np.asarray(observed, dtype=np.float64))
    if not np.all(np.isfinite(y) & (y > 0)):
        raise ValueError(f"observed values must be positive and finite; got {y.tolist()}")
    if not (p0 > 0 and p1 > 0 and p0 != p1):
        raise ValueError(f"p0 and p1 must be distinct and positive; got {p0!r}, {p1!r}")
    lo, hi = bounds
    s_lo, s_hi = (np.log(lo) if lo > 0 else -np.inf), np.log(hi)
    known = dict(evaluated or {})
    history, calls = [], 0

    def evaluate(p):
        nonlocal calls
        if p in known:
            values = known[p]
        else:
            if calls >= max_eval:
                raise RuntimeError(f"fit_scalar: no convergence in {max_eval} model evaluations; last p = {p:g}, "
                                   f"history {[(float(q), np.asarray(v).tolist()) for q, v in history]}")
            calls += 1
            values = model(p)
        r = _log_residual(values, y, p)
        history.append((float(p), np.exp(r) * y))
        return r

    points = [(np.log(p0), evaluate(p0)), (np.log(p1), evaluate(p1))]
    while True:
        (sa, ra), (sb, rb) = points[-2], points[-1]
        J = (rb - ra) / (sb - sa)
        if not np.any(J):
            raise ValueError(f"the model does not depend on the parameter between p = {np.exp(sa):g} and "
                             f"{np.exp(sb):g}: no fit")
        step = -float(J @ rb) / float(J @ J)
        step = float(np.clip(step, -np.log(max_factor), np.log(max_factor)))
        s_new = float(np.clip(sb + step, s_lo, s_hi))
        if abs(s_new - sb) <= np.log1p(xtol):
            break
        points.append((s_new, evaluate(float(np.exp(s_new)))))
    costs = [float(r @ r) for _, r in points]
    best = int(np.argmin(costs))
    p_best = float(np.exp(points[best][0]))
    return Calibration(p_best, np.exp(points[best][1]) * y, y, costs[best], calls, history)
