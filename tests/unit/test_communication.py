"""Communication between the UAVs: shared estimates or plans, delay and loss.

References: the constant-velocity covariance propagated by its transition
matrix (for the shifted cubic), np.interp (for the plan's interpolation),
np.linalg.lstsq (for the plan's line), binomial sampling (for the losses).
"""

from __future__ import annotations

import subprocess
import sys
from types import SimpleNamespace

import numpy as np
import pytest

from ccmpc.errors import ScenarioError
from ccmpc.estimation.covariance import (
    cubic_covariance,
    cv_position_covariance_poly,
    shifted_covariance_poly,
)
from ccmpc.estimation.predictor import BodyPrediction, SharedPlan, constant_velocity_prediction
from ccmpc.scenarios import resolve_scenario
from ccmpc.scenarios.reader import parse_scenario
from ccmpc.scenarios.sections import CommunicationConfig
from ccmpc.sim.communication import InstantNetwork, NeighbourNetwork, make_network
from ccmpc.sweep.grid import apply_params, scenario_hash

pytestmark = pytest.mark.unit

TS, HORIZON, STEPS = 0.01, 1.0, 100
#: scenario_hash of paper-dynamic-obstacles with the optional fields of the hash at their
#: listed values (the default [communication], the unconverged-residual monitor off)
PAPER_HASH = "3c02d8a4fa3b6c29e091bf4c41ece0a2418d92e9d3aa014fc929ed980f26d158"


def _random_covariance(rng, n=6):
    a = rng.normal(size=(n, n))
    return a @ a.T / n + 1e-3 * np.eye(n)


def test_shifted_cubic_is_the_cubic_at_the_shifted_time():
    rng = np.random.default_rng(3)
    coeffs = rng.normal(size=(4, 6))
    for age in (0.0, 0.03, 0.7):
        shifted = shifted_covariance_poly(coeffs, age)
        for tau in rng.uniform(0, 1, 5):
            np.testing.assert_allclose(
                cubic_covariance(shifted, tau), cubic_covariance(coeffs, tau + age), rtol=1e-12
            )


def test_shifted_cv_cubic_is_the_cv_cubic_of_the_propagated_covariance():
    """Ageing a constant-velocity prediction by a equals predicting from the
    covariance propagated over a (F P F^T + Q(a))."""
    rng = np.random.default_rng(4)
    P, q, a = _random_covariance(rng), 0.3, 0.25
    F = np.block([[np.eye(3), a * np.eye(3)], [np.zeros((3, 3)), np.eye(3)]])
    Q = q**2 * np.block(
        [[a**3 / 3 * np.eye(3), a**2 / 2 * np.eye(3)], [a**2 / 2 * np.eye(3), a * np.eye(3)]]
    )
    propagated = cv_position_covariance_poly(F @ P @ F.T + Q, q)
    np.testing.assert_allclose(
        shifted_covariance_poly(cv_position_covariance_poly(P, q), a), propagated, atol=1e-12
    )


def _plan(start=0.0, n=STEPS, dt=TS, curve=0.0):
    s = np.arange(n + 1) * dt
    positions = np.stack([1.0 + 0.5 * s + curve * s**2, -2.0 + 0.1 * s, 1.2 + 0 * s], axis=1)
    velocities = np.stack([0.5 + 2 * curve * s, 0.1 + 0 * s, 0 * s], axis=1)
    return SharedPlan(start, dt, positions, velocities)


def test_plan_interpolates_between_stages_and_extrapolates_past_its_end():
    plan = _plan(start=2.0, curve=0.8)
    times = np.array([2.0, 2.005, 2.5, 2.9999, 3.0])
    stage_times = 2.0 + TS * np.arange(STEPS + 1)
    expected = np.stack([np.interp(times, stage_times, plan.positions[:, c]) for c in range(3)], 1)
    np.testing.assert_allclose(plan.at(times), expected, atol=1e-12)
    beyond = plan.at(np.array([3.2]))[0]
    np.testing.assert_allclose(beyond, plan.positions[-1] + 0.2 * plan.velocities[-1], atol=1e-12)


def _estimates(n, rng, t=0.0):
    return [
        constant_velocity_prediction(
            rng.normal(size=3) + np.array([3.0 * j, 0, 0]), rng.normal(size=3),
            _random_covariance(rng), 0.3, 0.1,
        )
        for j in range(n)
    ]  # fmt: skip


def _network(**settings):
    config = CommunicationConfig(**settings)
    return NeighbourNetwork(config, 3, TS, HORIZON, STEPS, np.random.default_rng(0))


def test_default_settings_hand_the_estimates_through_unchanged():
    default = make_network(CommunicationConfig(), 3, TS, HORIZON, STEPS, None)
    assert isinstance(default, InstantNetwork)
    rng = np.random.default_rng(5)
    shared = _estimates(3, rng)
    instant, explicit = InstantNetwork(), _network()  # the general network, no delay or loss
    for net in (instant, explicit):
        net.deliver(0, 0.0, shared)
    for i in range(3):
        assert all(b is s for b, s in zip(explicit.view(i), instant.view(i), strict=True))


def test_a_delayed_estimate_is_moved_on_to_now():
    net = _network(delay=0.025)  # rounded up to 3 periods
    assert net.delay_steps == 3
    rng = np.random.default_rng(6)
    sent = []
    for k in range(6):
        shared = _estimates(3, rng)
        sent.append(shared)
        net.deliver(k, k * TS, shared)
    # at step 5 the newest arrived message is step 2's; step 0's arrived at once
    seen = net.view(0)[0]
    old = sent[2][1]
    age = 3 * TS
    np.testing.assert_allclose(seen.position, old.position + age * old.velocity, atol=1e-15)
    np.testing.assert_allclose(
        seen.covariance_poly, shifted_covariance_poly(old.covariance_poly, age), atol=1e-15
    )


def test_losses_happen_at_the_given_rate_and_the_newest_message_is_kept():
    loss, steps = 0.3, 4000
    net = _network(loss=loss)
    rng = np.random.default_rng(7)
    fresh = 0
    for k in range(steps):
        shared = _estimates(3, rng)
        net.deliver(k, k * TS, shared)
        seen = net.view(2)[0]  # UAV 3's view of UAV 1
        fresh += seen is shared[0]
    links = 6 * (steps - 1)  # every message of t = 0 arrives
    assert net.lost + net.delivered == links + 6
    rate = net.lost / links
    assert abs(rate - loss) < 5 * np.sqrt(loss * (1 - loss) / links)
    assert abs(fresh / steps - (1 - loss)) < 5 * np.sqrt(loss * (1 - loss) / steps)


def test_a_shared_plan_becomes_its_least_squares_line_with_a_constant_covariance():
    net = _network(neighbours="plan")
    rng = np.random.default_rng(8)
    shared = _estimates(3, rng)
    net.deliver(0, 0.0, shared)  # no plans yet: the estimates
    assert net.view(0)[0] is shared[1]  # UAV 1's view of UAV 2
    curved = _plan(start=0.0, curve=0.8)
    net.share_plan(1, SimpleNamespace(plan=curved))
    shared = _estimates(3, rng)
    net.deliver(1, TS, shared)
    seen = net.view(0)[0]
    taus = HORIZON / STEPS * np.arange(STEPS + 1)
    points = curved.at(TS + taus)
    design = np.stack([np.ones_like(taus), taus], axis=1)
    coef, residual, *_ = np.linalg.lstsq(design, points, rcond=None)
    np.testing.assert_allclose(seen.position, coef[0], atol=1e-12)
    np.testing.assert_allclose(seen.velocity, coef[1], atol=1e-12)
    spread = residual.sum() / (STEPS + 1) / 3.0
    expected = shared[1].covariance_poly[0].copy()
    expected[:3] += spread
    np.testing.assert_allclose(seen.covariance_poly[0], expected, rtol=1e-10, atol=1e-15)
    assert not seen.covariance_poly[1:].any()  # constant over the horizon
    assert spread > 0
    # a straight plan is reproduced exactly and adds no misfit
    net.share_plan(1, SimpleNamespace(plan=_plan(start=TS)))
    net.deliver(2, 2 * TS, shared)
    line = net.view(0)[0]
    np.testing.assert_allclose(line.velocity, [0.5, 0.1, 0.0], atol=1e-12)
    np.testing.assert_allclose(line.position, _plan(start=TS).at(np.array([2 * TS]))[0], atol=1e-12)
    np.testing.assert_allclose(line.covariance_poly[0], shared[1].covariance_poly[0], atol=1e-15)


@pytest.mark.parametrize(
    ("table", "needle"),
    [
        ({"loss": 1.0}, r"communication\.loss: must lie in \[0, 1\), got 1"),
        ({"loss": -0.1}, r"communication\.loss"),
        ({"delay": -1}, r"communication\.delay"),
        ({"neighbours": "gossip"}, r"communication\.neighbours: expected one of estimate, plan"),
        ({"jitter": 1}, "jitter"),
    ],
)
def test_bad_communication_settings_name_their_key(table, needle):
    data = {"name": "x", "duration": 1.0, "uav": [{"offset": [0, 0, 1]}], "communication": table}
    with pytest.raises(ScenarioError, match=needle):
        parse_scenario(data)


def test_sweep_keys_set_communication_and_leave_the_default_hash_alone():
    base = resolve_scenario("paper-dynamic-obstacles")
    same = apply_params(base, {"communication.delay": 0.0})
    assert scenario_hash(same) == scenario_hash(base)
    plan = apply_params(base, {"communication.neighbours": "plan", "communication.loss": 0.2})
    assert plan.communication == CommunicationConfig("plan", 0.0, 0.2)
    assert scenario_hash(plan) != scenario_hash(base)
    with pytest.raises(ScenarioError, match=r"communication\.loss: must lie in \[0, 1\)"):
        apply_params(base, {"communication.loss": 1.0})
    # the default [communication] leaves the hash of the paper scenario at the fixed value
    # (with the unconverged-residual monitor off, an optional field at its listed value)
    assert scenario_hash(apply_params(base, {"controller.unconverged_residual": 0.0})) == PAPER_HASH


def test_the_cli_refuses_a_bad_communication_set_with_exit_2(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "ccmpc.cli", "sweep", "paper-dynamic-obstacles", "--runs", "1",
         "--set", "communication.neighbours=gossip", "--out", str(tmp_path / "s")],
        capture_output=True, text=True,
    )  # fmt: skip
    assert proc.returncode == 2
    assert "communication.neighbours" in proc.stderr and "Traceback" not in proc.stderr
    assert not (tmp_path / "s").exists()


def test_body_prediction_is_reused_by_every_receiver_of_one_message():
    net = _network(neighbours="plan")
    rng = np.random.default_rng(9)
    net.deliver(0, 0.0, _estimates(3, rng))
    net.share_plan(0, SimpleNamespace(plan=_plan()))
    net.deliver(1, TS, _estimates(3, rng))
    a, b = net.view(1)[0], net.view(2)[0]
    assert isinstance(a, BodyPrediction) and a is b
