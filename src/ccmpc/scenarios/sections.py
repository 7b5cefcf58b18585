"""The sections of a scenario: frozen dataclasses that check themselves.

Each field that is a scenario key carries its documentation metadata
(:func:`scenario_key`: unit, description, allowed range or choices), and every
dataclass runs :func:`ccmpc.validation.check_fields` on it at construction, plus
the checks that involve two fields, so a scenario built in Python is checked like
one read from TOML. A refused value raises :class:`~ccmpc.errors.ConfigError`
naming the key relative to its section (``std[0]: must be >= 0, got -0.1``; for
:class:`Scenario`, relative to the file: ``plant.model: ...``); the TOML reader
(:mod:`ccmpc.scenarios.reader`) prefixes the file and the table. Every key, its
unit, range and default: docs/reference/scenario-keys.md.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ccmpc.avoidance.config import ControllerConfig
from ccmpc.avoidance.registry import get_method
from ccmpc.errors import ConfigError
from ccmpc.plants.perturbation import perturbable_fields
from ccmpc.validation import Interval, check_fields, check_integer
from ccmpc.vehicles import AttitudeMultirotor, VehicleModel
from ccmpc.world.motion_registry import MOTION_MODELS, PARAMETERS
from ccmpc.world.obstacles import Ellipsoid

__all__ = [
    "ESTIMATES",
    "NEIGHBOUR_SOURCES",
    "PLANT_MODELS",
    "CommunicationConfig",
    "FormationSpec",
    "NoiseConfig",
    "ObstacleSpec",
    "PlantConfig",
    "RandomTransitions",
    "Scenario",
    "SensingConfig",
    "SimulationConfig",
    "UAVSpec",
    "WindConfig",
    "key_metadata",
    "scenario_key",
]

#: names of ``[sensing] estimate``
ESTIMATES = ("kalman", "raw")

#: names of ``[communication] neighbours``
NEIGHBOUR_SOURCES = ("estimate", "plan")

#: names of ``[plant] model``
PLANT_MODELS = ("model", "rotorpy")

#: names of ``[[obstacle]] tracker``
TRACKERS = ("constant-velocity", "adaptive")

#: allowed ranges of the scenario keys (documentation metadata, see :func:`scenario_key`)
_AT_LEAST_0 = Interval(0.0)
_ABOVE_0 = Interval(0.0, low_open=True)
_FRACTION = Interval(0.0, 1.0, high_open=True)


def key_metadata(unit: str = "", doc: str = "", *, interval: Interval | None = None,
                 choices: tuple[str, ...] | None = None, toml_default: str | None = None,
                 toml_type: str | None = None) -> dict[str, Any]:  # fmt: skip
    """The documentation metadata of a scenario key (see :func:`scenario_key`), for a
    required field declared with :func:`dataclasses.field` itself."""
    return {"unit": unit, "doc": doc, "interval": interval, "choices": choices,
            "toml_default": toml_default, "toml_type": toml_type}  # fmt: skip


def scenario_key(default: Any = dataclasses.MISSING, unit: str = "", doc: str = "", *,
                 interval: Interval | None = None, choices: tuple[str, ...] | None = None,
                 toml_default: str | None = None, toml_type: str | None = None) -> Any:  # fmt: skip
    """A dataclass field that is a scenario key, with its documentation metadata: unit,
    one-line description, allowed range (of each entry, for 3 numbers) or choices;
    ``toml_default`` says what the reader puts in place of a key left out where that
    is not the field's default (a field without either is a required key), and
    ``toml_type`` what the file may hold where the field's type does not say it.

    The dataclass's ``__post_init__`` checks the value against the type, ``interval``
    and ``choices`` (:func:`ccmpc.validation.check_fields`)."""
    meta = key_metadata(unit, doc, interval=interval, choices=choices,
                        toml_default=toml_default, toml_type=toml_type)  # fmt: skip
    if default is dataclasses.MISSING:
        return field(metadata=meta)
    return field(default=default, metadata=meta)


@dataclass(frozen=True)
class FormationSpec:
    """The formation's virtual centre and the change of its offsets (``[formation]``)."""

    start: tuple[float, float, float] = scenario_key(
        (0.0, 0.0, 0.0), "m", "the formation centre at t = 0 (world frame)"
    )
    goal: tuple[float, float, float] = scenario_key(
        (0.0, 0.0, 0.0), "m", "where the centre moves to, in a straight line",
        toml_default="start",
    )  # fmt: skip
    speed: float = scenario_key(0.0, "m/s", "cruise speed of the centre", interval=_AT_LEAST_0)
    ramp_time: float = scenario_key(
        2.0, "s", "time the centre takes to reach its speed", interval=_ABOVE_0
    )
    endless: bool = scenario_key(
        False, doc="keep moving past the goal in its direction instead of stopping there"
    )
    change_start: float = scenario_key(
        0.0, "s", "when the offsets start moving to each UAV's target_offset",
        interval=_AT_LEAST_0,
    )  # fmt: skip
    change_duration: float = scenario_key(
        0.0, "s", "how long the offsets take to reach target_offset", interval=_AT_LEAST_0
    )

    def __post_init__(self) -> None:
        check_fields(self)


@dataclass(frozen=True)
class UAVSpec:
    """One UAV of the formation (``[[uav]]``)."""

    offset: tuple[float, float, float] = scenario_key(
        unit="m", doc="start position in the formation frame (relative to the centre)"
    )
    target_offset: tuple[float, float, float] = scenario_key(
        unit="m", doc="offset after the formation change", toml_default="offset"
    )
    radius: float = scenario_key(0.1, "m", "collision radius", interval=_ABOVE_0)

    def __post_init__(self) -> None:
        check_fields(self)


@dataclass(frozen=True)
class ObstacleSpec:
    """One ellipsoidal obstacle (``[[obstacle]]``); the motion parameters belong to
    one motion each (:data:`ccmpc.world.motion_registry.MOTION_MODELS`)."""

    center: tuple[float, float, float] = scenario_key(unit="m", doc="centre at t = 0 (world frame)")
    velocity: tuple[float, float, float] = scenario_key(
        unit="m/s", doc="velocity at t = 0", toml_default="[0, 0, 0]"
    )
    axes: tuple[float, float, float] = scenario_key(
        unit="m", doc="semi-axes of the ellipsoid", interval=_ABOVE_0
    )
    euler: tuple[float, float, float] = scenario_key(
        (0.0, 0.0, 0.0), "rad", "orientation: roll, pitch, yaw"
    )
    motion: str = scenario_key(
        "constant-velocity", doc="how the true obstacle moves (the paper's: constant velocity)",
        choices=tuple(MOTION_MODELS),
    )  # fmt: skip
    acceleration_std: float = scenario_key(
        0.0, "m/s^2/sqrt(s)",
        "velocity random walk of spectral density acceleration_std^2 (the tracker's own "
        "model; matched when equal to noise.obstacle_acceleration_std)",
        interval=_AT_LEAST_0,
    )  # fmt: skip
    manoeuvre_rate: float = scenario_key(
        0.0, "1/s", "mean manoeuvres per second (Poisson)", interval=_AT_LEAST_0
    )
    turn_std: float = scenario_key(
        0.0, "rad", "turn of the horizontal velocity per manoeuvre", interval=_AT_LEAST_0
    )
    speed_std: float = scenario_key(
        0.0, "m/s", "change of the horizontal speed per manoeuvre", interval=_AT_LEAST_0
    )
    measurement_std: float | None = scenario_key(
        None, "m", "noise of this obstacle's position measurements (unset: "
        "noise.obstacle_position_std)",
        interval=_AT_LEAST_0,
    )  # fmt: skip
    detection_probability: float = scenario_key(
        1.0, "-", "probability per control step that the obstacle is detected; a missed "
        "detection leaves its tracker predicting, so its covariance grows until the next",
        interval=Interval(0.0, 1.0, low_open=True),
    )  # fmt: skip
    tracker_acceleration_std: float | None = scenario_key(
        None, "m/s^2/sqrt(s)", "white-acceleration noise density of this obstacle's tracker "
        "(unset: noise.obstacle_acceleration_std)",
        interval=_AT_LEAST_0,
    )  # fmt: skip
    tracker: str = scenario_key(
        "constant-velocity", doc="the tracker's process-noise model: constant-velocity (a "
        "fixed density), or adaptive (the density raised while the innovations say the "
        "obstacle manoeuvres, see ccmpc.estimation.adaptive_tracker)",
        choices=TRACKERS,
    )  # fmt: skip

    def __post_init__(self) -> None:
        check_fields(self, skip=("motion",))
        if not isinstance(self.motion, str) or self.motion not in MOTION_MODELS:
            raise ConfigError(
                "motion", f"unknown motion {self.motion!r}; valid: {', '.join(MOTION_MODELS)}"
            )
        for name in PARAMETERS:
            if getattr(self, name) and name not in MOTION_MODELS[self.motion]:
                owner = next(m for m, ps in MOTION_MODELS.items() if name in ps)
                raise ConfigError(name, f"only for motion = {owner!r} (this is {self.motion!r})")

    def ellipsoid(self) -> Ellipsoid:
        """The obstacle's shape and constant-velocity path from t = 0 (its nominal
        motion; ``motion`` is applied by the simulation)."""
        return Ellipsoid(
            np.asarray(self.center), np.asarray(self.velocity), np.asarray(self.axes),
            np.asarray(self.euler),
        )  # fmt: skip


@dataclass(frozen=True)
class NoiseConfig:
    """Noise settings (paper 4.1 for the sensors; the rest documented choices)."""

    position_std: float = scenario_key(
        0.09, "m", "UAV position sensor noise, per axis", interval=_AT_LEAST_0
    )
    velocity_std: float = scenario_key(
        0.09, "m/s", "UAV velocity sensor noise (x, y lagged; z), per axis",
        interval=_AT_LEAST_0,
    )  # fmt: skip
    process_acceleration_std: float = scenario_key(
        0.01, "m/s^2", "UAV process noise on its acceleration states, per control step",
        interval=_AT_LEAST_0,
    )  # fmt: skip
    obstacle_position_std: float = scenario_key(
        0.09, "m", "noise of the obstacle position measurements", interval=_AT_LEAST_0
    )
    obstacle_acceleration_std: float = scenario_key(
        0.1, "m/s^2/sqrt(s)",
        "white-acceleration noise of the obstacle tracker's model: how unpredictable the "
        "controller takes obstacles to be",
        interval=_AT_LEAST_0,
    )  # fmt: skip
    obstacle_initial_velocity_std: float = scenario_key(
        1.0, "m/s", "the tracker's prior standard deviation of an obstacle's velocity",
        interval=_AT_LEAST_0,
    )  # fmt: skip

    def __post_init__(self) -> None:
        check_fields(self)


@dataclass(frozen=True)
class SimulationConfig:
    """The simulation's integration (``[simulation]``)."""

    plant_substeps: int = scenario_key(
        5, "-", "RK4 steps of the model plant per control period", interval=Interval(1)
    )

    def __post_init__(self) -> None:
        check_fields(self)


@dataclass(frozen=True)
class PlantConfig:
    """The true vehicle (see the module docs, ``[plant]``).

    Attributes:
        model: ``"model"`` (the vehicle model, RK4) or ``"rotorpy"`` (rigid body).
        parameter_perturbation: fraction f in [0, 1): true parameters scaled by
            1 + f U(-1, 1) per UAV (-).
        substeps: RotorPy sub-periods per control period (>= 1).
    """

    model: str = scenario_key(
        "model", doc="the true vehicle: the vehicle model integrated by RK4, or RotorPy's "
        "rigid body (optional dependency, attitude-multirotor only)",
        choices=PLANT_MODELS,
    )  # fmt: skip
    parameter_perturbation: float = scenario_key(
        0.0, "-", "each physical parameter of the true plant scaled by 1 + f U(-1, 1), per "
        "UAV, seeded",
        interval=_FRACTION,
    )  # fmt: skip
    substeps: int = scenario_key(
        1, "-", "RotorPy sub-periods per control period for its thrust loop (the model "
        "plant uses simulation.plant_substeps)",
        interval=Interval(1),
    )  # fmt: skip

    def __post_init__(self) -> None:
        check_fields(self)


@dataclass(frozen=True)
class WindConfig:
    """Mean wind plus Ornstein-Uhlenbeck gusts (``[wind]``).

    Attributes:
        mean: mean air velocity (m/s, world frame).
        std: stationary gust standard deviation per axis (m/s).
        time_constant: gust correlation time (s).
    """

    mean: tuple[float, float, float] = scenario_key(
        (0.0, 0.0, 0.0), "m/s", "mean air velocity (world frame)"
    )
    std: tuple[float, float, float] = scenario_key(
        (0.0, 0.0, 0.0), "m/s", "stationary standard deviation of the Ornstein-Uhlenbeck "
        "gust, per axis (one number: the same on every axis)",
        interval=_AT_LEAST_0, toml_type="number or 3 numbers",
    )  # fmt: skip
    time_constant: float = scenario_key(
        2.0, "s", "correlation time of the gusts", interval=_ABOVE_0
    )

    def __post_init__(self) -> None:
        check_fields(self)

    @property
    def active(self) -> bool:
        return any(self.mean) or any(self.std)


@dataclass(frozen=True)
class SensingConfig:
    """Degraded UAV sensing (``[sensing]``).

    Attributes:
        latency_steps: readings are of the state this many control steps ago.
        dropout_probability: probability per step that a reading is lost.
        estimate: what the controller is given, ``"kalman"`` (the filter's
            estimate) or ``"raw"`` (the latest readings, covariance R).
    """

    latency_steps: int = scenario_key(
        0, "control steps", "each reading is of the state this many steps ago (the filter "
        "is not told)",
        interval=Interval(0),
    )  # fmt: skip
    dropout_probability: float = scenario_key(
        0.0, "-", "a reading is lost with this probability per step (the filter only "
        "predicts)",
        interval=_FRACTION,
    )  # fmt: skip
    estimate: str = scenario_key(
        "kalman", doc="what the controller is given: the filter's estimate, or raw: the "
        "latest reading of every measured entry with the sensors' R as its covariance",
        choices=ESTIMATES,
    )  # fmt: skip

    def __post_init__(self) -> None:
        check_fields(self)


@dataclass(frozen=True)
class CommunicationConfig:
    """How the UAVs share what the others predict of them (``[communication]``).

    Attributes:
        neighbours: ``"estimate"`` (shared estimates, constant velocity) or
            ``"plan"`` (shared last plans).
        delay: s a message takes, rounded up to control periods (>= 0).
        loss: probability that one message on one link is lost, in [0, 1).
    """

    neighbours: str = scenario_key(
        "estimate", doc="what the UAVs share: their estimates (predicted at constant "
        "velocity), or plan: their last plans (the distributed mode)",
        choices=NEIGHBOUR_SOURCES,
    )  # fmt: skip
    delay: float = scenario_key(
        0.0, "s", "a message is used this much later, rounded up to control periods",
        interval=_AT_LEAST_0,
    )  # fmt: skip
    loss: float = scenario_key(
        0.0, "-", "each message on each link is lost with this probability, seeded (the "
        "receiver keeps the newest message it got)",
        interval=_FRACTION,
    )  # fmt: skip

    def __post_init__(self) -> None:
        check_fields(self)

    @property
    def instant(self) -> bool:
        """Estimates shared at once and never lost (the paper's set-up)."""
        return self.neighbours == "estimate" and self.delay == 0.0 and self.loss == 0.0


@dataclass(frozen=True)
class RandomTransitions:
    """Random start and goal points on a grid in a box (``[random_transitions]``).

    Attributes:
        count: number of UAVs.
        box_min, box_max: the box's corners (m, formation frame).
        spacing: grid spacing (m), the smallest start-start and goal-goal distance.
        radius: every UAV's radius (m).
    """

    count: int = scenario_key(unit="UAVs", doc="number of UAVs", interval=Interval(1))
    box_min: tuple[float, float, float] = scenario_key(
        unit="m", doc="lower corner of the box (formation frame)"
    )
    box_max: tuple[float, float, float] = scenario_key(
        unit="m", doc="upper corner of the box, each entry >= box_min's"
    )
    spacing: float = scenario_key(
        unit="m", doc="grid of the candidate points: also the smallest distance between two "
        "starts or two goals; more than two radii",
        interval=_ABOVE_0,
    )  # fmt: skip
    radius: float = scenario_key(0.1, "m", "every UAV's collision radius", interval=_ABOVE_0)

    def __post_init__(self) -> None:
        check_fields(self)
        for i, (lo, hi) in enumerate(zip(self.box_min, self.box_max, strict=True)):
            if hi < lo:
                raise ConfigError(f"box_max[{i}]", f"must be >= box_min[{i}] = {lo:g}")
        n = len(self.grid())
        if self.count > n:
            raise ConfigError("count", f"{self.count} UAVs but only {n} grid points in the box")
        if 2 * self.radius >= self.spacing:
            raise ConfigError("spacing", f"must exceed two radii ({2 * self.radius:g} m)")

    def grid(self) -> np.ndarray:
        """(n, 3) the grid points in the box (m), from box_min in steps of spacing."""
        axes = [np.arange(lo, hi + 1e-9 * max(1.0, abs(hi)), self.spacing)
                for lo, hi in zip(self.box_min, self.box_max, strict=True)]  # fmt: skip
        return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)

    def draw(self, seed: int) -> tuple[UAVSpec, ...]:
        """The UAVs for ``seed``: starts and goals drawn without replacement from
        :meth:`grid` by the 9th child of ``SeedSequence(seed)`` (the run's eight
        streams are the first eight, so no run stream is reused); ConfigError naming
        ``seed`` unless it is an integer >= 0."""
        seed = check_integer("seed", seed, Interval(0))
        rng = np.random.default_rng(np.random.SeedSequence(seed).spawn(9)[8])
        points = self.grid()
        starts = points[rng.choice(len(points), self.count, replace=False)]
        goals = points[rng.choice(len(points), self.count, replace=False)]
        return tuple(
            UAVSpec(
                (float(a[0]), float(a[1]), float(a[2])),
                (float(b[0]), float(b[1]), float(b[2])),
                self.radius,
            )
            for a, b in zip(starts, goals, strict=True)
        )


@dataclass(frozen=True)
class Scenario:
    """A validated scenario.

    Examples:
        >>> import ccmpc
        >>> scenario = ccmpc.builtin_scenario("paper-dynamic-obstacles")
        >>> len(scenario.uavs), len(scenario.obstacles), scenario.duration
        (3, 2, 30.0)
        >>> scenario.controller.method, scenario.controller.delta
        ('ccmpc', 0.003)
    """

    name: str = field(metadata=key_metadata(doc="a short name for the scenario (non-empty)"))
    duration: float = field(
        metadata=key_metadata(unit="s", doc="simulated time", interval=_ABOVE_0)
    )
    formation: FormationSpec
    uavs: tuple[UAVSpec, ...]
    obstacles: tuple[ObstacleSpec, ...] = ()
    noise: NoiseConfig = field(default_factory=NoiseConfig)
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    simulation: SimulationConfig = field(default_factory=SimulationConfig)
    vehicle: VehicleModel = field(default_factory=AttitudeMultirotor)
    plant: PlantConfig = field(default_factory=PlantConfig)
    wind: WindConfig = field(default_factory=WindConfig)
    sensing: SensingConfig = field(default_factory=SensingConfig)
    communication: CommunicationConfig = field(default_factory=CommunicationConfig)
    seed: int = scenario_key(
        1, "-", "noise seed of a run that gives none (`--seed`)", interval=Interval(0)
    )
    source: str = "<built-in>"
    random_transitions: RandomTransitions | None = None

    def __post_init__(self) -> None:
        check_fields(self)
        if not self.name:
            raise ConfigError("name", f"expected a non-empty string, got {self.name!r}")
        _check_sections(self)
        object.__setattr__(self, "uavs", tuple(self.uavs))
        object.__setattr__(self, "obstacles", tuple(self.obstacles))
        if not self.uavs:
            raise ConfigError("uav", "at least one [[uav]] table is required")
        _check_horizon_grid(self.controller, self.vehicle)
        if self.plant.model == "rotorpy" and not isinstance(self.vehicle, AttitudeMultirotor):
            raise ConfigError("plant.model", "'rotorpy' flies the attitude-multirotor vehicle only")
        if (
            self.plant.parameter_perturbation > 0
            and self.plant.model == "model"
            and not perturbable_fields(self.vehicle)
        ):
            raise ConfigError(
                "plant.parameter_perturbation",
                f"the {self.vehicle.name} model has no parameter to perturb",
            )

    def replace(self, **changes: Any) -> Scenario:
        return dataclasses.replace(self, **changes)

    def for_seed(self, seed: int) -> Scenario:
        """The scenario as a run with ``seed`` flies it: with ``[random_transitions]``
        the UAVs drawn for that seed, else the scenario itself."""
        if self.random_transitions is None:
            return self
        return self.replace(uavs=self.random_transitions.draw(seed))


#: the type of each section of a Scenario
_SECTION_TYPES: tuple[tuple[str, type | tuple[type, ...]], ...] = (
    ("formation", FormationSpec),
    ("noise", NoiseConfig),
    ("controller", ControllerConfig),
    ("simulation", SimulationConfig),
    ("vehicle", VehicleModel),
    ("plant", PlantConfig),
    ("wind", WindConfig),
    ("sensing", SensingConfig),
    ("communication", CommunicationConfig),
    ("random_transitions", (RandomTransitions, type(None))),
)


def _check_sections(scenario: Scenario) -> None:
    """Each section of ``scenario`` of its type, each UAV a UAVSpec, each obstacle an
    ObstacleSpec (ConfigError naming the key)."""
    for key, kind in _SECTION_TYPES:
        value = getattr(scenario, key)
        if not isinstance(value, kind):
            raise ConfigError(key, f"expected a {_kind_name(kind)}, got {type(value).__name__}")
    for key, items, kind in (("uav", scenario.uavs, UAVSpec),
                             ("obstacle", scenario.obstacles, ObstacleSpec)):  # fmt: skip
        if not isinstance(items, tuple | list):
            raise ConfigError(key, f"expected a tuple of {kind.__name__}")
        for i, item in enumerate(items):
            if not isinstance(item, kind):
                raise ConfigError(f"{key}[{i}]", f"expected a {kind.__name__}")


def _check_horizon_grid(config: ControllerConfig, vehicle: VehicleModel) -> None:
    """The horizon's grid against the vehicle model, for the MPC methods (a reactive
    method builds no OCP): a stage (horizon / steps, s) no longer than the model's
    fastest time constant, since the OCP predicts by explicit Euler over one stage
    (for a model without time constant, such as the double integrator, only the
    controller's own checks apply); and, in condensed single shooting, whose GMRES
    unknowns are the OCP's inputs of every stage, ``kmax`` at most their number.
    ConfigError naming ``controller.steps`` or ``controller.kmax``."""
    if get_method(config.method).collision is None:
        return
    stage = config.horizon / config.steps
    tau = vehicle.fastest_time_constant
    if tau is not None and stage > tau * (1.0 + 1e-9):
        raise ConfigError(
            "controller.steps",
            f"{config.steps} stages over the {config.horizon:g} s horizon are "
            f"{stage:g} s each, longer than the {vehicle.name} model's fastest time "
            f"constant ({tau:g} s), which the Euler prediction of one stage cannot "
            f"follow: at least {math.ceil(config.horizon / tau - 1e-9)} steps",
        )
    held = _held_inputs(config, vehicle)
    inputs = sum(b.size for b in vehicle.input.blocks if b.name not in held)
    unknowns = config.steps * inputs
    if config.shooting == "single" and config.condense_bounds and config.kmax > unknowns:
        raise ConfigError(
            "controller.kmax",
            f"{config.kmax} GMRES iterations for {unknowns} unknowns ({config.steps} "
            f"stages x {inputs} inputs): at most {unknowns}",
        )


def _held_inputs(config: ControllerConfig, vehicle: VehicleModel) -> set[str]:
    """The input blocks left out of the OCP (held at 0): the vehicle's holdable ones
    with ``yaw_mode = "hold"``."""
    return set(vehicle.holdable_inputs) if config.yaw_mode == "hold" else set()


def _kind_name(kind: type | tuple[type, ...]) -> str:
    return kind[0].__name__ if isinstance(kind, tuple) else kind.__name__
