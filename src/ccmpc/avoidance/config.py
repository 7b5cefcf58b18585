"""Controller configuration: four frozen sections, each validating itself.

* :class:`SolverSettings`: C/GMRES and its safeguards, the recovery, the
  handling of the inputs (bounds, held yaw);
* :class:`CostWeights`: the tracking and effort weights of eqs. 6-8;
* :class:`AvoidanceSettings`: the method (a name from
  :mod:`ccmpc.avoidance.registry`), delta, the deterministic distance, the
  barrier (eq. 11) and the penalty (eqs. 12-16);
* :class:`PredictionSettings`: how the other UAVs are predicted;
* :class:`NeighbourhoodSettings`: the fixed body slots of each UAV's OCP
  (docs/neighbourhoods.md);
* :class:`ReactiveSettings`: the reactive methods (ORCA, potential field).

:class:`ControllerConfig` holds one of each. It also takes and shows every
setting by its flat name (``ControllerConfig(kmax=10)``, ``config.kmax``),
because the scenario file's ``[controller]`` table and the sweep's
``--set controller.<name>`` use those names; each flat name belongs to exactly
one section. Each field says, in its metadata, whether ``--set`` may sweep it
(``sweep``): the numerical internals of the solver (finite-difference step,
refusal threshold, recovery bookkeeping) and the sampling time (the
simulation's step) are file-only settings.

A library caller gets the same checks as a scenario file: an invalid value
raises :class:`~ccmpc.errors.ConfigError` naming the field, at construction.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field, fields
from typing import Any

from ccmpc.avoidance.barrier import PENALTY_FORMS
from ccmpc.avoidance.registry import get_method
from ccmpc.errors import ConfigError

__all__ = [
    "AvoidanceSettings",
    "ConfigError",
    "ControllerConfig",
    "CostWeights",
    "NeighbourhoodSettings",
    "PredictionSettings",
    "ReactiveSettings",
    "SolverSettings",
]


def setting(default: Any, unit: str = "", *, sweep: bool = True, positive: bool = False,
            choices: tuple[str, ...] | None = None, minimum: int = 1) -> Any:  # fmt: skip
    """A configuration field: default, unit, whether ``--set`` may sweep it, and its
    constraint (``positive``: > 0, else >= 0 for numbers; ``choices`` for strings;
    ``minimum`` for integers)."""
    meta = {"unit": unit, "sweep": sweep, "positive": positive, "choices": choices,
            "minimum": minimum}  # fmt: skip
    return field(default=default, metadata=meta)


def _validate(section: Any) -> None:
    """The per-field checks every section shares (ConfigError names the field)."""
    for f in fields(section):
        value = getattr(section, f.name)
        meta = f.metadata
        if meta.get("choices") is not None:
            if value not in meta["choices"]:
                raise ConfigError(f.name, f"must be one of {', '.join(meta['choices'])}")
        elif isinstance(value, bool):
            continue
        elif isinstance(value, int):
            if value < meta.get("minimum", 1):
                raise ConfigError(f.name, f"must be an integer >= {meta['minimum']}, got {value}")
        elif isinstance(value, float):
            if not math.isfinite(value) or value < 0.0:
                raise ConfigError(f.name, f"must be finite and >= 0, got {value}")
            if meta.get("positive") and value <= 0.0:
                raise ConfigError(f.name, f"must be > 0, got {value}")
        elif isinstance(value, tuple) and any(not math.isfinite(v) or v < 0.0 for v in value):
            raise ConfigError(f.name, f"entries must be finite and >= 0, got {value}")


@dataclass(frozen=True)
class SolverSettings:
    """C/GMRES (paper 4.1: T = 1 s, N = 100, Ts = 0.01 s), its safeguards and the
    recovery after a refused step (docs/solver.md has the measurements behind
    each default)."""

    horizon: float = setting(1.0, "s", positive=True)
    steps: int = setting(100, "-")
    sampling_time: float = setting(0.01, "s", positive=True, sweep=False)
    zeta: float = setting(100.0, "1/s", positive=True)  # zeta * Ts <= 1
    kmax: int = setting(5, "-")
    alpha: float = setting(0.0, "1/s")  # 0: the full horizon from the start, refined by Newton
    init_newton_iterations: int = setting(20, "-", minimum=0, sweep=False)
    fd_epsilon: float = setting(1e-8, "-", positive=True, sweep=False)
    shooting: str = setting("single", choices=("single", "multiple"))
    condense_bounds: bool = setting(True)  # single shooting; measured more robust
    warm_start: bool = setting(True)
    # dummy-input weight of the input bounds (AutoGenU's; 0.01 capped the bound
    # multiplier at w / (2 min_dummy) = 5, see docs/solver.md)
    dummy_weight: float = setting(0.1, "-", positive=True)
    bound_method: str = setting("dummy", choices=("dummy", "fb"))
    min_dummy: float = setting(1e-3, "-")  # clip of the dummy inputs (AutoGenU's default)
    fraction_to_boundary: float = setting(0.995, "-")  # no v or mu loses more than this per step
    input_step_limit: float = setting(0.0, "-")  # largest input change per step / range (off)
    project_inputs: bool = setting(True)  # bounded inputs outside their bounds projected back
    # Levenberg-Marquardt shift on the input rows of the GMRES matrix (CGMRES
    # regularization): 100 cut the paper scenario's recoveries from 22 to 2 in 20
    # runs and the circle swap's from 17 to 6 (docs/solver.md)
    regularization: float = setting(100.0, "-")
    max_residual: float = setting(1e4, "-", sweep=False)  # ||F|| above which a step is refused
    # ||F|| above this for unconverged_steps steps in a row: the continuation has lost
    # the solution although every step was taken (status UNCONVERGED), so the
    # controller recovers from the plan of the last step that started at ||F|| at
    # most this (0 = off). Normal flight and encounters never stay above it for 10
    # steps (docs/solver.md)
    unconverged_residual: float = setting(1e3, "-")
    unconverged_steps: int = setting(10, "-")
    # "hold": the yaw command is 0 and no OCP input; "bounded": +-max_yaw
    yaw_mode: str = setting("hold", choices=("hold", "bounded"))
    # recovery: fly the shifted last good plan while damped Newton-GMRES re-converges
    recovery_kmax: int = setting(20, "-")  # GMRES iterations per recovery Newton step
    recovery_iterations: int = setting(3, "-", sweep=False)  # Newton iterations per step
    recovery_damping: float = setting(0.5, "-", positive=True)  # Newton step length
    recovery_max_steps: int = setting(50, "-", sweep=False)  # steps of the plan before braking
    recovery_residual: float = setting(1.0, "-", positive=True, sweep=False)  # ||F|| that ends it,
    recovery_factor: float = setting(2.0, "-", positive=True, sweep=False)  # or this x median
    # ||F|| of the last 50 nominal steps

    def __post_init__(self) -> None:
        _validate(self)
        if self.zeta * self.sampling_time > 1.0 + 1e-12:
            raise ConfigError("zeta", "zeta * sampling_time must be <= 1")
        if not self.fraction_to_boundary < 1.0:
            raise ConfigError("fraction_to_boundary", "must lie in [0, 1)")
        if self.recovery_damping > 1.0:
            raise ConfigError("recovery_damping", "must lie in (0, 1]")
        if self.unconverged_residual >= self.max_residual:
            raise ConfigError(
                "unconverged_residual",
                f"must be below max_residual ({self.max_residual:g}), or 0 (off): a step "
                "above max_residual is refused before it can count",
            )
        if self.unconverged_residual and self.unconverged_steps * self.sampling_time >= (
            self.horizon
        ):
            raise ConfigError(
                "unconverged_steps",
                "unconverged_steps * sampling_time must be shorter than the horizon: a "
                "recovery flies the plan of the last good step, which would have run out",
            )


@dataclass(frozen=True)
class CostWeights:
    """L = q_p |p - p_ref|^2 + q_v |v - v_ref|^2 + q_a |a|^2 + sum_b r_b |u_b|^2 + l1 P + l2 B
    (eqs. 6-8); the input weights r_b are chosen per input block by the vehicle
    model (``VehicleModel.input_weights``). Calibrated once for CCMPC on the
    paper's dynamic-obstacle scenario (docs/results.md); never tuned per method."""

    q_position: float = setting(1.0, "1/m^2")
    q_velocity: float = setting(6.0, "s^2/m^2")
    q_acceleration: float = setting(0.01, "s^4/m^2")  # models with an acceleration state
    s_position: float = setting(1.0, "1/m^2")  # terminal
    s_velocity: float = setting(6.0, "s^2/m^2")  # terminal
    r_tilt: float = setting(1.0, "1/rad^2")  # roll and pitch commands
    r_yaw: float = setting(50.0, "1/rad^2")  # yaw_mode "bounded" only
    r_vertical: float = setting(0.5, "s^2/m^2")  # climb-rate command
    r_acceleration: float = setting(0.5, "s^4/m^2")  # acceleration commands (double integrator)
    track_frame_velocity: bool = setting(False)  # False: velocity reference 0 (paper's x^T Q x)

    def __post_init__(self) -> None:
        _validate(self)


@dataclass(frozen=True)
class AvoidanceSettings:
    """The avoidance method and its terms: delta (eqs. 9-10), d_safe (eq. 17), the
    barrier (eq. 11, relaxed below g_min) and the penalty (eqs. 12-16)."""

    method: str = setting("ccmpc", sweep=False)  # a registered method (ccmpc.avoidance.registry)
    delta: float = setting(0.003, "-")  # collision-probability threshold, in (0, 0.5)
    d_safe: float = setting(0.3, "m", positive=True)  # deterministic safety distance
    penalty_weight: float = setting(1.0, "-")  # l1
    penalty_form: str = setting("softplus", choices=PENALTY_FORMS)
    penalty_sharpness: float = setting(10.0, "-", positive=True)  # k of the softplus
    obstacle_safety_margin: tuple[float, float, float] = setting((0.3, 0.3, 0.3), "m")
    uav_safety_margin: tuple[float, float, float] = setting((0.1, 0.1, 0.1), "m")
    barrier_weight: float = setting(0.02, "-")  # l2
    barrier_g_min: float = setting(0.1, "-", positive=True)
    barrier_form: str = setting("relaxed", choices=("relaxed", "raw"))  # raw: the paper's 1/g^2

    def __post_init__(self) -> None:
        get_method(self.method)  # ConfigError("method", ...) naming the registered ones
        _validate(self)
        if not 0.0 < self.delta < 0.5:
            raise ConfigError("delta", f"must lie in (0, 0.5), got {self.delta:g}")

    @property
    def erfinv_term(self) -> float:
        """erfinv(1 - 2 delta), the factor of the chance margin."""
        from scipy.special import erfinv

        return float(erfinv(1.0 - 2.0 * self.delta))


@dataclass(frozen=True)
class PredictionSettings:
    """How a UAV predicts the others: constant velocity from their estimates, with
    white-acceleration noise of this density."""

    neighbour_acceleration_std: float = setting(0.3, "m/s^2/sqrt(s)")

    def __post_init__(self) -> None:
        _validate(self)


@dataclass(frozen=True)
class NeighbourhoodSettings:
    """The body slots of each UAV's OCP (docs/neighbourhoods.md).

    The OCP holds at most ``obstacle_slots`` obstacles and ``neighbour_slots``
    other UAVs. A scene with no more bodies of either kind than slots gets the
    full OCP (every body in its own slot for the whole run, shapes compiled in:
    the problem as before the slots). Otherwise every step each UAV fills its
    slots with the nearest bodies within ``sensing_radius`` (surface distance, m,
    now) ranked by their closest approach over the horizon at constant velocity;
    a body holding a slot keeps it while it is within ``sensing_radius +
    slot_hysteresis`` and not beaten by more than ``slot_hysteresis`` (m) by a
    body outside the slots. Slots left empty carry an activity weight of 0.
    ``slot_mode = "always"`` uses the slotted OCP even when every body has a slot
    (``"auto"``, the default: only when some kind overflows its slots).
    """

    obstacle_slots: int = setting(2, "-")  # the paper's scenarios: 2 obstacles
    neighbour_slots: int = setting(5, "-")  # every built-in but the scale ones fits
    sensing_radius: float = setting(3.0, "m", positive=True)
    slot_hysteresis: float = setting(0.3, "m")
    slot_mode: str = setting("auto", choices=("auto", "always"))

    def __post_init__(self) -> None:
        _validate(self)


@dataclass(frozen=True)
class ReactiveSettings:
    """The reactive methods (``orca``, ``potential-field``): they choose a velocity,
    which each vehicle tracks with ``VehicleModel.track_velocity``.

    Preferred velocity v_pref = v_ref + reactive_position_gain (p_ref - p), at most
    reactive_max_speed; ORCA plans over ``orca_time_horizon`` with bodies within
    ``orca_neighbour_distance``; the potential field adds Khatib's repulsion
    potential_gain (1/d - 1/d0) / d^2 along the away direction within d0 =
    ``potential_distance`` of a body's surface. Both keep ``reactive_margin`` of
    extra clearance around the UAV's radius.
    """

    reactive_velocity_gain: float = setting(2.0, "1/s", positive=True)  # velocity tracking
    reactive_position_gain: float = setting(1.0, "1/s", positive=True)
    reactive_max_speed: float = setting(1.0, "m/s", positive=True)
    reactive_margin: float = setting(0.1, "m")
    orca_time_horizon: float = setting(2.0, "s", positive=True)
    orca_neighbour_distance: float = setting(5.0, "m", positive=True)
    potential_gain: float = setting(0.5, "m^3/s", positive=True)
    potential_distance: float = setting(1.0, "m", positive=True)

    def __post_init__(self) -> None:
        _validate(self)


_SECTIONS = {
    "solver": SolverSettings,
    "cost": CostWeights,
    "avoidance": AvoidanceSettings,
    "prediction": PredictionSettings,
    "neighbourhood": NeighbourhoodSettings,
    "reactive": ReactiveSettings,
}
#: flat setting name -> its section
_SECTION_OF = {f.name: s for s, cls in _SECTIONS.items() for f in fields(cls)}


@dataclass(frozen=True, init=False)
class ControllerConfig:
    """The four sections; flat names (``kmax``, ``delta``, ...) read and set them.

    ``ControllerConfig(solver=..., kmax=10)``: a flat keyword overrides its
    section's field; an unknown name raises ConfigError.
    """

    solver: SolverSettings
    cost: CostWeights
    avoidance: AvoidanceSettings
    prediction: PredictionSettings
    neighbourhood: NeighbourhoodSettings
    reactive: ReactiveSettings

    def __init__(
        self,
        solver: SolverSettings | None = None,
        cost: CostWeights | None = None,
        avoidance: AvoidanceSettings | None = None,
        prediction: PredictionSettings | None = None,
        reactive: ReactiveSettings | None = None,
        neighbourhood: NeighbourhoodSettings | None = None,
        **flat: Any,
    ) -> None:
        given = {"solver": solver, "cost": cost, "avoidance": avoidance,
                 "prediction": prediction, "reactive": reactive,
                 "neighbourhood": neighbourhood}  # fmt: skip
        changes: dict[str, dict[str, Any]] = {name: {} for name in _SECTIONS}
        for name, value in flat.items():
            if name not in _SECTION_OF:
                raise ConfigError(name, "unknown controller setting")
            changes[_SECTION_OF[name]][name] = value
        for name, cls in _SECTIONS.items():
            base = given[name]
            if base is None:
                section = cls(**changes[name])
            else:
                if not isinstance(base, cls):
                    raise ConfigError(name, f"expected a {cls.__name__}")
                section = dataclasses.replace(base, **changes[name]) if changes[name] else base
            object.__setattr__(self, name, section)

    def __getattr__(self, name: str) -> Any:
        section = _SECTION_OF.get(name)
        if section is None or name.startswith("_"):
            raise AttributeError(name)
        return getattr(object.__getattribute__(self, section), name)

    def __reduce__(self):
        return (_rebuild, tuple(getattr(self, name) for name in _SECTIONS))

    @staticmethod
    def setting_fields() -> list[dataclasses.Field]:
        """Every flat setting (the ``[controller]`` keys), in section order."""
        return [f for cls in _SECTIONS.values() for f in fields(cls)]

    @staticmethod
    def sweep_keys() -> list[str]:
        """The numeric settings ``--set controller.<name>`` may sweep."""
        return [
            f.name
            for f in ControllerConfig.setting_fields()
            if f.metadata.get("sweep") and f.type in ("float", "int")
        ]

    def flat(self) -> dict[str, Any]:
        """Every setting by its flat name."""
        return {f.name: getattr(self, f.name) for f in self.setting_fields()}

    @property
    def erfinv_term(self) -> float:
        """erfinv(1 - 2 delta), the factor of the chance margin."""
        return self.avoidance.erfinv_term


def _rebuild(*sections: Any) -> ControllerConfig:
    return ControllerConfig(**dict(zip(_SECTIONS, sections, strict=True)))
