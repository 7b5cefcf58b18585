"""Scenario files (TOML): strict validation with errors that name the key.

Every key, its unit, range and default: docs/reference/scenario-keys.md.

Top level: ``name`` (str), ``duration`` (s, > 0), ``seed`` (int, optional),
tables ``[formation]``, ``[noise]``, ``[controller]``, ``[simulation]`` and
arrays of tables ``[[uav]]`` (at least one) and ``[[obstacle]]``.

* ``[formation]``: ``start``, ``goal`` (m, 3 numbers), ``speed`` (m/s, >= 0),
  ``ramp_time`` (s, > 0, default 2), ``endless`` (bool: keep moving past goal
  in its direction), ``change_start``, ``change_duration`` (s, >= 0: when the
  offsets move to ``target_offset``).
* ``[[uav]]``: ``offset`` (m), ``target_offset`` (m, default offset),
  ``radius`` (m, > 0, default 0.1).
* ``[[obstacle]]``: ``center`` (m), ``velocity`` (m/s, at t = 0), ``axes`` (m, > 0),
  ``euler`` (rad, roll pitch yaw, default 0), ``motion`` (how the true obstacle
  moves, :mod:`ccmpc.world.motion_registry`; default ``"constant-velocity"``,
  the paper's) and its parameters, each allowed only with its motion:

  - ``motion = "white-noise"``: ``acceleration_std`` (m/s^2/sqrt(s), >= 0,
    default 0): velocity random walk of spectral density acceleration_std^2,
    the tracker's own model (matched when equal to
    ``noise.obstacle_acceleration_std``);
  - ``motion = "manoeuvring"``: ``manoeuvre_rate`` (1/s, >= 0, default 0: mean
    manoeuvres per second, Poisson), ``turn_std`` (rad, >= 0, default 0: the
    horizontal velocity's turn per manoeuvre), ``speed_std`` (m/s, >= 0,
    default 0: the horizontal speed's change per manoeuvre).
* ``[noise]``: ``position_std`` (m), ``velocity_std`` (m/s) of the UAV sensors
  (paper: 0.09 both), ``process_acceleration_std`` (m/s^2 per step: the UAV
  process noise on its acceleration states), ``obstacle_position_std`` (m),
  ``obstacle_acceleration_std`` (m/s^2/sqrt(s): the obstacle tracker's
  white-acceleration model noise, i.e. how unpredictable the controller takes
  obstacles to be; the simulated obstacles move at constant velocity),
  ``obstacle_initial_velocity_std`` (m/s, default 1: the tracker's prior std of
  an obstacle's velocity, which it starts not knowing), all >= 0.
* ``[controller]``: any setting of :class:`~ccmpc.avoidance.config.ControllerConfig`
  by its flat name (each belongs to one of its four sections).
* ``[simulation]``: ``plant_substeps`` (RK4 steps per control period, >= 1).
* ``[plant]`` (the true vehicle, :mod:`ccmpc.plants`): ``model`` (``"model"``,
  the vehicle model itself integrated by RK4, default; or ``"rotorpy"``,
  RotorPy's rigid body, optional dependency, attitude-multirotor only),
  ``parameter_perturbation`` (fraction in [0, 1), default 0: each physical
  parameter of the true plant scaled by 1 + f U(-1, 1), per UAV, seeded),
  ``substeps`` (RotorPy sub-periods per control period for its thrust loop,
  >= 1, default 1; the model plant uses ``simulation.plant_substeps``).
* ``[wind]`` (:mod:`ccmpc.plants.wind`; acts on the model plant as drag
  towards the air velocity, on RotorPy through its aerodynamics): ``mean`` (m/s,
  3 numbers, default 0), ``std`` (m/s, >= 0, one number or 3, default 0: the
  stationary standard deviation of the Ornstein-Uhlenbeck gust per axis),
  ``time_constant`` (s, > 0, default 2: the gust correlation time). Off when
  the mean and std are all zero.
* ``[sensing]`` (the UAVs' own sensors, :mod:`ccmpc.sensors.degraded`):
  ``latency_steps`` (control steps, integer >= 0, default 0: each reading is of
  the state that many steps ago, the filter is not told), ``dropout_probability``
  (in [0, 1), default 0: a reading is lost with this probability per step and
  the filter only predicts), ``estimate`` (``"kalman"``, default: the filter's
  estimate; or ``"raw"``: a deliberately weak estimate, the latest reading of
  every measured entry with the sensors' R as its covariance,
  :mod:`ccmpc.estimation.raw_estimate`).
* ``[communication]`` (how each UAV learns about the others,
  :mod:`ccmpc.sim.communication`, docs/explanation/communication.md): ``neighbours``
  (``"estimate"``, default: the others' shared estimates, predicted at constant
  velocity; or ``"plan"``: their shared last plans, the distributed mode),
  ``delay`` (s, >= 0, default 0: a message is used this much later, rounded up
  to control periods), ``loss`` (in [0, 1), default 0: each message on each
  link is lost with this probability, seeded; the receiver keeps the newest
  message it got).
* ``[random_transitions]`` (instead of ``[[uav]]``; DMPC / mrca-mav style
  random transitions, docs/explanation/neighbourhoods.md): ``count`` (UAVs, integer >= 1),
  ``box_min``, ``box_max`` (m, the corners of the box, in the formation frame),
  ``spacing`` (m, > 0: the grid of candidate points, which is also the smallest
  distance between two starts or two goals), ``radius`` (m, > 0, default 0.1).
  Each UAV's start (its ``offset``) and goal (its ``target_offset``) are drawn
  without replacement from the grid points in the box, seeded by the run's seed
  (:meth:`Scenario.for_seed`; the scenario's ``seed`` when parsed), so that
  every seed of a Monte Carlo gives another layout; the UAVs move between them
  with ``[formation] change_start`` and ``change_duration``.
* ``[vehicle]``: ``model`` (``attitude-multirotor``, the paper's eq. 1 and the
  default, or ``double-integrator``) and any parameter of that model's class
  (:mod:`ccmpc.vehicles`), e.g. ``max_tilt``; each UAV's ``radius`` is its own.

Unknown keys, wrong types, NaN or infinite numbers, negative radii or axes and
an empty UAV list are errors; nothing is silently defaulted that was given.

About 540 lines: one strict reader for every table of the file, each error naming its key; the
tables' readers are separate functions.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, cast

import numpy as np

from ccmpc.avoidance.config import ControllerConfig, Interval
from ccmpc.errors import ConfigError, InvalidArgumentError, ScenarioError
from ccmpc.plants.perturbation import perturbable_fields
from ccmpc.vehicles import VEHICLES, AttitudeMultirotor, VehicleModel
from ccmpc.world.motion_registry import MOTION_MODELS
from ccmpc.world.obstacles import Ellipsoid

__all__ = [
    "NEIGHBOUR_SOURCES",
    "PLANT_MODELS",
    "CommunicationConfig",
    "NoiseConfig",
    "PlantConfig",
    "Scenario",
    "SensingConfig",
    "WindConfig",
    "load_scenario",
    "parse_scenario",
]

#: names of ``[sensing] estimate``
ESTIMATES = ("kalman", "raw")

#: names of ``[communication] neighbours``
NEIGHBOUR_SOURCES = ("estimate", "plan")

#: names of ``[plant] model``
PLANT_MODELS = ("model", "rotorpy")

#: ``[vehicle]`` parameters that may be 0; every other one must be > 0
VEHICLE_ZERO_ALLOWED = ("drag_x", "drag_y")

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

    Documentation only: the readers below (``_formation_from``, ...) are the checks;
    the test suite checks the two agree, key by key."""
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


@dataclass(frozen=True)
class SimulationConfig:
    """The simulation's integration (``[simulation]``)."""

    plant_substeps: int = scenario_key(
        5, "-", "RK4 steps of the model plant per control period", interval=Interval(1)
    )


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
        if self.neighbours not in NEIGHBOUR_SOURCES:
            raise ConfigError(
                "neighbours", f"expected one of {', '.join(NEIGHBOUR_SOURCES)}, got "
                f"{self.neighbours!r}"
            )  # fmt: skip
        if not (math.isfinite(self.delay) and self.delay >= 0.0):
            raise ConfigError("delay", f"must be >= 0 s, got {self.delay!r}")
        if not (0.0 <= self.loss < 1.0):
            raise ConfigError("loss", f"must lie in [0, 1), got {self.loss!r}")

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

    def grid(self) -> np.ndarray:
        """(n, 3) the grid points in the box (m), from box_min in steps of spacing."""
        axes = [np.arange(lo, hi + 1e-9 * max(1.0, abs(hi)), self.spacing)
                for lo, hi in zip(self.box_min, self.box_max, strict=True)]  # fmt: skip
        return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)

    def draw(self, seed: int) -> tuple[UAVSpec, ...]:
        """The UAVs for ``seed``: starts and goals drawn without replacement from
        :meth:`grid` by the 9th child of ``SeedSequence(seed)`` (the run's eight
        streams are the first eight, so no run stream is reused)."""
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

    def replace(self, **changes: Any) -> Scenario:
        return dataclasses.replace(self, **changes)

    def for_seed(self, seed: int) -> Scenario:
        """The scenario as a run with ``seed`` flies it: with ``[random_transitions]``
        the UAVs drawn for that seed, else the scenario itself."""
        if self.random_transitions is None:
            return self
        return self.replace(uavs=self.random_transitions.draw(seed))


# ----------------------------------------------------------------- checking
class _Checker:
    def __init__(self, source: str):
        self.source = source

    def fail(self, key: str, message: str) -> ScenarioError:
        return ScenarioError(f"{self.source}: {key}: {message}")

    def number(
        self, key: str, value: Any, *, minimum: float | None = None, strict: bool = False
    ) -> float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.fail(key, f"expected a number, got {type(value).__name__} {value!r}")
        value = float(value)
        if not math.isfinite(value):
            raise self.fail(key, f"must be finite, got {value}")
        if minimum is not None and (value <= minimum if strict else value < minimum):
            rel = ">" if strict else ">="
            raise self.fail(key, f"must be {rel} {minimum:g}, got {value:g}")
        return value

    def integer(self, key: str, value: Any, *, minimum: int) -> int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.fail(key, f"expected an integer, got {type(value).__name__} {value!r}")
        if value < minimum:
            raise self.fail(key, f"must be >= {minimum}, got {value}")
        return value

    def vector(
        self, key: str, value: Any, *, positive: bool = False, nonnegative: bool = False
    ) -> tuple[float, float, float]:
        if not isinstance(value, list) or len(value) != 3:
            raise self.fail(key, f"expected a list of 3 numbers, got {value!r}")
        x, y, z = (
            self.number(
                f"{key}[{i}]", v, minimum=0.0 if positive or nonnegative else None, strict=positive
            )
            for i, v in enumerate(value)
        )
        return x, y, z

    def table(self, key: str, value: Any, allowed: set[str]) -> dict[str, Any]:
        if not isinstance(value, dict):
            raise self.fail(key, f"expected a table, got {type(value).__name__}")
        unknown = sorted(set(value) - allowed)
        if unknown:
            raise self.fail(
                f"{key}.{unknown[0]}" if key else unknown[0],
                f"unknown key; valid keys: {', '.join(sorted(allowed))}",
            )
        return value


def _dataclass_from(check: _Checker, key: str, cls: type, data: dict[str, Any]) -> Any:
    """An instance of the frozen dataclass ``cls`` from a TOML table: each given key
    checked against the type of its default, then the class's own validation."""
    known: Sequence[dataclasses.Field] = (
        ControllerConfig.setting_fields() if cls is ControllerConfig else dataclasses.fields(cls)
    )
    fields = {f.name: f for f in known}
    check.table(key, data, set(fields))
    defaults = cls()
    values: dict[str, Any] = {}
    for name, value in data.items():
        default = getattr(defaults, name)
        k = f"{key}.{name}"
        if isinstance(default, bool):
            if not isinstance(value, bool):
                raise check.fail(k, f"expected true or false, got {value!r}")
            values[name] = value
        elif isinstance(default, int):
            values[name] = check.integer(k, value, minimum=fields[name].metadata.get("minimum", 1))
        elif isinstance(default, float):
            values[name] = check.number(k, value, minimum=0.0)
        elif isinstance(default, tuple):
            values[name] = check.vector(k, value)
            if any(v < 0 for v in values[name]):
                raise check.fail(k, "entries must be >= 0")
        elif isinstance(default, str):
            if not isinstance(value, str):
                raise check.fail(k, f"expected a string, got {value!r}")
            values[name] = value
    try:
        return cls(**values)
    except ConfigError as exc:
        raise check.fail(f"{key}.{exc.field}", exc.reason) from None
    except InvalidArgumentError as exc:
        raise check.fail(key, str(exc)) from None


def _parameters(cls: type[VehicleModel]) -> tuple[dataclasses.Field, ...]:
    """The parameters of a vehicle model class (every model is a frozen dataclass)."""
    return dataclasses.fields(cast(Any, cls))


def _vehicle_from(check: _Checker, data: dict[str, Any]) -> VehicleModel:
    """``[vehicle]``: ``model`` (a name of :data:`ccmpc.vehicles.VEHICLES`) and any
    parameter of that model."""
    check.table("vehicle", data, {"model"} | {f.name for cls in VEHICLES.values()
                                             for f in _parameters(cls)})  # fmt: skip
    name = data.get("model", AttitudeMultirotor.name)
    if name not in VEHICLES:
        raise check.fail("vehicle.model", f"unknown model {name!r}; valid: {', '.join(VEHICLES)}")
    params = {k: v for k, v in data.items() if k != "model"}
    cls = VEHICLES[name]
    allowed = {f.name for f in _parameters(cls)}
    for k in params:
        if k not in allowed:
            raise check.fail(
                f"vehicle.{k}", f"not a parameter of {name}; valid: {', '.join(sorted(allowed))}"
            )
    model = _dataclass_from(check, "vehicle", cls, params)
    for f in _parameters(cls):
        if getattr(model, f.name) <= 0 and f.name not in VEHICLE_ZERO_ALLOWED:
            raise check.fail(f"vehicle.{f.name}", f"must be > 0, got {getattr(model, f.name)}")
    return model


_TOP = {
    "name",
    "duration",
    "seed",
    "formation",
    "uav",
    "obstacle",
    "noise",
    "controller",
    "simulation",
    "vehicle",
    "plant",
    "wind",
    "sensing",
    "communication",
    "random_transitions",
}


def _formation_from(check: _Checker, data: Any) -> FormationSpec:
    """``[formation]``."""
    f = check.table(
        "formation",
        data,
        {"start", "goal", "speed", "ramp_time", "endless", "change_start", "change_duration"},
    )
    start = check.vector("formation.start", f.get("start", [0.0, 0.0, 0.0]))
    formation = FormationSpec(
        start=start,
        goal=check.vector("formation.goal", f.get("goal", list(start))),
        speed=check.number("formation.speed", f.get("speed", 0.0), minimum=0.0),
        ramp_time=check.number(
            "formation.ramp_time", f.get("ramp_time", 2.0), minimum=0.0, strict=True
        ),
        endless=f.get("endless", False),
        change_start=check.number(
            "formation.change_start", f.get("change_start", 0.0), minimum=0.0
        ),
        change_duration=check.number(
            "formation.change_duration", f.get("change_duration", 0.0), minimum=0.0
        ),
    )
    if not isinstance(formation.endless, bool):
        raise check.fail("formation.endless", f"expected true or false, got {formation.endless!r}")
    return formation


def _uavs_from(check: _Checker, data: Any) -> tuple[UAVSpec, ...]:
    """``[[uav]]`` (at least one)."""
    uav_list = data
    if not isinstance(uav_list, list) or not uav_list:
        raise check.fail("uav", "at least one [[uav]] table is required")
    uavs = []
    for i, entry in enumerate(uav_list):
        key = f"uav[{i}]"
        check.table(key, entry, {"offset", "target_offset", "radius"})
        if "offset" not in entry:
            raise check.fail(f"{key}.offset", "missing (start position in the formation frame)")
        offset = check.vector(f"{key}.offset", entry["offset"])
        uavs.append(
            UAVSpec(
                offset=offset,
                target_offset=check.vector(
                    f"{key}.target_offset", entry.get("target_offset", list(offset))
                ),
                radius=check.number(
                    f"{key}.radius", entry.get("radius", 0.1), minimum=0.0, strict=True
                ),
            )
        )
    return tuple(uavs)


def _obstacles_from(check: _Checker, data: Any) -> tuple[ObstacleSpec, ...]:
    """``[[obstacle]]``."""
    obstacles = []
    obstacle_list = data
    if not isinstance(obstacle_list, list):
        raise check.fail("obstacle", "expected [[obstacle]] tables")
    for i, entry in enumerate(obstacle_list):
        key = f"obstacle[{i}]"
        parameters = {p for ps in MOTION_MODELS.values() for p in ps}
        check.table(key, entry, {"center", "velocity", "axes", "euler", "motion"} | parameters)
        for required in ("center", "axes"):
            if required not in entry:
                raise check.fail(f"{key}.{required}", "missing")
        obstacles.append(
            ObstacleSpec(
                center=check.vector(f"{key}.center", entry["center"]),
                velocity=check.vector(f"{key}.velocity", entry.get("velocity", [0.0, 0.0, 0.0])),
                axes=check.vector(f"{key}.axes", entry["axes"], positive=True),
                euler=check.vector(f"{key}.euler", entry.get("euler", [0.0, 0.0, 0.0])),
                **_motion_from(check, key, entry),
            )
        )
    return tuple(obstacles)


def _motion_from(check: _Checker, key: str, entry: dict[str, Any]) -> dict[str, Any]:
    """An obstacle's ``motion`` and the parameters of that motion (others refused)."""
    motion = entry.get("motion", "constant-velocity")
    if motion not in MOTION_MODELS:
        raise check.fail(
            f"{key}.motion", f"unknown motion {motion!r}; valid: {', '.join(MOTION_MODELS)}"
        )
    values: dict[str, Any] = {"motion": motion}
    for name, ps in MOTION_MODELS.items():
        for p in ps:
            if p in entry and name != motion:
                raise check.fail(f"{key}.{p}", f"only for motion = {name!r} (this is {motion!r})")
            if p in entry:
                values[p] = check.number(f"{key}.{p}", entry[p], minimum=0.0)
    return values


def _random_transitions_from(check: _Checker, data: Any) -> RandomTransitions:
    """``[random_transitions]``."""
    key = "random_transitions"
    t = check.table(key, data, {f.name for f in dataclasses.fields(RandomTransitions)})
    for required in ("count", "box_min", "box_max", "spacing"):
        if required not in t:
            raise check.fail(f"{key}.{required}", "missing")
    spec = RandomTransitions(
        count=check.integer(f"{key}.count", t["count"], minimum=1),
        box_min=check.vector(f"{key}.box_min", t["box_min"]),
        box_max=check.vector(f"{key}.box_max", t["box_max"]),
        spacing=check.number(f"{key}.spacing", t["spacing"], minimum=0.0, strict=True),
        radius=check.number(f"{key}.radius", t.get("radius", 0.1), minimum=0.0, strict=True),
    )
    for i, (lo, hi) in enumerate(zip(spec.box_min, spec.box_max, strict=True)):
        if hi < lo:
            raise check.fail(f"{key}.box_max[{i}]", f"must be >= box_min[{i}] = {lo:g}")
    n = len(spec.grid())
    if spec.count > n:
        raise check.fail(f"{key}.count", f"{spec.count} UAVs but only {n} grid points in the box")
    if 2 * spec.radius >= spec.spacing:
        raise check.fail(f"{key}.spacing", f"must exceed two radii ({2 * spec.radius:g} m)")
    return spec


def _plant_from(check: _Checker, data: Any) -> PlantConfig:
    """``[plant]``."""
    t = check.table("plant", data, {f.name for f in dataclasses.fields(PlantConfig)})
    model = t.get("model", "model")
    if model not in PLANT_MODELS:
        raise check.fail(
            "plant.model", f"unknown plant {model!r}; valid: {', '.join(PLANT_MODELS)}"
        )
    fraction = check.number(
        "plant.parameter_perturbation", t.get("parameter_perturbation", 0.0), minimum=0.0
    )
    if fraction >= 1.0:
        raise check.fail("plant.parameter_perturbation", f"must be < 1, got {fraction:g}")
    substeps = check.integer("plant.substeps", t.get("substeps", 1), minimum=1)
    return PlantConfig(model=model, parameter_perturbation=fraction, substeps=substeps)


def _wind_from(check: _Checker, data: Any) -> WindConfig:
    """``[wind]``."""
    t = check.table("wind", data, {f.name for f in dataclasses.fields(WindConfig)})
    std = t.get("std", 0.0)
    if isinstance(std, int | float) and not isinstance(std, bool):
        std = [std] * 3
    return WindConfig(
        mean=check.vector("wind.mean", t.get("mean", [0.0, 0.0, 0.0])),
        std=check.vector("wind.std", std, nonnegative=True),
        time_constant=check.number(
            "wind.time_constant", t.get("time_constant", 2.0), minimum=0.0, strict=True
        ),
    )


def _sensing_from(check: _Checker, data: Any) -> SensingConfig:
    """``[sensing]``."""
    t = check.table("sensing", data, {f.name for f in dataclasses.fields(SensingConfig)})
    p = check.number("sensing.dropout_probability", t.get("dropout_probability", 0.0), minimum=0)
    if p >= 1.0:
        raise check.fail("sensing.dropout_probability", f"must be < 1, got {p:g}")
    estimate = t.get("estimate", "kalman")
    if estimate not in ESTIMATES:
        raise check.fail(
            "sensing.estimate", f"expected one of {', '.join(ESTIMATES)}, got {estimate!r}"
        )
    return SensingConfig(
        latency_steps=check.integer("sensing.latency_steps", t.get("latency_steps", 0), minimum=0),
        dropout_probability=p,
        estimate=estimate,
    )


def _communication_from(check: _Checker, data: Any) -> CommunicationConfig:
    """``[communication]``."""
    t = check.table(
        "communication", data, {f.name for f in dataclasses.fields(CommunicationConfig)}
    )
    neighbours = t.get("neighbours", "estimate")
    if neighbours not in NEIGHBOUR_SOURCES:
        raise check.fail(
            "communication.neighbours",
            f"expected one of {', '.join(NEIGHBOUR_SOURCES)}, got {neighbours!r}",
        )
    loss = check.number("communication.loss", t.get("loss", 0.0), minimum=0.0)
    if loss >= 1.0:
        raise check.fail("communication.loss", f"must be < 1, got {loss:g}")
    return CommunicationConfig(
        neighbours=neighbours,
        delay=check.number("communication.delay", t.get("delay", 0.0), minimum=0.0),
        loss=loss,
    )


def parse_scenario(data: dict[str, Any], source: str = "<scenario>") -> Scenario:
    """Validate a parsed TOML document (dict) and return the :class:`Scenario`.

    Examples:
        >>> import tomllib
        >>> import ccmpc
        >>> data = tomllib.loads(ccmpc.builtin_toml("swap-2"))
        >>> data["controller"] = {"delta": 0.7}
        >>> ccmpc.parse_scenario(data, source="mine.toml")
        Traceback (most recent call last):
            ...
        ccmpc.errors.ScenarioError: mine.toml: controller.delta: must lie in (0, 0.5), got 0.7
    """
    check = _Checker(source)
    check.table("", data, _TOP)
    if "name" not in data:
        raise check.fail("name", "missing (a short name for the scenario)")
    name = data["name"]
    if not isinstance(name, str) or not name:
        raise check.fail("name", f"expected a non-empty string, got {name!r}")
    if "duration" not in data:
        raise check.fail("duration", "missing (simulated time in seconds)")
    duration = check.number("duration", data["duration"], minimum=0.0, strict=True)
    seed = check.integer("seed", data.get("seed", 1), minimum=0)

    formation = _formation_from(check, data.get("formation", {}))
    random_transitions = None
    if "random_transitions" in data:
        if "uav" in data:
            raise check.fail("uav", "not with [random_transitions] (it draws the UAVs)")
        random_transitions = _random_transitions_from(check, data["random_transitions"])
        uavs = random_transitions.draw(seed)
    else:
        uavs = _uavs_from(check, data.get("uav", []))
    obstacles = _obstacles_from(check, data.get("obstacle", []))
    noise = _dataclass_from(check, "noise", NoiseConfig, data.get("noise", {}))
    controller = _dataclass_from(check, "controller", ControllerConfig, data.get("controller", {}))
    simulation = _dataclass_from(check, "simulation", SimulationConfig, data.get("simulation", {}))
    vehicle = _vehicle_from(check, data.get("vehicle", {}))
    plant = _plant_from(check, data.get("plant", {}))
    if plant.model == "rotorpy" and not isinstance(vehicle, AttitudeMultirotor):
        raise check.fail("plant.model", "'rotorpy' flies the attitude-multirotor vehicle only")
    if (
        plant.parameter_perturbation > 0
        and plant.model == "model"
        and not perturbable_fields(vehicle)
    ):
        raise check.fail(
            "plant.parameter_perturbation", f"the {vehicle.name} model has no parameter to perturb"
        )
    return Scenario(
        name=name,
        duration=duration,
        formation=formation,
        uavs=uavs,
        obstacles=obstacles,
        noise=noise,
        controller=controller,
        simulation=simulation,
        vehicle=vehicle,
        plant=plant,
        wind=_wind_from(check, data.get("wind", {})),
        sensing=_sensing_from(check, data.get("sensing", {})),
        communication=_communication_from(check, data.get("communication", {})),
        seed=seed,
        source=source,
        random_transitions=random_transitions,
    )


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario TOML file.

    Examples:
        >>> import pathlib, tempfile
        >>> import ccmpc
        >>> path = pathlib.Path(tempfile.mkdtemp()) / "mine.toml"
        >>> text = ccmpc.builtin_toml("swap-2").replace("duration = 25.0", "duration = 12.0")
        >>> _ = path.write_text(text)
        >>> scenario = ccmpc.load_scenario(path)
        >>> scenario.name, scenario.duration
        ('swap-2', 12.0)
    """
    path = Path(path)
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise ScenarioError(f"{path}: no such file") from None
    except OSError as exc:
        raise ScenarioError(f"{path}: cannot read ({exc.strerror})") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: TOML syntax error: {exc}") from None
    return parse_scenario(data, source=str(path))
