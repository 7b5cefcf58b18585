"""The one compiled writer of a formation OCP's parameter vector, and the stacked bodies it reads.

Every route that packs the parameters (the full layout from a list of
:class:`~ccmpc.estimation.predictor.BodyPrediction` or from a
:class:`~ccmpc.estimation.predictor.StackedPredictions`, the slotted layout
from :class:`~ccmpc.avoidance.formation_ocp.Slot` objects or from a slot
assignment) ends in :func:`write_parameters`: the bodies as stacked arrays,
an assignment of bodies to body blocks and, for a slotted layout, the bodies'
weights and shapes. :func:`stacked_bodies` turns any prediction input into
the stacked form once, at the entry.

The index tables the kernel reads (:class:`PackingIndex`) hold the first
index of each block of the layout, -1 for the blocks a layout has not (the
full layout's body blocks carry no weight, shape or radius).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numba import njit

from ccmpc.estimation.predictor import BodyPrediction, StackedPredictions

__all__ = ["NO_SHAPES", "PackingIndex", "stacked_bodies", "write_parameters"]

#: the own blocks, in the order of :attr:`PackingIndex.own`
OWN_BLOCKS = ("t_now", "p_ref", "v_ref", "own_covariance", "kappa")
#: a body block's parts, in the order of the columns of :attr:`PackingIndex.bodies`
#: (the fifth is ``axes`` for an obstacle slot, ``radius`` for a UAV slot)
BODY_PARTS = ("position", "velocity", "covariance", "weight", "axes|radius", "rotation")

#: the shapes of no body: what the full layout (shapes compiled in) passes
NO_SHAPES = (np.zeros((0, 3)), np.zeros((0, 9)), np.zeros(0))


@dataclass(frozen=True, eq=False)
class PackingIndex:
    """Where the kernel writes: ``own`` (5,) the first index of each of
    :data:`OWN_BLOCKS`; ``bodies`` (n_blocks, 6) per body block the first index of
    each of :data:`BODY_PARTS` (-1: the layout has no such block);
    ``n_obstacle_blocks`` the obstacle blocks (first); ``size`` the vector's length."""

    own: np.ndarray
    bodies: np.ndarray
    n_obstacle_blocks: int
    size: int


def _kernel_ready(a: np.ndarray) -> bool:
    return a.dtype == np.float64 and a.flags.c_contiguous and a.flags.writeable


def stacked_bodies(predictions: Sequence[BodyPrediction]) -> StackedPredictions:
    """The bodies as a StackedPredictions of C-contiguous, writeable float64 arrays:
    ``predictions`` itself when it is one already (the compiled simulation step's),
    else the items stacked (the same values; a StackedPredictions keeps its
    ``nearby``)."""
    if isinstance(predictions, StackedPredictions) and all(
        _kernel_ready(a)
        for a in (predictions.positions, predictions.velocities, predictions.covariance_polys)
    ):
        return predictions
    n = len(predictions)
    return StackedPredictions(
        np.array([b.position for b in predictions], dtype=float).reshape(n, 3),
        np.array([b.velocity for b in predictions], dtype=float).reshape(n, 3),
        np.array([b.covariance_poly for b in predictions], dtype=float).reshape(n, 4, 6),
        np.array([b.size for b in predictions], dtype=float).reshape(n),
        predictions.nearby if isinstance(predictions, StackedPredictions) else None,
    )


@njit(cache=True, error_model="numpy", nogil=True)  # threads: see sim/command_pool.py
def write_parameters(out, own, slots, n_obstacle_slots, n_obstacles, t_now, p_ref, v_ref,
                     own_cov, kappa, positions, velocities, covariances, weights, assignment,
                     axes, rotations, radii, empty):  # fmt: skip
    """Write the vector ``out``: ``own`` and ``slots`` as :class:`PackingIndex` holds
    them; per body block k the body ``assignment[k]`` of the stacked arrays
    (positions, velocities (n, 3), covariances (n, 24), weights (n,); obstacles
    first, ``n_obstacles`` of them, whose ``axes`` (n_obstacles, 3) and ``rotations``
    (n_obstacles, 9) and the UAVs' ``radii`` follow the same order), or with -1 the
    ``empty`` slot's values (position, velocity, cubic, axes, rotation, radius)."""
    out[own[0]] = t_now
    for i in range(3):
        out[own[1] + i] = p_ref[i]
        out[own[2] + i] = v_ref[i]
    for i in range(24):
        out[own[3] + i] = own_cov[i]
    out[own[4]] = kappa
    for k in range(slots.shape[0]):
        body = assignment[k]
        filled = body >= 0
        for i in range(3):
            out[slots[k, 0] + i] = positions[body, i] if filled else empty[i]
            out[slots[k, 1] + i] = velocities[body, i] if filled else empty[3 + i]
        for i in range(24):
            out[slots[k, 2] + i] = covariances[body, i] if filled else empty[6 + i]
        if slots[k, 3] < 0:
            continue  # the full layout: no weight, shape or radius
        out[slots[k, 3]] = weights[body] if filled else 0.0
        if k < n_obstacle_slots:
            for i in range(3):
                out[slots[k, 4] + i] = axes[body, i] if filled else empty[30 + i]
            for i in range(9):
                out[slots[k, 5] + i] = rotations[body, i] if filled else empty[33 + i]
        else:
            out[slots[k, 4]] = radii[body - n_obstacles] if filled else empty[42]
