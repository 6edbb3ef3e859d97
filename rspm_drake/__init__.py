"""rspm-drake: model, simulate, control and verify the 3-RRR ankle-rehabilitation RSPM.

The foundation (no Drake import needed)::

    from rspm_drake import RobotParams, perturbed, inverse_kinematics, task_space_dynamics
"""

from rspm_drake.errors import (
    ConvergenceError,
    ParameterError,
    ScenarioError,
    SimulationError,
    SingularityError,
    WorkspaceError,
)
from rspm_drake.model.dynamics import dynamics_terms, task_space_dynamics, task_space_dynamics_batch
from rspm_drake.model.kinematics import (
    forward_kinematics,
    inverse_kinematics,
    jacobian_passive,
    jacobian_sigma,
    kinematic_state,
)
from rspm_drake.model.params import RobotParams, perturbed

__version__ = "0.1.0"

__all__ = [
    "ConvergenceError",
    "ParameterError",
    "RobotParams",
    "ScenarioError",
    "SimulationError",
    "SingularityError",
    "WorkspaceError",
    "dynamics_terms",
    "forward_kinematics",
    "inverse_kinematics",
    "jacobian_passive",
    "jacobian_sigma",
    "kinematic_state",
    "perturbed",
    "task_space_dynamics",
    "task_space_dynamics_batch",
]
