"""What each UAV knows of the others: shared estimates or shared plans, delayed, lossy.

The ``[communication]`` section (:class:`~ccmpc.scenarios.sections.CommunicationConfig`,
docs/explanation/communication.md) chooses how a UAV's controller predicts the other UAVs:

* ``neighbours = "estimate"`` (the default, the paper's set-up): from each
  other UAV's shared estimate [p, v] and covariance, at constant velocity with
  the white-acceleration noise ``neighbour_acceleration_std``
  (:func:`~ccmpc.estimation.predictor.constant_velocity_prediction`);
* ``neighbours = "plan"`` (the distributed mode of the paper's decentralised
  formation and of mrca-mav): from the plan each other UAV computed in its last
  control period, fitted by the straight line ``c + v tau`` (least squares
  over the receiver's horizon stages) that the OCP's body model takes. Its
  covariance is constant over the horizon: the sender's position covariance
  when it sent the message, grown at constant velocity over the message's age,
  plus the line's misfit (its mean squared residual, spread evenly over the
  three axes). A UAV follows its plan under feedback, so its deviation from
  the plan is not the open-loop growth of a constant-velocity prediction; the
  constant covariance is our choice for that, written down in
  docs/explanation/communication.md. A sender without a plan it flies (a reactive method,
  a UAV that braked or is recovering on its last good plan, the first period)
  is predicted from its estimate.

Every control period, before the controllers run, each UAV broadcasts one
message: its estimate now and the plan of its last period. A message reaches
its receivers ``delay`` seconds later, rounded up to whole periods, and on
each link (sender -> receiver) it is lost with probability ``loss``. A
receiver keeps the newest message it got from each sender and re-bases it on
the current time: the position moves on at the shared velocity and the
covariance cubic is shifted by the message's age
(:func:`~ccmpc.estimation.covariance.shifted_covariance_poly`). At t = 0 every
message arrives (the team starts knowing each other's initial estimates).

The loss draws come from their own random stream (the tenth child of the
run's seed sequence), a fixed number per period whatever the controllers do,
so every method of a comparison sees the same losses. With the default
settings the loop uses :class:`InstantNetwork`, which hands the estimates
through unchanged: this module changes no run at its defaults.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ccmpc.estimation.covariance import shifted_covariance_poly
from ccmpc.estimation.predictor import BodyPrediction, SharedPlan
from ccmpc.scenarios.sections import CommunicationConfig

__all__ = ["InstantNetwork", "Message", "NeighbourNetwork", "make_network", "plan_of"]


@dataclass(frozen=True)
class Message:
    """One UAV's broadcast: sent at ``sent`` (s), its estimate then, and its last plan."""

    sent: float
    estimate: BodyPrediction
    plan: SharedPlan | None


class InstantNetwork:
    """Estimates shared at once, never lost (the default): the loop's predictions as they are."""

    def deliver(self, k: int, t: float, shared: Sequence[BodyPrediction]) -> None:
        self._shared = shared

    def view(self, i: int) -> list[BodyPrediction]:
        """UAV i's predictions of the other UAVs (in UAV order, i left out)."""
        return [*self._shared[:i], *self._shared[i + 1 :]]

    def share_plan(self, i: int, controller: object) -> None:
        """Nothing to do: the estimate mode shares no plans."""


class NeighbourNetwork:
    """Shared estimates or plans with delay and loss (see the module docs).

    Args:
        config: the ``[communication]`` settings.
        n: number of UAVs.
        sampling_time: the control period (s).
        horizon, steps: the receivers' OCP horizon (s) and stage count: the plan's
            line is fitted at the stages of the full horizon (with a growing horizon,
            alpha > 0, over more than the OCP's early stages cover).
        rng: the loss stream (drawn from only when ``config.loss`` > 0).
    """

    def __init__(
        self,
        config: CommunicationConfig,
        n: int,
        sampling_time: float,
        horizon: float,
        steps: int,
        rng: np.random.Generator,
    ) -> None:
        self.config = config
        self.n = n
        self.delay_steps = math.ceil(config.delay / sampling_time - 1e-9)
        self.rng = rng
        self._taus = horizon / steps * np.arange(steps + 1)
        self._fit = np.linalg.pinv(np.stack([np.ones_like(self._taus), self._taus], axis=1))
        self._inbox: list[list[Message | None]] = [[None] * n for _ in range(n)]
        self._queue: deque[tuple[int, list[Message], np.ndarray | None]] = deque()
        self._plans: list[SharedPlan | None] = [None] * n
        self._t = 0.0
        self._cache: dict[int, BodyPrediction] = {}
        #: messages lost so far, over all links (counted here; not in the run's files)
        self.lost = 0
        #: messages delivered so far, over all links
        self.delivered = 0

    def deliver(self, k: int, t: float, shared: Sequence[BodyPrediction]) -> None:
        """Period k at time t (s): broadcast every UAV's message (its estimate
        ``shared[j]`` and its last plan) and deliver what is due."""
        messages = [Message(t, shared[j], self._plans[j]) for j in range(self.n)]
        lost = None
        if k > 0 and self.config.loss > 0.0:
            lost = self.rng.random((self.n, self.n)) < self.config.loss  # [receiver, sender]
        self._queue.append((0 if k == 0 else k + self.delay_steps, messages, lost))
        while self._queue and self._queue[0][0] <= k:
            _, due, dropped = self._queue.popleft()
            for i in range(self.n):
                for j in range(self.n):
                    if i == j:
                        continue
                    if dropped is not None and dropped[i, j]:
                        self.lost += 1
                        continue
                    self._inbox[i][j] = due[j]
                    self.delivered += 1
        self._t = t
        self._cache = {}

    def share_plan(self, i: int, controller: object) -> None:
        """UAV i's plan of this period (its controller's, :func:`plan_of`), sent with
        its next message; asked for only in the plan mode."""
        if self.config.neighbours == "plan":
            self._plans[i] = plan_of(controller)

    def view(self, i: int) -> list[BodyPrediction]:
        """UAV i's predictions of the other UAVs now (in UAV order, i left out)."""
        return [self._predicted(self._inbox[i][j]) for j in range(self.n) if j != i]

    def _predicted(self, message: Message) -> BodyPrediction:
        key = id(message)
        if key not in self._cache:
            self._cache[key] = self._prediction(message)
        return self._cache[key]

    def _prediction(self, message: Message) -> BodyPrediction:
        est, age = message.estimate, self._t - message.sent
        poly = shifted_covariance_poly(est.covariance_poly, age) if age else est.covariance_poly
        if self.config.neighbours == "estimate" or message.plan is None:
            if not age:
                return est
            return BodyPrediction(est.position + age * est.velocity, est.velocity, poly, est.size)
        points = message.plan.at(self._t + self._taus)
        coef = self._fit @ points
        misfit = points - coef[0] - np.outer(self._taus, coef[1])
        spread = float(np.mean(np.sum(misfit * misfit, axis=1))) / 3.0
        constant = np.zeros((4, 6))
        constant[0] = poly[0]
        constant[0, :3] += spread  # the xx, yy, zz entries (covariance.SYM_INDEX)
        return BodyPrediction(coef[0], coef[1], constant, est.size)


def make_network(
    config: CommunicationConfig,
    n: int,
    sampling_time: float,
    horizon: float,
    steps: int,
    rng: np.random.Generator,
) -> InstantNetwork | NeighbourNetwork:
    """The network of ``config``: :class:`InstantNetwork` for the default settings."""
    if config.instant:
        return InstantNetwork()
    return NeighbourNetwork(config, n, sampling_time, horizon, steps, rng)


def plan_of(controller: object) -> SharedPlan | None:
    """The plan a controller shares (its ``plan`` attribute; None if it has none)."""
    return getattr(controller, "plan", None)
