"""The delta-calibration scenario: the tracker's velocity prior, and that the
chance constraint binds at the executed stage (what the experiment needs)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from ccmpc.analysis.pair_records import dense_arrays, pair_records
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
    tracked = _tracked_obstacles(sc, shapes, 0.01 * np.arange(3), (rng, rng, rng))
    for o in tracked:
        assert np.allclose(np.diag(o.tracker.P)[3:], velocity_std**2)
        assert np.allclose(np.diag(o.tracker.P)[:3], sc.noise.obstacle_position_std**2)


@pytest.mark.slow
def test_the_chance_constraint_binds_at_stage_0_without_solver_failures():
    sc = resolve_scenario("delta-calibration")
    result = simulate(sc, method="ccmpc", seed=1, record_timing=False)
    assert result.fallbacks == 0
    records = pair_records(result.arrays())
    p0 = dense_arrays(records)["violation_probability"][:, 0, 0, 0]
    delta = sc.controller.delta
    # the executed stage's predicted violation probability comes within a decade of delta
    assert p0.max() > delta / 10


def test_a_first_guess_beyond_max_residual_is_refined_not_braked(monkeypatch):
    """At delta = 0.001, seed 14's hover guess starts at ||F|| = 1.9e4 > max_residual
    (1e4): the first Newton iterations run without the divergence guard, so the run
    flies on without the brake at t = 0 that it took with the guard on."""
    from ccmpc.avoidance import solver_session

    sc = resolve_scenario("delta-calibration")
    sc = sc.replace(controller=dataclasses.replace(sc.controller, delta=0.001))
    result = simulate(sc, method="ccmpc", seed=14, duration=0.1, record_timing=False)
    assert result.fallbacks == 0 and result.recoveries == 0
    assert result.residual[0, 0] < sc.controller.max_residual
    monkeypatch.setattr(solver_session, "_UNGUARDED", sc.controller.max_residual)
    guarded = simulate(sc, method="ccmpc", seed=14, duration=0.1, record_timing=False)
    assert guarded.fallbacks == 1
    assert guarded.fallback_events[0][1] == 0.0 and "DIVERGED" in guarded.fallback_events[0][2]
