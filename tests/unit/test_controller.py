"""The per-UAV OCP and controller: parameter layout, input bounds in the OCP, the chance
term against its numeric form, and the safe fallback."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from ccmpc.avoidance.chance import chance_constraint_obstacle
from ccmpc.avoidance.config import ControllerConfig
from ccmpc.avoidance.controller import UAVController, brake_command, build_uav_ocp
from ccmpc.uav.model import UAVParameters
from ccmpc.world.obstacles import Ellipsoid

pytestmark = pytest.mark.unit

OBSTACLE = Ellipsoid([2.0, 0.0, 0.0], [0.0, 0.2, 0.0], [0.3, 0.6, 0.4], [0.4, 0.0, 0.7])


@pytest.fixture(scope="module")
def single_obstacle():
    cfg = ControllerConfig(steps=20)
    ocp, layout = build_uav_ocp(0.1, [], [OBSTACLE], cfg)
    return ocp, layout, cfg


def test_layout_and_bounds(single_obstacle):
    ocp, layout, _ = single_obstacle
    assert layout.size == 32 + 30 and ocp.n_p == layout.size
    assert ocp.n_bounds == 4  # input limits are inside the OCP (dummy inputs)
    assert [b.upper for b in ocp.input_bounds] == [0.35, 0.35, 0.05, 1.0]
    cov = np.arange(24.0).reshape(4, 6)
    p = layout.pack(
        1.5, np.ones(3), 2 * np.ones(3), cov, [(3 * np.ones(3), 4 * np.ones(3), cov)], kappa=2.5
    )
    assert (
        p[0] == 1.5
        and p[layout.kappa] == 2.5
        and np.all(p[layout.p_ref] == 1)
        and np.all(p[layout.v_ref] == 2)
    )
    assert np.array_equal(p[layout.own_cov], cov.ravel())
    s = layout.body(0)
    assert np.all(p[s : s + 3] == 3) and np.all(p[s + 3 : s + 6] == 4)


def test_symbolic_chance_term_matches_the_numeric_bound(single_obstacle):
    """The barrier's g inside the OCP equals chance.py's g (checked through the cost)."""
    import sympy as sp

    ocp, layout, cfg = single_obstacle
    rng = np.random.default_rng(0)
    t_sym = ocp.time
    for _ in range(5):
        x = np.zeros(11)
        x[6:9] = OBSTACLE.center + rng.normal(size=3) * 0.8 + [0, 0, 0]
        own = np.zeros((4, 6))
        own[0, :3] = rng.uniform(1e-4, 4e-3, 3)
        obs = np.zeros((4, 6))
        obs[0, :3] = rng.uniform(1e-4, 4e-3, 3)
        p = layout.pack(
            0.0,
            x[6:9],
            np.zeros(3),
            own,
            [(OBSTACLE.center, OBSTACLE.velocity, obs)],
            kappa=cfg.erfinv_term,
        )
        g_num = chance_constraint_obstacle(
            x[6:9], np.diag(own[0, :3]), OBSTACLE, np.diag(obs[0, :3]), 0.0, 0.1, cfg.delta
        )
        # isolate the barrier: L at the same point with barrier_weight set to 0 differs by
        # l2 * B(g); compare with B evaluated at the numeric g
        subs = dict(zip(ocp.state, x, strict=True))
        subs.update(dict(zip(ocp.params, p, strict=True)))
        subs.update({u: 0.0 for u in ocp.input})
        subs[t_sym] = 0.0
        L = float(ocp.stage_cost.evalf(subs=subs))
        no_barrier, _ = build_uav_ocp(
            0.1, [], [OBSTACLE], dataclasses.replace(cfg, barrier_weight=0.0)
        )
        L0 = float(no_barrier.stage_cost.evalf(subs={**subs, no_barrier.time: 0.0}))
        barrier_value = (L - L0) / cfg.barrier_weight
        gm = cfg.barrier_g_min
        expected = (
            1 / g_num**2
            if g_num >= gm
            else (1 / gm**2 - 2 / gm**3 * (g_num - gm) + 3 / gm**4 * (g_num - gm) ** 2)
        )
        assert barrier_value == pytest.approx(expected, rel=1e-6)
    assert t_sym == sp.Symbol("t")


def test_failure_falls_back_to_braking_and_reinitialises(single_obstacle):
    ocp, layout, cfg = single_obstacle
    ctl = UAVController(ocp, layout, cfg)
    ctl.solver.max_residual = 1e-12  # every update now counts as diverging
    x = np.zeros(11)
    x[3:6] = [0.5, -0.2, 0.1]  # moving: the brake must oppose the velocity
    p = layout.pack(
        0.0,
        np.zeros(3),
        np.zeros(3),
        np.zeros((4, 6)),
        [(OBSTACLE.center, OBSTACLE.velocity, np.zeros((4, 6)))],
    )
    u = ctl.command(0.0, x, p)
    assert ctl.fallbacks == 1 and "max_residual" in ctl.events[0][1]
    assert np.array_equal(u, brake_command(x[3:6], UAVParameters()))
    assert u[1] < 0 and u[0] < 0 and u[3] < 0  # pitch against +vx, roll against -vy, descend
    ctl.command(0.01, x, p)
    assert ctl.fallbacks == 2  # re-initialised and failed again, still counted
