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
