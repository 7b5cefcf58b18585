"""From a scenario to the closed loop's components (plants, sensors, estimators,
controllers, obstacles), with the run's random streams.

Random streams: ``SeedSequence(seed).spawn(8)`` gives, in this order, the
initial-estimate errors, the plants' process noise, the vehicle sensors, the
obstacle sensors, the obstacles' motion, the plants' parameter perturbation,
the wind and the sensor dropouts. The last three are drawn from only when
their setting is on, so a run without them draws nothing from them. The ninth
child draws ``[random_transitions]`` layouts
(:meth:`~ccmpc.scenarios.sections.RandomTransitions.draw`), the tenth the
message losses of ``[communication] loss`` (:mod:`ccmpc.sim.communication`) and
the eleventh the obstacles' missed detections (``[[obstacle]]
detection_probability``).
Each component draws a fixed-size sample per use whatever the method does,
so the same seed gives identical results bit for bit and every method of a
comparison sees identical noise and an identical world.
"""

from __future__ import annotations

import numpy as np

from ccmpc.avoidance.config import ControllerConfig
from ccmpc.avoidance.factory import make_controller
from ccmpc.avoidance.registry import get_method
from ccmpc.estimation import VehicleFilter
from ccmpc.estimation.raw_estimate import RawReadingEstimate
from ccmpc.estimation.steady_state import isotropic, steady_state
from ccmpc.estimation.vehicle_filter import filter_covariances
from ccmpc.onboard import obstacle_tracking, reference_for, tracker_for
from ccmpc.plants import ModelPlant
from ccmpc.plants.perturbation import lambdified_dynamics, perturbed_model
from ccmpc.plants.wind import OrnsteinUhlenbeckWind, WindDriven
from ccmpc.scenarios.sections import ObstacleSpec, Scenario
from ccmpc.sensors import DropoutSensor, LatentSensor, PositionSensor, SkipMissing, StateSensor
from ccmpc.sim.communication import make_network
from ccmpc.sim.loop import ClosedLoop, TrackedObstacle, Vehicle
from ccmpc.world.formation import FormationPath
from ccmpc.world.motion_registry import make_motion
from ccmpc.world.obstacles import Ellipsoid

__all__ = ["assemble"]


def assemble(scenario: Scenario, config: ControllerConfig, seed: int, t: np.ndarray) -> ClosedLoop:
    """The closed loop of ``scenario`` run with ``config`` and ``seed`` at the
    control instants ``t`` (s)."""
    streams = [np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(8)]
    rng_init, rng_process, rng_sensor, rng_obstacle, rng_motion = streams[:5]
    rng_perturbation, rng_wind, rng_dropout = streams[5:]
    wind = _wind_history(scenario, t, rng_wind)
    obstacles = [o.ellipsoid() for o in scenario.obstacles]
    vehicles = _vehicles(scenario, config, obstacles, wind, rng_init, (
        rng_process, rng_sensor, rng_perturbation, rng_dropout,
    ))  # fmt: skip
    rng_detection = np.random.default_rng(np.random.SeedSequence(seed).spawn(11)[10])
    tracked = _tracked_obstacles(
        scenario, obstacles, t, (rng_obstacle, rng_motion, rng_detection),
        get_method(config.method).obstacle_tracker,
    )  # fmt: skip
    if get_method(config.method).covariance == "steady-isotropic":
        _fix_covariances(vehicles, tracked, config)
    network = make_network(
        scenario.communication,
        len(vehicles),
        config.sampling_time,
        config.horizon,
        config.steps,
        np.random.default_rng(np.random.SeedSequence(seed).spawn(10)[9]),
    )
    return ClosedLoop(vehicles, tracked, config.sampling_time, network)


def _vehicles(
    scenario: Scenario,
    config: ControllerConfig,
    obstacles: list,
    wind,
    rng_init: np.random.Generator,
    streams: tuple[np.random.Generator, ...],
) -> list[Vehicle]:
    """The UAVs' components: plant, sensor, filter, controller and reference of each
    (``streams``: the process, sensor, perturbation and dropout streams, shared)."""
    rng_process, rng_sensor, rng_perturbation, rng_dropout = streams
    model, noise, ts = scenario.vehicle, scenario.noise, config.sampling_time
    f = scenario.formation
    path = FormationPath(f.start, f.goal, f.speed, f.ramp_time, f.endless)
    radii = [u.radius for u in scenario.uavs]
    position = model.state.slice("position")
    n_x = model.n_x
    P0, Q = filter_covariances(model, ts, noise.position_std, noise.process_acceleration_std)
    process_std = np.sqrt(np.diag(Q))
    sensor_std = model.measurement_std(noise.position_std, noise.velocity_std)
    init_noise = rng_init.normal(size=(len(radii), n_x)) * np.sqrt(np.diag(P0))
    frame0, _ = path.frame(0.0)
    vehicles = []
    for i, spec in enumerate(scenario.uavs):
        others = [radii[j] for j in range(len(radii)) if j != i]
        x0 = np.zeros(n_x)
        x0[position] = frame0 + np.asarray(spec.offset)  # start at the initial offset
        estimator = VehicleFilter.for_model(
            model, ts, Q, sensor_std, x0 + init_noise[i], P0,
            (config.horizon, config.steps), config.neighbour_acceleration_std,
        )  # fmt: skip
        sensor = StateSensor(model.measurement_indices(), sensor_std, rng_sensor)
        sensor, estimator = _degraded_sensing(scenario, sensor, estimator, rng_dropout)
        plant = _plant(scenario, x0, process_std, rng_process, rng_perturbation)
        vehicles.append(
            Vehicle(
                plant=plant if wind is None else WindDriven(plant, wind),
                sensor=sensor,
                estimator=estimator,
                controller=make_controller(config, model, radii[i], others, obstacles),
                reference=reference_for(scenario, i),
                size=radii[i],
                position=position,
            )
        )
    return vehicles


def _fix_covariances(
    vehicles: list[Vehicle], tracked: list[TrackedObstacle], config: ControllerConfig
) -> None:
    """Give every controller the steady-state isotropic covariances of its own filter
    and of every other body (the ``deterministic-matched`` method)."""
    ts = config.sampling_time

    def vehicle_step(f) -> None:
        f.predict(np.zeros(f.Bint.shape[1]))
        f.correct(f.H @ f.x)

    def obstacle_step(f) -> None:
        f.predict(ts)
        f.correct(f.x[:3])

    own, shared = [], []
    for v in vehicles:
        steady = steady_state(v.estimator, vehicle_step)
        own.append(isotropic(steady.estimate().position_covariance_poly))
        shared.append(isotropic(steady.prediction(v.size).covariance_poly))
    obstacles = [isotropic(steady_state(o.tracker, obstacle_step).prediction().covariance_poly)
                 for o in tracked]  # fmt: skip
    for i, v in enumerate(vehicles):
        v.controller.fixed_covariances = (own[i], obstacles + shared[:i] + shared[i + 1 :])


def _plant(scenario: Scenario, x0, process_std, rng_process, rng_perturbation):
    """One UAV's true plant: the model (RK4, process noise), perhaps with perturbed
    parameters, or RotorPy's rigid body (:mod:`ccmpc.plants.rotorpy_plant`)."""
    model, spec = scenario.vehicle, scenario.plant
    fraction = spec.parameter_perturbation
    if spec.model == "rotorpy":
        from ccmpc.plants.rotorpy_plant import RotorPyPlant, perturbed_quad_params

        factors = perturbed_quad_params(fraction, rng_perturbation) if fraction > 0 else None
        return RotorPyPlant(model, x0, spec.substeps, factors=factors)
    substeps = scenario.simulation.plant_substeps
    if fraction > 0:
        true_model, _ = perturbed_model(model, fraction, rng_perturbation)
        derivative = lambdified_dynamics(true_model)
        return ModelPlant(true_model, x0, substeps, process_std, rng_process, derivative)
    return ModelPlant(model, x0, substeps, process_std, rng_process)


def _wind_history(scenario: Scenario, t: np.ndarray, rng: np.random.Generator):
    """The air velocity (K, 3) (m/s) at the control instants, shared by every UAV,
    or None without wind."""
    w = scenario.wind
    if not w.active:
        return None
    return OrnsteinUhlenbeckWind(np.array(w.mean), np.array(w.std), w.time_constant).velocities(
        t, rng
    )


def _degraded_sensing(scenario: Scenario, sensor, estimator, rng_dropout):
    """The sensor with ``[sensing]`` latency and dropouts, and the estimator that
    skips lost readings and, with ``estimate = "raw"``, reports the readings
    (both unchanged when these are off)."""
    sensing = scenario.sensing
    if sensing.estimate == "raw":
        estimator = RawReadingEstimate(estimator)
    if sensing.latency_steps > 0:
        sensor = LatentSensor(sensor, sensing.latency_steps)
    if sensing.dropout_probability > 0:
        sensor = DropoutSensor(sensor, sensing.dropout_probability, rng_dropout)
        estimator = SkipMissing(estimator)
    return sensor, estimator


def _tracked_obstacles(
    scenario: Scenario,
    obstacles: list[Ellipsoid],
    t: np.ndarray,
    streams: tuple[np.random.Generator, np.random.Generator, np.random.Generator],
    tracker: str | None = None,
) -> list[TrackedObstacle]:
    """Each obstacle's true path at the instants t (its ``motion``, drawn from the
    motion stream in the scenario's order), its position sensor, the steps at which
    it is detected (drawn from the detection stream only for an obstacle with
    ``detection_probability`` < 1) and its tracker (started from one noisy position,
    velocity unknown: prior std ``noise.obstacle_initial_velocity_std``; of the kind
    ``tracker`` where the method brings one, else the obstacle's own)."""
    rng_obstacle, rng_motion, rng_detection = streams
    specs = scenario.obstacles
    stds = np.array([obstacle_tracking(scenario, k)[0] for k in range(len(specs))])
    first_error = rng_obstacle.normal(size=(len(obstacles), 3)) * stds[:, None]
    tracked = []
    for k, (spec, o) in enumerate(zip(specs, obstacles, strict=True)):
        p_d = spec.detection_probability
        tracked.append(
            TrackedObstacle(
                positions=_motion(spec, o).positions(t, rng_motion),
                sensor=PositionSensor(stds[k], rng_obstacle),
                tracker=tracker_for(scenario, k, o.center + first_error[k], tracker=tracker),
                size=o.shape.bounding_radius,
                detected=None if p_d >= 1.0 else rng_detection.random(t.size) < p_d,
            )
        )
    return tracked


def _motion(spec: ObstacleSpec, obstacle: Ellipsoid):
    """The true motion of an obstacle from its scenario entry."""
    return make_motion(
        spec.motion,
        obstacle.center,
        obstacle.velocity,
        acceleration_std=spec.acceleration_std,
        manoeuvre_rate=spec.manoeuvre_rate,
        turn_std=spec.turn_std,
        speed_std=spec.speed_std,
    )
