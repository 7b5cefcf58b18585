"""Scenario files (TOML): the sections and the reader, with errors that name the key.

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

The dataclasses check their own values (:mod:`ccmpc.scenarios.sections`), so a
scenario built in Python is checked like one read from a file; the reader
(:mod:`ccmpc.scenarios.reader`) maps the tables onto them and names the file and
the key of the first error. This module gathers the public names of both.
"""

from __future__ import annotations

from ccmpc.scenarios.reader import load_scenario, parse_scenario
from ccmpc.scenarios.sections import (
    ESTIMATES,
    NEIGHBOUR_SOURCES,
    PLANT_MODELS,
    CommunicationConfig,
    FormationSpec,
    NoiseConfig,
    ObstacleSpec,
    PlantConfig,
    RandomTransitions,
    Scenario,
    SensingConfig,
    SimulationConfig,
    UAVSpec,
    WindConfig,
    key_metadata,
    scenario_key,
)
from ccmpc.vehicles import VEHICLES

__all__ = [
    "ESTIMATES",
    "NEIGHBOUR_SOURCES",
    "PLANT_MODELS",
    "VEHICLE_ZERO_ALLOWED",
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
    "load_scenario",
    "parse_scenario",
    "scenario_key",
]

#: ``[vehicle]`` parameters that may be 0 (of any model); every other one must be > 0
VEHICLE_ZERO_ALLOWED = tuple(
    sorted({name for cls in VEHICLES.values() for name in cls.zero_allowed})
)
