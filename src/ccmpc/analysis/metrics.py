"""Run metrics with the paper's definitions (4.2) plus collision statistics.

* convergence time: the first time the UAV comes within 0.2 m of its (moving)
  target and stays there for more than 3 s; None if it never does;
* orbital length: path length of the true position from 0 to 30 s;
* RMS: root mean square over time of the distance between the true position
  and the target, 0 to 30 s;
* collisions (true geometry): the number of contact events, i.e. times a pair
  (UAV-UAV: ||p_i - p_j|| <= r_i + r_j; UAV-obstacle: the UAV's ball meets the
  true ellipsoid) goes from apart to in contact; ``collision_steps`` counts
  UAV-steps spent in contact;
* min clearance per UAV: the smallest gap (m) between its ball and any other
  body (obstacle surface or UAV ball); negative in contact;
* min separation: the smallest centre distance between two UAVs (m).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ccmpc.world.obstacles import distances_to_ellipsoid

__all__ = ["compute_metrics", "convergence_time"]

CONVERGENCE_RADIUS = 0.2  # m
CONVERGENCE_HOLD = 3.0  # s
METRIC_WINDOW = 30.0  # s


def convergence_time(
    t: np.ndarray,
    distance: np.ndarray,
    radius: float = CONVERGENCE_RADIUS,
    hold: float = CONVERGENCE_HOLD,
) -> float | None:
    """First t_k with distance <= radius on [t_k, t_k + hold] and beyond hold (s)."""
    inside = distance <= radius
    dt = t[1] - t[0] if t.size > 1 else 1.0
    need = int(np.floor(hold / dt + 1e-9)) + 1  # strictly more than `hold` seconds
    run = 0
    for k in range(t.size - 1, -1, -1):
        run = run + 1 if inside[k] else 0
        inside[k] = run >= need  # reuse the array: "a stay of `need` samples starts here"
    hits = np.flatnonzero(inside)
    return float(t[hits[0]]) if hits.size else None


def _events(contact: np.ndarray) -> int:
    """Number of rising edges of a boolean time series (contact at t = 0 counts)."""
    c = contact.astype(np.int8)
    return int(np.sum(np.diff(np.concatenate([[0], c])) == 1))


def compute_metrics(arrays: dict[str, np.ndarray]) -> dict[str, Any]:
    """Metrics from the trajectory arrays (trajectory.npz keys)."""
    t, p, tgt = arrays["t"], arrays["p"], arrays["target"]
    radius = arrays["uav_radius"]
    obs_p, axes, rot = arrays["obstacle_p"], arrays["obstacle_axes"], arrays["obstacle_rotation"]
    n = p.shape[1]
    window = t <= METRIC_WINDOW + 1e-9
    dist = np.linalg.norm(p - tgt, axis=2)  # (K, n)
    clearance = np.full((t.size, n), np.inf)
    collisions = 0
    collision_steps = np.zeros((t.size, n), dtype=bool)
    for o in range(axes.shape[0]):
        body = np.einsum("ij,knj->kni", rot[o], p - obs_p[:, o : o + 1, :])
        d = distances_to_ellipsoid(body.reshape(-1, 3), axes[o]).reshape(t.size, n)
        gap = d - radius[None, :]
        clearance = np.minimum(clearance, gap)
        for i in range(n):
            contact = gap[:, i] <= 0.0
            collisions += _events(contact)
            collision_steps[:, i] |= contact
    min_sep = np.inf
    for i in range(n):
        for j in range(i + 1, n):
            sep = np.linalg.norm(p[:, i] - p[:, j], axis=1)
            min_sep = min(min_sep, float(sep.min()))
            gap = sep - radius[i] - radius[j]
            clearance[:, i] = np.minimum(clearance[:, i], gap)
            clearance[:, j] = np.minimum(clearance[:, j], gap)
            contact = gap <= 0.0
            collisions += _events(contact)
            collision_steps[:, i] |= contact
            collision_steps[:, j] |= contact
    uavs = []
    for i in range(n):
        steps = np.diff(p[window, i], axis=0)
        uavs.append(
            {
                "id": i + 1,
                "convergence_time_s": convergence_time(t, dist[:, i]),
                "orbital_length_m": float(np.sum(np.linalg.norm(steps, axis=1))),
                "rms_m": float(np.sqrt(np.mean(dist[window, i] ** 2))),
                "min_clearance_m": float(clearance[:, i].min())
                if np.isfinite(clearance[:, i].min())
                else None,
            }
        )
    solve_ms = arrays["solve_time"].reshape(-1) * 1e3
    during = None
    if "control_mode" in arrays:
        # UAV-steps in contact, by what commanded the UAV then: a collision while
        # the solver had failed is not the method's (0 nominal, 1 recovery, 2 brake)
        mode = arrays["control_mode"]
        during = {
            name: int(np.sum(collision_steps & (mode == code)))
            for code, name in enumerate(("nominal", "recovery", "brake"))
        }
    return {
        "uavs": uavs,
        "collisions": int(collisions),
        "collision_steps": int(collision_steps.sum()),
        "collision_steps_during": during,
        "uav_steps": int(collision_steps.size),
        "min_separation_m": float(min_sep) if np.isfinite(min_sep) else None,
        "solve_time_ms": {
            "mean": float(solve_ms.mean()),
            "p99": float(np.percentile(solve_ms, 99)),
            "max": float(solve_ms.max()),
        },
    }
