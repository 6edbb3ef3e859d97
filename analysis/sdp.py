"""SDP bookkeeping: every cvxpy/Clarabel solve recorded with its numpy re-check (a status
string is not a proof)."""

from __future__ import annotations

import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass

import cvxpy as cp
import numpy as np

SOLVER = "CLARABEL"


# -- SDP bookkeeping -----------------------------------------------------------------------------
@dataclass(frozen=True)
class SdpRecord:
    """One SDP solve: what was solved, by whom, how it ended and whether it re-checked.

    ``recheck`` is the worst normalised eigenvalue of the LMIs at the returned point
    (λ_max(L) / max(‖L‖, 1) over every LMI of the full sample set; < 0 certifies);
    ``solve_time_s`` is the solver's own time, ``wall_time_s`` includes cvxpy's
    canonicalization.
    """

    name: str
    solver: str
    status: str
    solve_time_s: float
    wall_time_s: float
    objective: float
    recheck: float
    n_constraints: int


def solve_recorded(problem: cp.Problem, name: str, recheck: Callable[[], float]) -> SdpRecord:
    """Solve with Clarabel and record solver, status, times and the numpy re-check.

    Parameters
    ----------
    problem : cvxpy.Problem
        The SDP.
    name : str
        What is solved, in words (the record's ``name``).
    recheck : callable
        () -> float, the worst normalised LMI eigenvalue at the returned point; called only
        after an "optimal" or "optimal_inaccurate" status (else inf is recorded).

    Returns
    -------
    SdpRecord
        A solver error is recorded as the status "solver_error: ...", not raised.
    """
    start = time.perf_counter()
    try:
        with warnings.catch_warnings():  # "may be inaccurate" is kept in the status instead
            warnings.simplefilter("ignore", UserWarning)
            problem.solve(solver=SOLVER)
        status = str(problem.status)
    except cp.error.SolverError as e:  # a numerical failure is a result, not a crash
        status = f"solver_error: {e}"
    wall = time.perf_counter() - start
    stats = problem.solver_stats
    solve_time = float(stats.solve_time) if stats is not None and stats.solve_time else wall
    objective = problem.value if problem.value is not None else np.nan
    check = recheck() if status in ("optimal", "optimal_inaccurate") else np.inf
    return SdpRecord(
        name,
        SOLVER,
        status,
        solve_time,
        wall,
        float(objective),
        float(check),
        len(problem.constraints),
    )


def normalised_max_eig(matrices: np.ndarray) -> np.ndarray:
    """λ_max(L_k) / max(‖L_k‖₂, 1) for a stack of symmetric matrices."""
    sym = 0.5 * (matrices + np.swapaxes(matrices, -1, -2))
    eig = np.linalg.eigvalsh(sym)
    scale = np.maximum(np.abs(eig).max(axis=-1), 1.0)
    return eig[..., -1] / scale


def initial_active(values: np.ndarray, size: int, rng: np.random.Generator) -> np.ndarray:
    """The first active set of a cutting-plane SDP over many LMIs: the ``size // 2`` samples
    with the largest ``values`` (the worst before the solve) and a random spread of the rest,
    ``size`` indices at most, sorted.

    Parameters
    ----------
    values : (K,) array
        Per LMI, larger is worse (e.g. the frozen samples' growth).
    size : int
        The active set's size, at most.
    rng : numpy.random.Generator
        Draws the spread.

    Returns
    -------
    array of int
    """
    order = np.argsort(values)[::-1]
    worst = order[: size // 2]
    rest = np.setdiff1d(np.arange(values.size), worst)
    spread = rng.choice(rest, size=min(size - worst.size, rest.size), replace=False)
    return np.unique(np.concatenate([worst, spread]))
