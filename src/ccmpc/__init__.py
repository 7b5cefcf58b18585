"""ccmpc: chance-constrained MPC for multi-UAV formation flight, solved by C/GMRES.

The public API:

* :mod:`ccmpc.ocp` — generic symbolic optimal control problems and the
  C/GMRES solver (:class:`~ccmpc.ocp.OCP`, :class:`~ccmpc.ocp.CGMRES`).
* :mod:`ccmpc.errors` — the exception hierarchy.
"""

from ccmpc.errors import (
    CcmpcError,
    InvalidArgumentError,
    ProblemDefinitionError,
    ScenarioError,
    SolverError,
)
from ccmpc.ocp import CGMRES, OCP

__version__ = "0.1.0"

__all__ = [
    "CGMRES",
    "OCP",
    "CcmpcError",
    "InvalidArgumentError",
    "ProblemDefinitionError",
    "ScenarioError",
    "SolverError",
    "__version__",
]
