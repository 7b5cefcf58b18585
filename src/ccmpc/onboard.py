"""The formation controller and its estimators for a loop of your own.

The simulation builds one controller, one vehicle filter and one tracker per
obstacle for each UAV from a scenario (:mod:`ccmpc.sim.assembly`). The functions
here build the same objects for one UAV, without the simulation's random
streams, so that the controller can run in another simulator or on a vehicle
(a ROS 2 node, for example): the caller feeds measurements in and reads
commands out.

One control period of UAV ``i`` (``Ts = scenario.controller.sampling_time``)::

    uav_filter.correct(y)                      # y: the model's measured entries
    for tracker, z in zip(trackers, obstacle_positions):
        tracker.predict(Ts); tracker.correct(z)
    others = [t.prediction(size) for t in trackers] + neighbour_predictions
    u, info = controller.command(t, uav_filter.estimate(), reference(t), others)
    uav_filter.predict(u)                      # the command is held for Ts

``estimate()`` gives the 11-entry mean (for the paper's multirotor:
acceleration, velocity, position, lagged sensor velocity) and the (4, 6)
cubic of the position covariance over the horizon that the chance constraints
need; ``prediction()`` of a tracker or of another UAV's filter gives the
:class:`~ccmpc.estimation.predictor.BodyPrediction` the controller expects.
The order of the bodies must be the scenario's: its obstacles first (in the
order of ``[[obstacle]]``), then the other UAVs in index order.

Examples:
    >>> import ccmpc
    >>> scenario = ccmpc.builtin_scenario("paper-dynamic-obstacles")
    >>> f = ccmpc.filter_for(scenario, uav=0)
    >>> f.estimate().x.shape, f.estimate().position_covariance_poly.shape
    ((11,), (4, 6))
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ccmpc.avoidance.factory import make_controller
from ccmpc.components import Controller, Reference
from ccmpc.errors import ConfigError, InvalidArgumentError, ScenarioError
from ccmpc.estimation import AdaptiveObstacleFilter, ObstacleFilter, VehicleFilter
from ccmpc.estimation.vehicle_filter import filter_covariances
from ccmpc.scenarios.sections import TRACKERS, Scenario
from ccmpc.world.formation import FormationPath, UAVTarget, target

__all__ = ["controller_for", "filter_for", "obstacle_tracking", "reference_for", "tracker_for"]


def _uav_index(scenario: Scenario, uav: int) -> int:
    n = len(scenario.uavs)
    if not isinstance(uav, int | np.integer) or not 0 <= int(uav) < n:
        raise InvalidArgumentError(f"uav: expected an index in [0, {n}), got {uav!r}")
    return int(uav)


def controller_for(scenario: Scenario, uav: int = 0, *, method: str | None = None) -> Controller:
    """The controller of UAV ``uav`` (0-based) as the simulation builds it.

    Args:
        scenario: the scenario (its ``[controller]`` settings, vehicle model, UAV
            radii and obstacles).
        uav: the UAV's index in the scenario's ``[[uav]]`` list.
        method: an avoidance method from the registry (default: the scenario's).

    Returns:
        A controller with ``command(t, estimate, reference, predictions) -> (u, info)``:
        for the MPC methods a :class:`~ccmpc.avoidance.mpc_controller.FormationMPC`.
        Construction generates and compiles the OCP's kernels, or loads them from
        the code cache; after it, no call compiles.

    Raises:
        InvalidArgumentError: ``uav`` is not an index of the scenario's UAVs.
        ScenarioError: ``method`` is not a registered method.

    Examples:
        One control period of UAV 0 of the paper's scenario, fed as a vehicle would feed
        it (here every measurement is the filters' own prediction):

        >>> import ccmpc
        >>> scenario = ccmpc.builtin_scenario("paper-dynamic-obstacles")
        >>> controller = ccmpc.controller_for(scenario, uav=0)
        >>> uav_filters = [ccmpc.filter_for(scenario, i) for i in range(len(scenario.uavs))]
        >>> trackers = [ccmpc.tracker_for(scenario, j) for j in range(len(scenario.obstacles))]
        >>> reference = ccmpc.reference_for(scenario, uav=0)
        >>> bodies = [tr.prediction(max(o.axes)) for tr, o in zip(trackers, scenario.obstacles)]
        >>> neighbours = zip(uav_filters[1:], scenario.uavs[1:])
        >>> bodies += [f.prediction(uav.radius) for f, uav in neighbours]
        >>> u, info = controller.command(0.0, uav_filters[0].estimate(), reference(0.0), bodies)
        >>> u.shape, ccmpc.SolverStatus(info.status).name, ccmpc.ControlMode(info.mode).name
        ((4,), 'OK', 'NOMINAL')
        >>> uav_filters[0].predict(u)  # the command is held for one sampling period
    """
    i = _uav_index(scenario, uav)
    config = scenario.controller
    if method is not None:
        try:
            config = config.with_method(method)
        except ConfigError as exc:
            raise ScenarioError(f"method: {exc.reason}") from None
    radii = [u.radius for u in scenario.uavs]
    others = [r for j, r in enumerate(radii) if j != i]
    obstacles = [o.ellipsoid() for o in scenario.obstacles]
    return make_controller(config, scenario.vehicle, radii[i], others, obstacles)


def filter_for(scenario: Scenario, uav: int = 0, x0: np.ndarray | None = None) -> VehicleFilter:
    """The Kalman filter of UAV ``uav`` whose :meth:`~VehicleFilter.estimate` the
    controller takes, with the scenario's noise settings.

    Args:
        scenario: the scenario (vehicle model, ``[noise]``, controller horizon).
        uav: the UAV's index in the scenario's ``[[uav]]`` list.
        x0: (n_x,) initial mean; default: at rest at the UAV's start (formation
            start plus its offset), in the vehicle model's state order.

    Returns:
        A :class:`~ccmpc.estimation.VehicleFilter` with ``correct(y)``,
        ``predict(u)``, ``estimate()`` and ``prediction(size)``.

    Examples:
        >>> import numpy as np
        >>> import ccmpc
        >>> scenario = ccmpc.builtin_scenario("paper-dynamic-obstacles")
        >>> uav_filter = ccmpc.filter_for(scenario, uav=0)
        >>> estimate = uav_filter.estimate()
        >>> estimate.x.shape, estimate.position_covariance_poly.shape
        ((11,), (4, 6))
        >>> measured = scenario.vehicle.measurement_indices()  # position, lagged velocity
        >>> uav_filter.correct(estimate.x[measured] + 0.01)
        >>> uav_filter.predict(np.zeros(4))
    """
    i = _uav_index(scenario, uav)
    model, noise, config = scenario.vehicle, scenario.noise, scenario.controller
    ts = config.sampling_time
    P0, Q = filter_covariances(model, ts, noise.position_std, noise.process_acceleration_std)
    if x0 is None:
        f = scenario.formation
        frame0, _ = FormationPath(f.start, f.goal, f.speed, f.ramp_time, f.endless).frame(0.0)
        x0 = np.zeros(model.n_x)
        x0[model.state.slice("position")] = frame0 + np.asarray(scenario.uavs[i].offset)
    x0 = np.asarray(x0, dtype=float)
    if x0.shape != (model.n_x,) or not np.all(np.isfinite(x0)):
        raise InvalidArgumentError(f"x0: expected {model.n_x} finite entries, got {x0.shape}")
    return VehicleFilter.for_model(
        model,
        ts,
        Q,
        model.measurement_std(noise.position_std, noise.velocity_std),
        x0,
        P0,
        (config.horizon, config.steps),
        config.neighbour_acceleration_std,
    )


def tracker_for(
    scenario: Scenario,
    obstacle: int = 0,
    position: np.ndarray | None = None,
    *,
    tracker: str | None = None,
) -> ObstacleFilter:
    """The constant-velocity tracker of obstacle ``obstacle``, started as the
    simulation starts it: at one position reading, velocity unknown (prior std
    ``noise.obstacle_initial_velocity_std``). Its measurement noise and density are
    the obstacle's (:func:`obstacle_tracking`); with ``tracker = "adaptive"`` it is an
    :class:`~ccmpc.estimation.AdaptiveObstacleFilter`.

    Args:
        scenario: the scenario (``[noise]`` and its obstacles).
        obstacle: the obstacle's index in the scenario's ``[[obstacle]]`` list.
        position: (3,) the first position reading (m); default: the obstacle's
            centre at t = 0.
        tracker: ``"constant-velocity"`` or ``"adaptive"`` in place of the
            obstacle's ``tracker`` key (a method that brings its own tracker,
            :attr:`ccmpc.avoidance.registry.AvoidanceMethod.obstacle_tracker`).

    Examples:
        >>> import numpy as np
        >>> import ccmpc
        >>> scenario = ccmpc.builtin_scenario("paper-dynamic-obstacles")
        >>> tracker = ccmpc.tracker_for(scenario, obstacle=0)
        >>> tracker.predict(scenario.controller.sampling_time)
        >>> tracker.correct(np.asarray(scenario.obstacles[0].center) + 0.01)
        >>> body = tracker.prediction(max(scenario.obstacles[0].axes))
        >>> body.position.shape, body.covariance_poly.shape
        ((3,), (4, 6))
    """
    n = len(scenario.obstacles)
    if not isinstance(obstacle, int | np.integer) or not 0 <= int(obstacle) < n:
        raise InvalidArgumentError(f"obstacle: expected an index in [0, {n}), got {obstacle!r}")
    noise, spec = scenario.noise, scenario.obstacles[int(obstacle)]
    p = np.asarray(spec.center if position is None else position)
    if p.shape != (3,) or not np.all(np.isfinite(p)):
        raise InvalidArgumentError(f"position: expected 3 finite entries, got {p.shape}")
    measurement_std, accel_std = obstacle_tracking(scenario, int(obstacle))
    P = np.diag([measurement_std**2] * 3 + [noise.obstacle_initial_velocity_std**2] * 3)
    kind_name = spec.tracker if tracker is None else tracker
    if kind_name not in TRACKERS:
        raise InvalidArgumentError(
            f"tracker: expected one of {', '.join(TRACKERS)}, got {tracker!r}"
        )
    kind = AdaptiveObstacleFilter if kind_name == "adaptive" else ObstacleFilter
    return kind(np.concatenate([p.astype(float), np.zeros(3)]), P, accel_std, measurement_std)


def obstacle_tracking(scenario: Scenario, obstacle: int) -> tuple[float, float]:
    """(measurement std (m), tracker white-acceleration density's square root
    (m/s^2/sqrt(s))) of obstacle ``obstacle``: its ``[[obstacle]]`` keys where set,
    else ``[noise]``'s."""
    noise, spec = scenario.noise, scenario.obstacles[obstacle]
    measurement_std = (
        noise.obstacle_position_std if spec.measurement_std is None else spec.measurement_std
    )
    accel_std = (
        noise.obstacle_acceleration_std
        if spec.tracker_acceleration_std is None
        else spec.tracker_acceleration_std
    )
    return measurement_std, accel_std


def reference_for(scenario: Scenario, uav: int = 0) -> Callable[[float], Reference]:
    """UAV ``uav``'s target as a function of time t (s): the moving formation frame
    plus its offset (a :class:`~ccmpc.components.Reference` of position, m, and
    velocity, m/s).

    Examples:
        >>> import ccmpc
        >>> scenario = ccmpc.builtin_scenario("paper-dynamic-obstacles")
        >>> target = ccmpc.reference_for(scenario, uav=0)(0.0)  # at t = 0 s
        >>> target.position.shape, target.velocity.shape
        ((3,), (3,))
    """
    i = _uav_index(scenario, uav)
    f = scenario.formation
    path = FormationPath(f.start, f.goal, f.speed, f.ramp_time, f.endless)
    spec = scenario.uavs[i]
    uav_target = UAVTarget(spec.offset, spec.target_offset, f.change_start, f.change_duration)

    def at(t: float) -> Reference:
        p_ref, v_ref = target(path, uav_target, t)
        return Reference(p_ref, v_ref)

    return at
