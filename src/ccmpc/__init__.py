"""ccmpc: chance-constrained MPC for multi-UAV formation flight, solved by C/GMRES.

The public API is what this module exports; everything else is internal and may
move between releases.

Scenarios
    :class:`Scenario`, :func:`builtin_scenario`, :func:`builtin_names`,
    :func:`builtin_toml`, :func:`load_scenario` (a TOML file), :func:`parse_scenario`
    (a dict), :func:`resolve_scenario` (a built-in name or a path).
Simulation
    :func:`simulate` -> :class:`RunResult` (arrays, :class:`RunStatus`);
    :func:`measure` -> :class:`RunMetrics` (the paper's Table 1 metrics and more);
    :func:`write_run` writes ``trajectory.npz``, ``metrics.json`` and
    ``trajectory.png``; :func:`load_trajectory` reads a ``trajectory.npz``.
The formation controller in a loop of your own
    :class:`ControllerConfig`; :func:`controller_for` (the factory from a scenario),
    :func:`make_controller` (from the parts), :class:`FormationMPC`;
    :func:`filter_for` (:class:`VehicleFilter`, whose ``estimate()`` is the
    controller's :class:`Estimate`), :func:`tracker_for` (:class:`ObstacleFilter`,
    whose ``prediction()`` is a :class:`BodyPrediction`), :func:`reference_for`
    (:class:`Reference`); each command comes with a :class:`ControlInfo`.
The C/GMRES solver for your own problem
    :class:`OCP` (symbolic, SymPy), :class:`InputBound`, :class:`CGMRES` (single and
    multiple shooting), :class:`StepInfo`, :class:`SolverStatus`.
Errors
    :class:`CcmpcError` and its subclasses (see :mod:`ccmpc.errors`).

Examples:
    >>> import ccmpc
    >>> scenario = ccmpc.builtin_scenario("paper-dynamic-obstacles")
    >>> result = ccmpc.simulate(scenario, seed=1, duration=0.5)
    >>> metrics = ccmpc.measure(result)
    >>> metrics.collisions, len(metrics.uavs), result.status.value
    (0, 3, 'completed')
"""

from ccmpc.analysis.metrics import RunMetrics
from ccmpc.avoidance.config import ControllerConfig
from ccmpc.avoidance.factory import make_controller
from ccmpc.avoidance.mpc_controller import ControlMode, FormationMPC
from ccmpc.components import ControlInfo, Reference
from ccmpc.errors import (
    CcmpcError,
    ConfigError,
    DataError,
    InvalidArgumentError,
    ProblemDefinitionError,
    ScenarioError,
    SolverError,
    UsageError,
)
from ccmpc.estimation import AdaptiveObstacleFilter, BodyPrediction, ObstacleFilter, VehicleFilter
from ccmpc.estimation.predictor import Estimate
from ccmpc.files import load_trajectory
from ccmpc.ocp import CGMRES, OCP, InputBound
from ccmpc.ocp.cgmres import StepInfo
from ccmpc.ocp.status import SolverStatus
from ccmpc.onboard import controller_for, filter_for, reference_for, tracker_for
from ccmpc.scenarios import (
    Scenario,
    builtin_names,
    builtin_scenario,
    builtin_toml,
    load_scenario,
    parse_scenario,
    resolve_scenario,
)
from ccmpc.sim.components import RunStatus
from ccmpc.sim.run import measure, write_run
from ccmpc.sim.simulate import RunResult, simulate

__version__ = "0.1.0"

__all__ = [
    "CGMRES",
    "OCP",
    "AdaptiveObstacleFilter",
    "BodyPrediction",
    "CcmpcError",
    "ConfigError",
    "ControlInfo",
    "ControlMode",
    "ControllerConfig",
    "DataError",
    "Estimate",
    "FormationMPC",
    "InputBound",
    "InvalidArgumentError",
    "ObstacleFilter",
    "ProblemDefinitionError",
    "Reference",
    "RunMetrics",
    "RunResult",
    "RunStatus",
    "Scenario",
    "ScenarioError",
    "SolverError",
    "SolverStatus",
    "StepInfo",
    "UsageError",
    "VehicleFilter",
    "__version__",
    "builtin_names",
    "builtin_scenario",
    "builtin_toml",
    "controller_for",
    "filter_for",
    "load_scenario",
    "load_trajectory",
    "make_controller",
    "measure",
    "parse_scenario",
    "reference_for",
    "resolve_scenario",
    "simulate",
    "tracker_for",
    "write_run",
]
