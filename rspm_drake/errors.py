"""The toolkit's exception hierarchy.

Every error subclasses a builtin so callers can catch ``ValueError`` generically, and every
message names the culprit and the valid range.
"""

import math


class ParameterError(ValueError):
    """A robot description field is missing, unknown or outside its valid range."""


class WorkspaceError(ValueError):
    """An orientation (or a set of joint angles) that the mechanism cannot reach."""


class SingularityError(ValueError):
    """A pose at or too near a serial or parallel singularity."""


class ConvergenceError(RuntimeError):
    """An iterative solve (forward kinematics) that did not converge."""


class ScenarioError(ValueError):
    """A scenario file field that is missing, unknown or outside its valid range."""


class CampaignError(ScenarioError):
    """A campaign file field that is missing, unknown or outside its valid range (a campaign
    is a family of scenarios, so this is also a ScenarioError)."""


class ProtocolError(ValueError):
    """An exercise protocol that would leave the patient's or the robot's limits."""


class SimulationError(RuntimeError):
    """A simulation that had to stop (loop closure lost, non-finite state)."""


class ModelFileError(ValueError):
    """A model file (SDFormat, MJCF, URDF) of an unknown format, that a tool cannot load, or
    that does not match the robot description it is loaded next to."""


def positive_number(name: str, value, unit: str = "", *, allow_zero: bool = False) -> float:
    """``value`` as a float, checked finite and > 0 (>= 0 with ``allow_zero``).

    Parameters
    ----------
    name : str
        The quantity's name, for the message.
    value : object
        Anything ``float`` accepts.
    unit : str
        The value's unit, for the message ("" for none).
    allow_zero : bool
        Accept 0.

    Raises
    ------
    ParameterError
        Not a number, not finite, or out of range; the message names ``name``, the value,
        its ``unit`` and the valid range.
    """
    with_unit = f" {unit}" if unit else ""
    try:
        number = float(value)
    except (TypeError, ValueError) as e:
        raise ParameterError(f"{name} = {value!r} is not a number{with_unit}") from e
    if not (math.isfinite(number) and (number >= 0.0 if allow_zero else number > 0.0)):
        bound = ">= 0" if allow_zero else "> 0"
        raise ParameterError(
            f"{name} = {value!r}{with_unit} is not valid; expected a finite value {bound}"
        )
    return number
