"""Solvers: Newton equilibrium, continuation and the linear-solver interface."""

from .continuation import ContinuationResult, ContinuationStep, continuation
from .linear import AMGCGSolver, DirectSolver, LinearSolver, get_linear_solver
from .newton import SolveResult, solve
from .reduced import ReducedProblem, Spectrum, lowest_eigenvalues, lowest_spectrum

__all__ = ["solve", "SolveResult", "continuation", "ContinuationResult", "ContinuationStep",
           "LinearSolver", "DirectSolver", "AMGCGSolver", "get_linear_solver", "ReducedProblem",
           "lowest_eigenvalues", "lowest_spectrum", "Spectrum"]
