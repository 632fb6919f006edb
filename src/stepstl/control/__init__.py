"""STL-guided model-predictive control: dynamics models, the per-step problem, optimizers.

``torch`` is needed (autograd for the gradient optimizer and the linearizations, batched
rollouts for all); the default ``"slp"`` optimizer and ``"milp"`` also need ``scipy`` (HiGHS),
imported when the optimizer is built. Importing :mod:`stepstl.control` imports torch; the rest of
stepstl does not need this package.
"""

from stepstl.control.dynamics import (
    DoubleIntegrator,
    Dynamics,
    EndEffectorConfig,
    EndEffectorKinematics,
    GripperState,
    LinearDynamics,
    Unicycle,
)
from stepstl.control.linearized import LinearizedConfig, LinearizedOptimizer
from stepstl.control.milp import MILPConfig, MILPOptimizer
from stepstl.control.mpc import MPC, OPTIMIZERS, MPCConfig, SolveResult, Status, gripper_command
from stepstl.control.optimizers import (
    GradientConfig,
    GradientOptimizer,
    OptimizerOutput,
    SamplingConfig,
    SamplingOptimizer,
)
from stepstl.control.problem import CostConfig, Evaluation, Problem, SignalFn

__all__ = [
    "MPC", "OPTIMIZERS", "CostConfig", "DoubleIntegrator", "Dynamics", "EndEffectorConfig",
    "EndEffectorKinematics", "Evaluation", "GradientConfig", "GradientOptimizer", "GripperState",
    "LinearDynamics", "LinearizedConfig", "LinearizedOptimizer", "MILPConfig", "MILPOptimizer",
    "MPCConfig", "OptimizerOutput", "Problem", "SamplingConfig", "SamplingOptimizer", "SignalFn", "SolveResult", "Status", "Unicycle", "gripper_command",
]
