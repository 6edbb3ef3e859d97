"""The toolkit's exception hierarchy.

Every error subclasses a builtin so callers can catch ``ValueError`` generically, and every
message names the culprit and the valid range.
"""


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


class SimulationError(RuntimeError):
    """A simulation that had to stop (loop closure lost, non-finite state)."""
