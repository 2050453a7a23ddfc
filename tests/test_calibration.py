"""Least-squares calibration of one parameter (``references.calibration.fit_scalar``) on synthetic tables."""

import numpy as np
import pytest
from scipy.optimize import minimize_scalar

from ddg_shell.references.calibration import fit_scalar

EXPONENTS = np.array([1.0, 1.4, 0.6, 2.0])
SCALES = np.array([5.0, 0.3, 2.0, 40.0])


def table(p):
    """A synthetic 'table': four entries, each a different non-power law of the parameter."""
    return SCALES * p**EXPONENTS * (1.0 + 0.3 * p) / (1.0 + 0.05 * p**2)


def test_recovers_the_parameter_of_an_exact_table():
    p_true = 0.72
    calls = []
    fit = fit_scalar(lambda p: calls.append(p) or table(p), table(p_true), 0.2, 0.3, xtol=1e-6)
    assert fit.parameter == pytest.approx(p_true, rel=1e-5)
    assert np.abs(fit.residuals).max() < 1e-5
    assert fit.evaluations == len(calls) <= 10


def test_noisy_table_gives_the_least_squares_minimizer():
    """With +-3 % noise the fit is the minimizer of sum (log m - log y)^2, found independently by Brent."""
    p_true = 1.9
    y = table(p_true) * np.array([1.03, 0.97, 1.02, 0.99])
    fit = fit_scalar(table, y, 1.0, 1.2, xtol=1e-7)
    cost = lambda s: float(np.sum((np.log(table(np.exp(s))) - np.log(y)) ** 2))
    brent = minimize_scalar(cost, bracket=(0.0, 1.0), tol=1e-10)
    assert fit.parameter == pytest.approx(np.exp(brent.x), rel=1e-5)
    assert fit.cost == pytest.approx(brent.fun, rel=1e-6)
    assert fit.parameter != pytest.approx(p_true, rel=1e-3)  # the noise moves it: the fit is not the truth


def test_one_entry_is_a_root_and_known_evaluations_are_not_rerun():
    """Calibrating on one entry solves m(p) = y; an evaluation passed in is reused, not recomputed."""
    model = lambda p: table(p)[:1]
    y = model(3.3)
    calls = []
    fit = fit_scalar(lambda p: calls.append(p) or model(p), y, 1.0, 2.0, evaluated={1.0: model(1.0)}, xtol=1e-8)
    assert fit.parameter == pytest.approx(3.3, rel=1e-7)
    assert 1.0 not in calls and fit.evaluations == len(calls)
    assert fit.history[0][0] == 1.0


def test_bad_models_are_refused_with_a_reason():
    with pytest.raises(ValueError, match="does not depend"):
        fit_scalar(lambda p: np.array([2.0]), [1.0], 1.0, 2.0)
    with pytest.raises(ValueError, match="non-positive"):
        fit_scalar(lambda p: np.array([-p]), [1.0], 1.0, 2.0)
    with pytest.raises(RuntimeError, match="no convergence"):
        fit_scalar(lambda p: table(p)[:1], [table(3.0)[0]], 1.0, 1.01, max_eval=2)


# ----------------------------------------------------------------------------- topopt.calibrate (ch5 exponent)
def exponent_table(p):
    """A synthetic Table 5.1: 16 cells whose |M| fall with the exponent at different, non-power-law rates."""
    rates = np.linspace(0.2, 0.9, 16)
    return 20.0 * np.linspace(1.0, 0.45, 16) * p**-rates * (1.0 + 0.05 * (p - 2.0) ** 2)


def test_exponent_calibration_recovers_a_known_p_and_runs_each_sweep_once():
    from ddg_shell.topopt.calibrate import calibrate_exponent

    p_true = 2.437
    run = []

    def sweep(p):
        run.append(p)
        return [dict(status="ok", M=m, key=f"cell{i}") for i, m in enumerate(exponent_table(p))]

    fit = calibrate_exponent(sweep, exponent_table(p_true), 2.0, 2.5, xtol=1e-4, max_sweeps=8)
    assert fit.converged and fit.next is None
    assert fit.parameter == pytest.approx(p_true, abs=1e-3)  # exponents are run rounded to 3 decimals
    assert len(run) == len(set(run)) == len(fit.runs) and run[:2] == [2.0, 2.5]
    assert fit.cost == pytest.approx(min(fit.costs(exponent_table(p_true)).values()))


def test_exponent_calibration_stopped_by_its_budget_returns_the_best_sweep_run():
    from ddg_shell.topopt.calibrate import calibrate_exponent

    y = exponent_table(2.9) * np.linspace(0.97, 1.03, 16)  # no exact fit
    sweep = lambda p: [dict(status="ok", M=m) for m in exponent_table(p)]
    fit = calibrate_exponent(sweep, y, 2.0, 2.1, xtol=1e-6, max_sweeps=3)
    assert not fit.converged and fit.next is not None and len(fit.runs) == 3
    costs = fit.costs(y)
    assert fit.parameter == min(costs, key=costs.get) and fit.parameter not in (2.0, 2.1)
    # stored sweeps only: a sweep not run stops the fit the same way; fewer than two is an error
    stored = {p: sweep(p) for p in fit.runs}
    again = calibrate_exponent(lambda p: stored.get(p), y, 2.0, 2.1, xtol=1e-6, max_sweeps=8)
    assert again.parameter == fit.parameter and again.next == fit.next
    with pytest.raises(LookupError, match="needs the sweeps"):
        calibrate_exponent(lambda p: None, y, 2.0, 2.1)
    with pytest.raises(ValueError, match="no design"):
        calibrate_exponent(lambda p: [dict(status="infeasible", M=None, key="c")], y[:1], 2.0, 2.1)
