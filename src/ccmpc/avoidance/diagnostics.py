"""What a formation controller computes for the logs only: the chance margins and the plan's end.

Neither enters the command. :func:`logged_margins` gives, per body, the
chance margin kappa sqrt(2 n^T Sigma n) (m) at the first and the last stage
(n: the unit vector from the body to the UAV now; Sigma: the sum of both
position covariances, world frame; for obstacles the OCP applies the same
tightening in the space of the enlarged ellipsoid), for every body the
controller receives (a slotted OCP's unslotted bodies included).
:func:`plan_end` is the position the solver's plan reaches at the horizon.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ccmpc.estimation.predictor import StackedPredictions
from ccmpc.ocp.eager import kernel_array
from ccmpc.vehicles import VehicleModel

__all__ = [
    "chance_margins",
    "logged_margins",
    "margins_call",
    "normal_variance",
    "normal_weights",
    "plan_end",
]


@njit(cache=True, error_model="numpy", nogil=True)  # threads: see sim/command_pool.py
def normal_weights(position, centre):
    """(distance (m), weights) of the unit vector n from ``centre`` to ``position``:
    the six weights (x^2, y^2, z^2, 2xy, 2xz, 2yz) that give n^T Sigma n from a
    covariance's six entries; distance 0 (or NaN) leaves n undefined."""
    d0 = position[0] - centre[0]
    d1 = position[1] - centre[1]
    d2 = position[2] - centre[2]
    nd = np.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
    if not nd > 0:
        return nd, (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    x, y, z = d0 / nd, d1 / nd, d2 / nd
    return nd, (x * x, y * y, z * z, 2 * x * y, 2 * x * z, 2 * y * z)


@njit(cache=True, error_model="numpy", nogil=True)
def normal_variance(q, poly, own, tau):
    """n^T (Sigma_body + Sigma_own)(tau) n (m^2) from the weights ``q`` of
    :func:`normal_weights` and the two (4, 6) cubics at tau (s)."""
    total = 0.0
    for e in range(6):
        c0 = poly[0, e] + own[0, e]
        c1 = poly[1, e] + own[1, e]
        c2 = poly[2, e] + own[2, e]
        c3 = poly[3, e] + own[3, e]
        total += q[e] * (c0 + tau * (c1 + tau * (c2 + tau * c3)))
    return total


@njit(cache=True, error_model="numpy", nogil=True)  # threads: see sim/command_pool.py
def chance_margins(position, centres, polys, own, kappa, horizon):
    """(m, 2) chance margins kappa sqrt(2 n^T Sigma n) (m) at tau = 0 and at the
    horizon (s) for the bodies at ``centres`` (n, 3) m with covariance cubics
    ``polys`` (n, 4, 6), the UAV at ``position`` (m) with its own cubic ``own``
    (4, 6); bodies at exactly the UAV's position are left out (m <= n)."""
    n = centres.shape[0]
    out = np.empty((n, 2))
    m = 0
    for b in range(n):
        nd, q = normal_weights(position, centres[b])
        if not nd > 0:
            continue
        for j, tau in enumerate((0.0, horizon)):
            out[m, j] = kappa * np.sqrt(2.0 * normal_variance(q, polys[b], own, tau))
        m += 1
    return out[:m]


def margins_call() -> tuple[object, tuple]:
    """:func:`chance_margins` with arguments of the types :func:`logged_margins`
    passes, for :func:`~ccmpc.ocp.eager.compile_calls`."""
    return (chance_margins, (
        np.zeros(3), np.zeros((1, 3)), np.zeros((1, 4, 6)), np.zeros((4, 6)), 0.0, 0.0,
    ))  # fmt: skip


def logged_margins(
    position: np.ndarray,
    own_covariance: np.ndarray,
    bodies: StackedPredictions,
    kappa: float,
    horizon: float,
) -> tuple[tuple[float, float], ...]:
    """Per body (in order, bodies at the UAV's ``position`` (m) left out), the chance
    margins (m) at the first and the last stage of a ``horizon`` (s); ``own_covariance``:
    the UAV's (4, 6) cubic; ``bodies`` with kernel-ready arrays
    (:func:`~ccmpc.avoidance.parameter_packing.stacked_bodies`)."""
    if len(bodies) == 0:
        return ()
    margins = chance_margins(
        kernel_array(position), bodies.positions, bodies.covariance_polys,
        kernel_array(own_covariance), float(kappa), float(horizon),
    )  # fmt: skip
    # pairs made by zip from two columns: half the cost of a tuple of each row's list
    return tuple(zip(margins[:, 0].tolist(), margins[:, 1].tolist(), strict=True))


def plan_end(vehicle: VehicleModel, states: np.ndarray | None) -> np.ndarray:
    """The position (m) the plan's ``states`` (N+1, n_x) reach at its last stage
    (NaN without a plan)."""
    if states is None:
        return np.full(3, np.nan)
    return np.array(vehicle.position(states[-1]))
