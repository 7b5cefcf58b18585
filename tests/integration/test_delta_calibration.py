"""The delta-calibration scenario: the tracker's velocity prior, and that the
chance constraint binds at the executed stage (what the experiment needs)."""

from __future__ import annotations

import numpy as np
import pytest

from ccmpc.scenarios import resolve_scenario
from ccmpc.sim.assembly import _tracked_obstacles
from ccmpc.sim.simulate import simulate
from ccmpc.world.obstacles import Ellipsoid

pytestmark = pytest.mark.integration


@pytest.mark.parametrize(
    ("name", "velocity_std"), [("delta-calibration", 0.2), ("paper-dynamic-obstacles", 1.0)]
)
def test_tracker_starts_from_the_scenarios_velocity_prior(name, velocity_std):
    sc = resolve_scenario(name)
    shapes = [Ellipsoid(o.center, o.velocity, o.axes, o.euler) for o in sc.obstacles]
    rng = np.random.default_rng(0)
    tracked = _tracked_obstacles(sc.obstacles, shapes, sc.noise, 0.01 * np.arange(3), rng, rng)
    for o in tracked:
        assert np.allclose(np.diag(o.tracker.P)[3:], velocity_std**2)
        assert np.allclose(np.diag(o.tracker.P)[:3], sc.noise.obstacle_position_std**2)


@pytest.mark.slow
def test_the_chance_constraint_binds_at_stage_0_without_solver_failures():
    sc = resolve_scenario("delta-calibration")
    result = simulate(sc, method="ccmpc", seed=1, record_timing=False)
    assert result.fallbacks == 0
    p0 = result.records["violation_probability"][:, 0, 0, 0]
    delta = sc.controller.delta
    # the executed stage's predicted violation probability comes within a decade of delta
    assert p0.max() > delta / 10
