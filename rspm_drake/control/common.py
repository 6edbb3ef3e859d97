"""What every tracking law shares: the desired state, the controller's model terms, Eq. (36),
the tracking errors and the gain matrices.

Conventions (scenarios.md): e = x_d - x, edot = xdot_d - xdot. Every law computes the
controller's model terms Ĥ(x), Ĉ(x, xdot) xdot and Ĝ(x) (Eq. (35) of a possibly perturbed
``RobotParams``) in one place, :func:`model_terms`, and its torque by Eq. (36),
tau = Ĥ a + Ĉ xdot + Ĝ, with a law-specific commanded acceleration a.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from rspm_drake.errors import ParameterError
from rspm_drake.model.dynamics import task_space_dynamics
from rspm_drake.model.params import RobotParams

__all__ = [
    "Desired",
    "GainLike",
    "ModelTerms",
    "computed_torque",
    "format_gain",
    "gain_matrix",
    "model_terms",
    "saturation",
    "tracking_errors",
]

# A gain as given (scalar, diagonal (3,) or (3, 3)); stored as a read-only (3, 3) matrix.
GainLike = float | np.ndarray


class Desired(NamedTuple):
    """Desired task-space state: x_d (rad), xdot_d (rad/s), xddot_d (rad/s²), each (3,)."""

    x: np.ndarray
    xdot: np.ndarray
    xddot: np.ndarray

    @classmethod
    def from_vector(cls, vector) -> Desired:
        """From the controllers' 9-vector input (x_d, xdot_d, xddot_d)."""
        v = np.asarray(vector, dtype=float)
        return cls(v[0:3], v[3:6], v[6:9])


class ModelTerms(NamedTuple):
    """The controller's model at the measured state (Eq. (35) with hatted parameters)."""

    H: np.ndarray  # Ĥ(x), (3, 3), actuator space
    C_xdot: np.ndarray  # Ĉ(x, xdot) xdot, (3,)
    G: np.ndarray  # Ĝ(x), (3,)


def model_terms(model: RobotParams, x, xdot) -> ModelTerms:
    """Ĥ, Ĉ xdot, Ĝ of the controller's model ``model`` at the measured (x, xdot).

    The one place where every law evaluates its model (Eq. (35)).

    Parameters
    ----------
    model : RobotParams
        The controller's (possibly perturbed) robot description.
    x : (3,) array
        Measured orientation (phi, theta, psi), rad.
    xdot : (3,) array
        Measured Euler-angle rates, rad/s.

    Raises
    ------
    WorkspaceError
        The measured orientation is unreachable for ``model``.
    """
    h, c, g = task_space_dynamics(model, x, xdot)
    return ModelTerms(h, c @ np.asarray(xdot, dtype=float), g)


def computed_torque(terms: ModelTerms, acceleration) -> np.ndarray:
    """tau = Ĥ a + Ĉ xdot + Ĝ (Eq. (36)), N·m."""
    return terms.H @ acceleration + terms.C_xdot + terms.G


def saturation(y) -> np.ndarray:
    """sat(y) = clip(y, -1, 1) elementwise (the boundary-layer switching function)."""
    return np.clip(y, -1.0, 1.0)


def tracking_errors(x, xdot, desired: Desired) -> tuple[np.ndarray, np.ndarray]:
    """e = x_d - x, edot = xdot_d - xdot.

    Parameters
    ----------
    x, xdot : (3,) array
        Measured orientation (rad) and its rates (rad/s).
    desired : Desired
        The desired state; its ``x`` and ``xdot`` are used.

    Returns
    -------
    e, edot : (3,) array
        Tracking errors, rad and rad/s.
    """
    return desired.x - x, desired.xdot - xdot


def gain_matrix(value, name: str, allow_zero: bool = False) -> np.ndarray:
    """A gain as a (3, 3) matrix: a scalar (times I), a diagonal (3,) or a full (3, 3).

    The matrix must be symmetric positive definite (semidefinite when ``allow_zero``).

    Parameters
    ----------
    value : float, (3,) or (3, 3) array
        The gain as given.
    name : str
        The gain's name, for the error messages.
    allow_zero : bool
        Accept a positive semidefinite matrix (e.g. a zero gain).

    Returns
    -------
    (3, 3) array
        Read-only.

    Raises
    ------
    ParameterError
        Wrong shape, non-finite, non-symmetric, or not (semi)definite; names ``name``.
    """
    array = np.asarray(value, dtype=float)
    if array.ndim == 0:
        matrix = float(array) * np.eye(3)
    elif array.shape == (3,):
        matrix = np.diag(array)
    elif array.shape == (3, 3):
        matrix = array.copy()
    else:
        raise ParameterError(
            f"gain {name} has shape {array.shape}; expected a scalar, (3,) or (3, 3)"
        )
    if not np.all(np.isfinite(matrix)):
        raise ParameterError(f"gain {name} = {matrix.tolist()} is not finite")
    if np.abs(matrix - matrix.T).max() > 1e-12 * max(np.abs(matrix).max(), 1.0):
        raise ParameterError(f"gain {name} = {matrix.tolist()} is not symmetric")
    smallest = np.linalg.eigvalsh(matrix).min()
    if smallest < 0.0 or (smallest == 0.0 and not allow_zero):
        expected = ">= 0" if allow_zero else "> 0"
        raise ParameterError(
            f"gain {name} = {format_gain(matrix)} is not valid: smallest eigenvalue "
            f"{smallest:g}; expected {expected}"
        )
    matrix.setflags(write=False)
    return matrix


def format_gain(matrix: np.ndarray) -> str:
    """A gain matrix as the paper writes it: "c I" ("I" for c = 1), a diagonal as
    "diag(a, b, c)", else its rows."""
    if np.count_nonzero(matrix - np.diag(np.diag(matrix))) == 0:
        d = np.diag(matrix)
        if np.all(d == d[0]):
            return "I" if d[0] == 1.0 else f"{d[0]:g} I"
        return f"diag({', '.join(f'{v:g}' for v in d)})"
    return str(matrix.tolist())
