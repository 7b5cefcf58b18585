"""The formation controller's parts on their own: the solver session, the recovery and
brake policy, plan sharing and the logged diagnostics."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from ccmpc.avoidance.command_map import CommandMap
from ccmpc.avoidance.config import ControllerConfig
from ccmpc.avoidance.diagnostics import logged_margins, plan_end
from ccmpc.avoidance.parameter_packing import stacked_bodies
from ccmpc.avoidance.plan_sharing import PlanSharing
from ccmpc.avoidance.recovery import ControlMode, RecoveryPolicy
from ccmpc.avoidance.solver_session import SolverSession
from ccmpc.errors import SolverError
from ccmpc.estimation.predictor import BodyPrediction
from ccmpc.ocp.cgmres import StepInfo
from ccmpc.ocp.options import SolverOptions
from ccmpc.ocp.status import SolverStatus
from ccmpc.vehicles import AttitudeMultirotor

pytestmark = pytest.mark.unit

CONFIG = ControllerConfig(horizon=0.5, steps=10, init_newton_iterations=3)


@pytest.fixture(scope="module")
def integrator_session_parts(integrator_ocp):
    options = SolverOptions(horizon=0.5, steps=10, sampling_time=0.01, zeta=100.0, kmax=3)
    return options.build(integrator_ocp)


def _info(status: SolverStatus, residual: float) -> StepInfo:
    return StepInfo(0.0, status, residual, math.nan, 0.0, math.inf, math.inf, 3, 1.0)


def test_session_initializes_once_keeps_the_good_plan_and_restarts(integrator_session_parts):
    session = SolverSession(integrator_session_parts, CONFIG)
    x, p = np.array([1.0]), np.zeros(0)
    u, info = session.step(0.0, x, p)
    assert session.status_counts[info.status.name] == 1 and u.shape == (1,)
    assert u[0] < 0  # drives the integrator towards 0
    session.accept(0.0, info)
    assert session.good is not None and session.good[0] == 0.0
    _, info = session.step(0.01, x, p)  # no second initialize: a continuation step
    assert sum(session.status_counts.values()) == 2
    session.restart()
    assert session.good is None


def test_session_shifts_the_good_plan_by_the_stages_since_it(integrator_session_parts):
    session = SolverSession(integrator_session_parts, CONFIG)
    plan = np.arange(10.0).reshape(10, 1)
    session.good = (0.0, plan)
    stage = CONFIG.horizon / CONFIG.steps
    assert session.stages_since_good(3 * stage) == 3
    assert session.shifted_good(3 * stage)[:, 0].tolist() == [3, 4, 5, 6, 7, 8, 9, 9, 9, 9]
    assert session.good_inputs(4).tolist() == [4.0] and session.good_inputs(40).tolist() == [9.0]


def test_session_refuses_unconverged_and_tracks_the_usual_residual(integrator_session_parts):
    session = SolverSession(integrator_session_parts, CONFIG)
    assert session.usual_residual() == 0.0
    session.check_converged(0.0, _info(SolverStatus.OK, 1.0))
    with pytest.raises(SolverError, match="lost the solution"):
        session.check_converged(0.0, _info(SolverStatus.UNCONVERGED, 5e3))
    session.good = (0.0, np.zeros((10, 1)))
    for r in (1.0, 3.0, 2.0, 2e3):  # the last is above unconverged_residual: no good plan
        session.accept(0.0, _info(SolverStatus.OK, r))
    assert session.usual_residual() == 2.0


class _FakeSession:
    """What RecoveryPolicy reads of a session, recorded."""

    def __init__(self, good):
        self.good, self.restarts, self.counted = good, 0, []
        self.solver = SimpleNamespace(set_solution=lambda z: None)

    def count(self, info):
        self.counted.append(info)

    def restart(self):
        self.restarts += 1
        self.good = None

    def shifted_good(self, t):
        return self.good[1]


def _policy(session):
    vehicle = AttitudeMultirotor()
    commands = CommandMap(vehicle, SimpleNamespace(input=vehicle.input.symbols()))
    return RecoveryPolicy(session, CONFIG, commands, vehicle, 0.1)


def test_a_refused_step_without_a_good_plan_brakes_away_from_a_near_body():
    session = _FakeSession(good=None)
    policy = _policy(session)
    near = BodyPrediction(np.array([0.3, 0.0, 0.0]), np.zeros(3), np.zeros((4, 6)), 0.2)
    command = policy.refused(1.0, np.zeros(11), np.zeros(0), SolverError("refused"), [near])
    assert policy.mode is ControlMode.BRAKE and policy.fallbacks == 1 and policy.recoveries == 0
    assert session.restarts == 1 and not policy.active
    assert [m for _, m in policy.events] == ["refused", "brake: no good plan to follow"]
    # pushed away from the body at +x: the pitch command tilts towards -x
    far = _policy(_FakeSession(None)).brake(1.0, np.zeros(11), [], "test")
    assert not np.array_equal(command, far)


def test_plan_sharing_shares_only_a_recorded_plan():
    vehicle = AttitudeMultirotor()
    sharing = PlanSharing(vehicle, SimpleNamespace(horizon_at=lambda t: 0.5), 10)
    assert sharing.plan is None
    states = np.arange(11 * 11, dtype=float).reshape(11, 11)
    sharing.record(2.0, states)
    plan = sharing.plan
    assert plan is not None and plan.start == 2.0 and plan.stage_time == 0.05
    assert np.array_equal(plan.positions, vehicle.position(states))
    assert np.array_equal(plan.velocities, vehicle.velocity(states))
    sharing.record(2.01, None)
    assert sharing.plan is None


def test_diagnostics_margins_and_plan_end():
    vehicle = AttitudeMultirotor()
    assert np.all(np.isnan(plan_end(vehicle, None)))
    states = np.arange(22.0).reshape(2, 11)
    assert np.array_equal(plan_end(vehicle, states), vehicle.position(states[-1]))

    # isotropic covariances s I + tau^3 g I: the margin is kappa sqrt(2 (s + s_own + ...))
    def isotropic(s, g):
        cubic = np.zeros((4, 6))
        cubic[0, :3], cubic[3, :3] = s, g
        return cubic

    own = isotropic(1e-3, 0.0)
    bodies = [BodyPrediction(np.array([2.0 + k, 0.0, 0.0]), np.zeros(3), isotropic(s, 1e-2))
              for k, s in enumerate((1e-3, 4e-3, 9e-3))]  # fmt: skip
    bodies.append(BodyPrediction(np.zeros(3), np.zeros(3), isotropic(1.0, 0.0)))  # at the UAV
    position = np.zeros(3)
    stacked = stacked_bodies(bodies)
    got = logged_margins(position, own, stacked, 2.0, 1.5)
    want = [(2.0 * np.sqrt(2 * (s + 1e-3)), 2.0 * np.sqrt(2 * (s + 1e-3 + 1e-2 * 1.5**3)))
            for s in (1e-3, 4e-3, 9e-3)]  # fmt: skip
    assert len(got) == 3 and np.allclose(got, want, rtol=1e-14, atol=0)
    assert logged_margins(position, own, stacked_bodies([]), 2.0, 1.0) == ()
