"""Controller configuration: four frozen sections, each validating itself.

* :class:`SolverSettings`: C/GMRES and its safeguards, the recovery, the
  handling of the inputs (bounds, held yaw);
* :class:`CostWeights`: the tracking and effort weights of eqs. 6-8;
* :class:`AvoidanceSettings`: the method (a name from
  :mod:`ccmpc.avoidance.registry`), delta, the deterministic distance, the
  barrier (eq. 11) and the penalty (eqs. 12-16);
* :class:`PredictionSettings`: how the other UAVs are predicted;
* :class:`NeighbourhoodSettings`: the fixed body slots of each UAV's OCP
  (docs/explanation/neighbourhoods.md);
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
from dataclasses import dataclass, field, fields
from typing import Any

from ccmpc.avoidance.barrier import PENALTY_FORMS
from ccmpc.avoidance.registry import get_method
from ccmpc.errors import ConfigError
from ccmpc.validation import Interval, check_fields

__all__ = [
    "AvoidanceSettings",
    "ConfigError",
    "ControllerConfig",
    "CostWeights",
    "Interval",
    "NeighbourhoodSettings",
    "PredictionSettings",
    "ReactiveSettings",
    "SolverSettings",
    "setting_interval",
]


def setting(default: Any, unit: str = "", *, sweep: bool = True, positive: bool = False,
            choices: tuple[str, ...] | None = None, minimum: int = 1, doc: str = "",
            interval: Interval | None = None) -> Any:  # fmt: skip
    """A configuration field: default, unit, whether ``--set`` may sweep it, and its
    constraint (``positive``: > 0, else >= 0 for numbers; ``choices`` for strings;
    ``minimum`` for integers).

    ``doc`` is the field's one-line description and ``interval`` the allowed range
    where it is narrower than ``positive`` / ``minimum`` say. :func:`_validate` checks
    every field against :func:`setting_interval`; the sections' ``__post_init__``
    check what involves two fields."""
    meta = {"unit": unit, "sweep": sweep, "positive": positive, "choices": choices,
            "minimum": minimum, "doc": doc, "interval": interval}  # fmt: skip
    return field(default=default, metadata=meta)


def setting_interval(f: dataclasses.Field) -> Interval | None:
    """The documented range of a numeric setting (of each entry for a tuple), or None
    for a boolean or a string."""
    if f.metadata.get("interval") is not None:
        return f.metadata["interval"]
    if f.metadata.get("choices") is not None or f.type in ("bool", "str"):
        return None
    if f.type == "int":
        return Interval(low=f.metadata.get("minimum", 1))
    return Interval(low=0.0, low_open=bool(f.metadata.get("positive")))


def _validate(section: Any) -> None:
    """The per-field checks every section shares (:func:`ccmpc.validation.check_fields`
    with the settings' ranges; ConfigError names the field)."""
    check_fields(section, interval_of=setting_interval)


@dataclass(frozen=True)
class SolverSettings:
    """C/GMRES (paper 4.1: T = 1 s, N = 100, Ts = 0.01 s), its safeguards and the
    recovery after a refused step (docs/explanation/solver.md has the measurements behind
    each default)."""

    horizon: float = setting(1.0, "s", positive=True, doc="prediction horizon T")
    steps: int = setting(
        100, "-",
        doc="stages N of the horizon; in a scenario, horizon / steps at most the vehicle "
        "model's fastest time constant",
    )  # fmt: skip
    sampling_time: float = setting(
        0.01, "s", positive=True, sweep=False,
        doc="control period Ts: the simulation's step and the continuation's Euler step",
    )  # fmt: skip
    zeta: float = setting(
        100.0, "1/s", positive=True,
        doc="stabilisation gain of dF/dt = -zeta F; zeta * sampling_time <= 1",
    )  # fmt: skip
    kmax: int = setting(
        5, "-",
        doc="GMRES iterations per control step; in a scenario with condensed single "
        "shooting, at most steps times the OCP's inputs",
    )  # fmt: skip
    alpha: float = setting(
        0.0, "1/s",
        doc="horizon growth rate, T(t) = T (1 - exp(-alpha t)); 0: the full horizon from "
        "the start, refined by Newton",
    )  # fmt: skip
    init_newton_iterations: int = setting(
        20, "-", minimum=0, sweep=False,
        doc="Newton-GMRES iterations of the initial solution at t = 0",
    )  # fmt: skip
    fd_epsilon: float = setting(
        1e-8, "-", positive=True, sweep=False,
        doc="forward-difference step of the Jacobian-vector products",
    )  # fmt: skip
    shooting: str = setting(
        "single", choices=("single", "multiple"),
        doc="single shooting (the inputs are the unknowns) or multiple shooting (inputs "
        "and states)",
    )  # fmt: skip
    condense_bounds: bool = setting(
        True,
        doc="single shooting: eliminate the dummy inputs and bound multipliers from the "
        "GMRES system (measured more robust)",
    )  # fmt: skip
    warm_start: bool = setting(
        True, doc="start GMRES from the previous step's dU/dt (False: from zero)"
    )
    # AutoGenU's dummy-input weight; 0.01 capped the bound multiplier at
    # w / (2 min_dummy) = 5, see docs/explanation/solver.md
    dummy_weight: float = setting(
        0.1, "-", positive=True, doc="weight of the dummy inputs of the input bounds"
    )
    bound_method: str = setting(
        "dummy", choices=("dummy", "fb"),
        doc="input bounds by dummy inputs (AutoGenU's) or by Fischer-Burmeister rows",
    )  # fmt: skip
    min_dummy: float = setting(
        1e-3, "-", doc="lower clip of the dummy inputs after each step (AutoGenU's default)"
    )
    fraction_to_boundary: float = setting(
        0.995, "-", interval=Interval(0.0, 1.0, high_open=True),
        doc="no dummy input or bound multiplier loses more than this fraction of its value "
        "in one step (0: off)",
    )  # fmt: skip
    input_step_limit: float = setting(
        0.0, "-",
        doc="largest change of a bounded input per step, as a fraction of its range (0: off)",
    )  # fmt: skip
    project_inputs: bool = setting(
        True, doc="bring bounded inputs that left their bounds back onto them after each step"
    )
    # 100 cut the paper scenario's recoveries from 22 to 2 in 20 runs and the
    # circle swap's from 17 to 6 (docs/explanation/solver.md)
    regularization: float = setting(
        100.0, "-",
        doc="Levenberg-Marquardt shift on the input rows of the GMRES matrix (0: off)",
    )  # fmt: skip
    max_residual: float = setting(
        1e4, "-", sweep=False, doc="||F|| above which a step is refused (DIVERGED)"
    )
    # normal flight and encounters never stay above unconverged_residual for 10
    # steps (docs/explanation/solver.md)
    unconverged_residual: float = setting(
        1e3, "-",
        doc="||F|| above this for unconverged_steps steps in a row: the continuation has "
        "lost the solution (UNCONVERGED) and the controller recovers from the plan of the "
        "last step that started at most this; below max_residual, or 0 (off)",
    )  # fmt: skip
    unconverged_steps: int = setting(
        10, "-",
        doc="steps in a row above unconverged_residual; unconverged_steps * sampling_time "
        "< horizon",
    )  # fmt: skip
    yaw_mode: str = setting(
        "hold", choices=("hold", "bounded"),
        doc="hold: the yaw command is 0 and no OCP input; bounded: an OCP input within "
        "+-max_yaw",
    )  # fmt: skip
    recovery_kmax: int = setting(
        20, "-", doc="GMRES iterations per Newton step of a recovery (after a refused step)"
    )
    recovery_iterations: int = setting(
        3, "-", sweep=False, doc="Newton iterations per control step of a recovery"
    )
    recovery_damping: float = setting(
        0.5, "-", positive=True, interval=Interval(0.0, 1.0, low_open=True),
        doc="Newton step length of a recovery",
    )  # fmt: skip
    recovery_max_steps: int = setting(
        50, "-", sweep=False,
        doc="control steps a recovery flies the shifted last good plan before braking",
    )  # fmt: skip
    recovery_residual: float = setting(
        1.0, "-", positive=True, sweep=False,
        doc="a recovery ends once ||F|| is at most the larger of this and recovery_factor "
        "times the median ||F|| of the last 50 nominal steps",
    )  # fmt: skip
    recovery_factor: float = setting(
        2.0, "-", positive=True, sweep=False,
        doc="see recovery_residual",
    )  # fmt: skip

    def __post_init__(self) -> None:
        _validate(self)
        if self.zeta * self.sampling_time > 1.0 + 1e-12:
            raise ConfigError("zeta", "zeta * sampling_time must be <= 1")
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
    paper's dynamic-obstacle scenario (docs/results/paper-reproduction.md); never
    tuned per method."""

    q_position: float = setting(1.0, "1/m^2", doc="position tracking weight q_p")
    q_velocity: float = setting(6.0, "s^2/m^2", doc="velocity weight q_v")
    q_acceleration: float = setting(
        0.01, "s^4/m^2", doc="acceleration weight q_a (models with an acceleration state)"
    )
    s_position: float = setting(1.0, "1/m^2", doc="terminal position weight")
    s_velocity: float = setting(6.0, "s^2/m^2", doc="terminal velocity weight")
    r_tilt: float = setting(1.0, "1/rad^2", doc="weight of the roll and pitch commands")
    r_yaw: float = setting(50.0, "1/rad^2", doc='weight of the yaw command (yaw_mode "bounded")')
    r_vertical: float = setting(0.5, "s^2/m^2", doc="weight of the climb-rate command")
    r_acceleration: float = setting(
        0.5, "s^4/m^2", doc="weight of the acceleration commands (double integrator)"
    )
    track_frame_velocity: bool = setting(
        False,
        doc="track the formation's velocity; False: velocity reference 0 (the paper's "
        "x^T Q x)",
    )  # fmt: skip

    def __post_init__(self) -> None:
        _validate(self)


@dataclass(frozen=True)
class AvoidanceSettings:
    """The avoidance method and its terms: delta (eqs. 9-10), d_safe (eq. 17), the
    barrier (eq. 11, relaxed below g_min) and the penalty (eqs. 12-16)."""

    method: str = setting(
        "ccmpc", sweep=False,
        doc="avoidance method, a name registered in ccmpc.avoidance.registry",
    )  # fmt: skip
    delta: float = setting(
        0.003, "-", interval=Interval(0.0, 0.5, low_open=True, high_open=True),
        doc="collision-probability threshold of the chance constraints (eqs. 9-10)",
    )  # fmt: skip
    d_safe: float = setting(
        0.3, "m", positive=True, doc="safety distance of the deterministic method (eq. 17)"
    )
    penalty_weight: float = setting(1.0, "-", doc="weight l1 of the penalty (eqs. 12-16)")
    penalty_form: str = setting(
        "softplus", choices=PENALTY_FORMS, doc="shape of the penalty of the safety region"
    )
    penalty_sharpness: float = setting(
        10.0, "-", positive=True,
        doc="k of the softplus penalty (at most 700, checked when the OCP is built)",
    )  # fmt: skip
    obstacle_safety_margin: tuple[float, float, float] = setting(
        (0.3, 0.3, 0.3), "m",
        doc="added to each obstacle's semi-axes (and the UAV's radius) for the penalty region",
    )  # fmt: skip
    uav_safety_margin: tuple[float, float, float] = setting(
        (0.1, 0.1, 0.1), "m",
        doc="added to the two radii, per axis, for the penalty region around another UAV",
    )  # fmt: skip
    barrier_weight: float = setting(0.02, "-", doc="weight l2 of the barrier (eq. 11)")
    barrier_g_min: float = setting(
        0.1, "-", positive=True, doc="g below which the barrier 1/g^2 is relaxed (quadratic)"
    )
    barrier_form: str = setting(
        "relaxed", choices=("relaxed", "raw"),
        doc="relaxed below barrier_g_min, or raw: the paper's 1/g^2",
    )  # fmt: skip
    delta_ceiling: float = setting(
        0.0, "-", interval=Interval(0.0, 0.5, high_open=True),
        doc="graceful infeasibility: where the chance margin leaves less than "
        "relaxation_clearance of free space now, delta is raised for that command as far "
        "as needed, at most to delta_ceiling (0: never; ccmpc.avoidance.risk_relaxation)",
    )  # fmt: skip
    relaxation_clearance: float = setting(
        0.05, "m", doc="free distance beyond the relaxed chance margin at the current step"
    )
    speed_lookahead: float = setting(
        0.25, "s", positive=True,
        doc="T of the speed-aware chance constraint (method ccmpc-speed-aware): each "
        "obstacle's constraint holds for the relative position extrapolated T ahead at the "
        "stage's relative velocity, with the covariance predicted T ahead",
    )  # fmt: skip

    def __post_init__(self) -> None:
        get_method(self.method)  # ConfigError("method", ...) naming the registered ones
        _validate(self)
        if 0.0 < self.delta_ceiling <= self.delta:
            raise ConfigError(
                "delta_ceiling",
                f"must be 0 (off) or above delta = {self.delta:g}, got {self.delta_ceiling:g}",
            )

    @property
    def erfinv_term(self) -> float:
        """erfinv(1 - 2 delta), the factor of the chance margin."""
        from scipy.special import erfinv

        return float(erfinv(1.0 - 2.0 * self.delta))


@dataclass(frozen=True)
class PredictionSettings:
    """How a UAV predicts the others: constant velocity from their estimates, with
    white-acceleration noise of this density."""

    neighbour_acceleration_std: float = setting(
        0.3, "m/s^2/sqrt(s)",
        doc="white-acceleration noise density of the constant-velocity prediction of the "
        "other UAVs",
    )  # fmt: skip

    def __post_init__(self) -> None:
        _validate(self)


@dataclass(frozen=True)
class NeighbourhoodSettings:
    """The body slots of each UAV's OCP (docs/explanation/neighbourhoods.md).

    The OCP holds at most ``obstacle_slots`` obstacles and ``neighbour_slots``
    other UAVs. A scene with no more bodies of either kind than slots gets the
    full OCP (every body in its own slot for the whole run, shapes compiled in:
    the problem without slots). Otherwise every step each UAV fills its
    slots with the nearest bodies within ``sensing_radius`` (surface distance, m,
    now) ranked by their closest approach over the horizon at constant velocity;
    a body holding a slot keeps it while it is within ``sensing_radius +
    slot_hysteresis`` and not beaten by more than ``slot_hysteresis`` (m) by a
    body outside the slots. Slots left empty carry an activity weight of 0.
    ``slot_mode = "always"`` uses the slotted OCP even when every body has a slot
    (``"auto"``, the default: only when some kind overflows its slots).
    """

    obstacle_slots: int = setting(2, "-", doc="obstacles an OCP holds (the paper's scenarios: 2)")
    neighbour_slots: int = setting(
        5, "-", doc="other UAVs an OCP holds (every built-in but the scale ones fits)"
    )
    sensing_radius: float = setting(
        3.0, "m", positive=True, doc="surface distance within which a body may take a slot"
    )
    slot_hysteresis: float = setting(
        0.3, "m", doc="a body keeps its slot within sensing_radius + this, unless beaten by more"
    )
    slot_mode: str = setting(
        "auto", choices=("auto", "always"),
        doc="auto: the slotted OCP only when some kind of body overflows its slots; always: "
        "the slotted OCP",
    )  # fmt: skip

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

    reactive_velocity_gain: float = setting(
        2.0, "1/s", positive=True, doc="gain of the velocity tracking of a reactive method"
    )
    reactive_position_gain: float = setting(
        1.0, "1/s", positive=True, doc="position gain of the preferred velocity"
    )
    reactive_max_speed: float = setting(1.0, "m/s", positive=True, doc="largest preferred speed")
    reactive_margin: float = setting(0.1, "m", doc="extra clearance around the UAV's radius")
    orca_time_horizon: float = setting(2.0, "s", positive=True, doc="ORCA's time horizon")
    orca_neighbour_distance: float = setting(
        5.0, "m", positive=True, doc="ORCA considers bodies within this distance"
    )
    potential_gain: float = setting(
        0.5, "m^3/s", positive=True, doc="gain of the potential field's repulsion"
    )
    potential_distance: float = setting(
        1.0, "m", positive=True, doc="d0: the repulsion acts within this distance of a surface"
    )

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

    Examples:
        >>> import ccmpc
        >>> config = ccmpc.ControllerConfig(method="deterministic", d_safe=0.4, kmax=10)
        >>> config.d_safe, config.avoidance.d_safe, config.solver.kmax
        (0.4, 0.4, 10)
        >>> ccmpc.ControllerConfig(delta=0.7)
        Traceback (most recent call last):
            ...
        ccmpc.errors.ConfigError: delta: must lie in (0, 0.5), got 0.7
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

    def with_method(self, method: str) -> ControllerConfig:
        """A copy with another avoidance method (ConfigError naming the registered
        ones if ``method`` is not one of them)."""
        return dataclasses.replace(
            self, avoidance=dataclasses.replace(self.avoidance, method=method)
        )

    def flat(self) -> dict[str, Any]:
        """Every setting by its flat name."""
        return {f.name: getattr(self, f.name) for f in self.setting_fields()}

    @property
    def erfinv_term(self) -> float:
        """erfinv(1 - 2 delta), the factor of the chance margin."""
        return self.avoidance.erfinv_term


def _rebuild(*sections: Any) -> ControllerConfig:
    return ControllerConfig(**dict(zip(_SECTIONS, sections, strict=True)))
