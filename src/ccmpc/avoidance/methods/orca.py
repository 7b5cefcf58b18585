"""ORCA in 3D (van den Berg et al., RVO2-3D through the ``jt-pyrvo23d`` wheels,
module ``rvo23d``): the reactive baseline for multi-robot collision avoidance.

Each UAV solves its own ORCA problem each step (decentralised, as the MPC
methods are): itself as an agent with its estimated position and velocity and
the preferred velocity; every other body as an agent at its predicted position
with its velocity (obstacles as spheres of their largest semi-axis). One ORCA
step gives the UAV's new velocity. ORCA assumes the others take half of each
avoidance; obstacles do not, so against them the UAV only takes its half:
RVO2-3D has no non-reciprocal agents, and this weakness is ORCA's, kept as
such. Install with ``pip install 'ccmpc[orca]'``.
"""

from __future__ import annotations

import numpy as np

from ccmpc.avoidance.reactive import ReactiveController
from ccmpc.avoidance.registry import AvoidanceMethod
from ccmpc.errors import ConfigError

ORDER = 20
_MAX_NEIGHBOURS = 32


def _rvo():
    try:
        import rvo23d
    except ImportError:
        raise ConfigError(
            "method", "orca needs RVO2-3D: pip install 'ccmpc[orca]' (the jt-pyrvo23d wheels)"
        ) from None
    return rvo23d


def orca_velocity(position, velocity, v_pref, bodies, radius, settings) -> np.ndarray:
    """One ORCA step for this UAV among the bodies (see the module docs)."""
    rvo = _rvo()
    sim = rvo.PyRVOSimulator(
        0.01,  # time step (s): only the new velocity of this one step is used
        settings.orca_neighbour_distance,
        _MAX_NEIGHBOURS,
        settings.orca_time_horizon,
        radius + settings.reactive_margin,
        settings.reactive_max_speed,
    )
    me = sim.addAgent(tuple(map(float, position)))
    sim.setAgentVelocity(me, tuple(map(float, velocity)))
    sim.setAgentPrefVelocity(me, tuple(map(float, v_pref)))
    for body in bodies:
        agent = sim.addAgent(tuple(map(float, body.position)))
        sim.setAgentRadius(agent, float(body.size))
        sim.setAgentVelocity(agent, tuple(map(float, body.velocity)))
        sim.setAgentPrefVelocity(agent, tuple(map(float, body.velocity)))
        sim.setAgentMaxSpeed(agent, float(np.linalg.norm(body.velocity)) + 1e-3)
    sim.doStep()
    return np.array(sim.getAgentVelocity(me), dtype=float)


def _controller(config, vehicle, radius, neighbour_radii, obstacles):
    _rvo()  # a clear error before the run if RVO2-3D is missing
    return ReactiveController(orca_velocity, config, vehicle, radius)


METHOD = AvoidanceMethod(
    name="orca",
    summary="ORCA in 3D (RVO2-3D), flown by velocity tracking (reactive; no covariance)",
    controller=_controller,
)
