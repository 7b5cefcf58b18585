"""CCMPC: the paper's linearised chance constraints (eqs. 9-10) in the shared MPC."""

from ccmpc.avoidance.registry import AvoidanceMethod

ORDER = 0
METHOD = AvoidanceMethod(
    name="ccmpc",
    summary="chance-constrained MPC: margins from the predicted covariances (eqs. 9-10)",
    uses_covariance=True,
)
