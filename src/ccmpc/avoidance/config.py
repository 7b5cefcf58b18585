"""Controller configuration (frozen): everything CCMPC and deterministic MPC share,
plus the one switch that differs (``method``)."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from ccmpc.avoidance.barrier import PENALTY_FORMS
from ccmpc.avoidance.registry import get_method
from ccmpc.errors import ConfigError

__all__ = ["ConfigError", "ControllerConfig"]

_CHOICES = {
    "barrier_form": ("relaxed", "raw"),
    "penalty_form": PENALTY_FORMS,
    "shooting": ("single", "multiple"),
    "bound_method": ("dummy", "fb"),
    "yaw_mode": ("hold", "bounded"),
}
#: fields that must be > 0 (the other numbers must be >= 0)
_POSITIVE = (
    "horizon", "sampling_time", "zeta", "fd_epsilon", "barrier_g_min", "dummy_weight",
    "recovery_damping", "recovery_residual", "recovery_factor", "penalty_sharpness", "d_safe",
)  # fmt: skip


@dataclass(frozen=True)
class ControllerConfig:
    """Settings of the per-UAV OCP and of C/GMRES (units in the comments).

    The two methods share every field except ``method``: the comparison
    isolates the constraint type, as the paper intends. The weights were
    calibrated once for CCMPC on the paper's dynamic-obstacle scenario
    (docs/results.md) and are never tuned per method.
    """

    method: str = "ccmpc"  # "ccmpc" (eqs. 9-11) or "deterministic" (eq. 17)
    delta: float = 0.003  # collision-probability threshold delta_r = delta_o
    # C/GMRES (paper 4.1: T = 1 s, N = 100, Ts = 0.01 s)
    horizon: float = 1.0  # s
    steps: int = 100
    sampling_time: float = 0.01  # s
    zeta: float = 100.0  # 1/s, zeta * Ts <= 1
    kmax: int = 5
    alpha: float = 0.0  # 1/s; 0: the full horizon from the start, refined by Newton
    init_newton_iterations: int = 20  # Newton-GMRES iterations after each (re)initialisation
    fd_epsilon: float = 1e-8
    shooting: str = "single"  # "single" | "multiple": measured, see docs/solver.md
    condense_bounds: bool = True  # single shooting; see ccmpc.ocp.CGMRES (measured more robust)
    warm_start: bool = True  # see ccmpc.ocp.CGMRES
    dummy_weight: float = 0.1  # dummy-input weight of the input bounds (AutoGenU's; see
    # docs/solver.md: 0.01 capped the bound multiplier at w / (2 min_dummy) = 5)
    bound_method: str = "dummy"  # input bounds: "dummy" (AutoGenU's dummy inputs) | "fb"
    min_dummy: float = 1e-3  # clip of the dummy inputs (AutoGenU's default)
    fraction_to_boundary: float = 0.995  # per step, no v or mu loses more than this fraction
    input_step_limit: float = 0.0  # largest input change per step, fraction of its range (off)
    max_residual: float = 1e4  # ||F|| above which a step is refused (typical: 1-300)
    # recovery after a refused step: fly the shifted last good plan while damped
    # Newton-GMRES re-converges from it; brake only when the plan runs out
    recovery_kmax: int = 20  # GMRES iterations per recovery Newton step
    recovery_iterations: int = 3  # Newton iterations per control step in recovery
    recovery_damping: float = 0.5  # Newton step length in recovery
    recovery_max_steps: int = 50  # control steps of the shifted plan before braking
    recovery_residual: float = 1.0  # ||F|| at which recovery ends ...
    recovery_factor: float = 2.0  # ... or this factor times the median ||F|| of the last
    # 50 nominal steps
    # cost (eqs. 6-8): L = q_p |p - p_ref|^2 + q_v |v|^2 + q_a |a|^2 + u^T R u + l1 P + l2 B
    q_position: float = 1.0  # 1/m^2
    q_velocity: float = 6.0  # s^2/m^2
    q_acceleration: float = 0.01  # s^4/m^2
    s_position: float = 1.0  # terminal, 1/m^2
    s_velocity: float = 6.0  # terminal, s^2/m^2
    r_tilt: float = 1.0  # 1/rad^2, roll and pitch commands
    r_yaw: float = 50.0  # 1/rad^2, yaw_mode "bounded" only
    yaw_mode: str = "hold"  # "hold": psi_c = 0, not an OCP input; "bounded": +-max_yaw
    r_vertical: float = 0.5  # s^2/m^2
    track_frame_velocity: bool = False  # False: velocity reference 0 (paper's x^T Q x)
    # penalty (eqs. 12-16)
    penalty_weight: float = 1.0  # l1
    penalty_form: str = "softplus"  # "softplus" | "hinge2" | "literal"
    penalty_sharpness: float = 10.0  # k of the softplus
    obstacle_safety_margin: tuple[float, float, float] = (0.3, 0.3, 0.3)  # d^a, d^b, d^c, m
    uav_safety_margin: tuple[float, float, float] = (0.1, 0.1, 0.1)  # m
    # barrier (eq. 11, relaxed below g_min)
    barrier_weight: float = 0.02  # l2
    barrier_g_min: float = 0.1
    barrier_form: str = "relaxed"  # "relaxed" (C2 below g_min) | "raw" (the paper's 1/g^2)
    # deterministic constraint (eq. 17)
    d_safe: float = 0.3  # m
    # prediction of the other UAVs (constant velocity from their estimates)
    neighbour_acceleration_std: float = 0.3  # m/s^2/sqrt(s)

    def __post_init__(self) -> None:
        """Validate every field (ConfigError names the field); a library caller gets
        the same checks as a scenario file or ``--set``."""
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name == "method":
                get_method(value)  # ConfigError("method", ...) naming the registered ones
            elif f.name in _CHOICES:
                if value not in _CHOICES[f.name]:
                    raise ConfigError(f.name, f"must be one of {', '.join(_CHOICES[f.name])}")
            elif isinstance(value, bool):
                continue
            elif isinstance(value, int):
                if value < 1 and f.name != "init_newton_iterations":
                    raise ConfigError(f.name, f"must be a positive integer, got {value}")
                if value < 0:
                    raise ConfigError(f.name, f"must be >= 0, got {value}")
            elif isinstance(value, float):
                if not math.isfinite(value) or value < 0.0:
                    raise ConfigError(f.name, f"must be finite and >= 0, got {value}")
                if f.name in _POSITIVE and value <= 0.0:
                    raise ConfigError(f.name, f"must be > 0, got {value}")
            elif isinstance(value, tuple) and any(not math.isfinite(v) or v < 0.0 for v in value):
                raise ConfigError(f.name, f"entries must be finite and >= 0, got {value}")
        if not 0.0 < self.delta < 0.5:
            raise ConfigError("delta", f"must lie in (0, 0.5), got {self.delta:g}")
        if self.zeta * self.sampling_time > 1.0 + 1e-12:
            raise ConfigError("zeta", "zeta * sampling_time must be <= 1")
        if not self.fraction_to_boundary < 1.0:
            raise ConfigError("fraction_to_boundary", "must lie in [0, 1)")
        if self.recovery_damping > 1.0:
            raise ConfigError("recovery_damping", "must lie in (0, 1]")

    @property
    def erfinv_term(self) -> float:
        """erfinv(1 - 2 delta), the factor of the chance margin."""
        from scipy.special import erfinv

        return float(erfinv(1.0 - 2.0 * self.delta))
