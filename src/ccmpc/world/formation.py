"""The formation frame and each UAV's moving target.

The frame origin moves along the straight line from ``start`` to ``goal`` at
``speed`` (m/s), with C1 start and stop: the speed rises as a raised cosine
over ``ramp_time`` seconds, cruises, and falls the same way, so the velocity
reference never steps (a step spikes the C/GMRES residual). Each UAV's target
is ``p_ref_i(t) = p_frame(t) + offset_i(t)``; the offset moves from ``offset``
to ``target_offset`` with a C1 smoothstep between ``change_start`` and
``change_start + change_duration`` (paper 4.3, formation change).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

__all__ = ["FormationPath", "UAVTarget", "smoothstep", "target"]


def smoothstep(s: float) -> tuple[float, float]:
    """C1 smoothstep 3s^2 - 2s^3 on [0, 1] (clamped) and its derivative in s."""
    if s <= 0.0:
        return 0.0, 0.0
    if s >= 1.0:
        return 1.0, 0.0
    return s * s * (3.0 - 2.0 * s), 6.0 * s * (1.0 - s)


@dataclass(frozen=True)
class FormationPath:
    """Straight-line motion of the formation frame with raised-cosine ramps.

    Attributes:
        start: frame origin at t = 0 (m).
        goal: final frame origin (m); equal to start for a hovering frame.
        speed: cruise speed (m/s) >= 0; 0 holds the frame at start.
        ramp_time: duration of each speed ramp (s) > 0. If the path is too short
            for two full ramps, the ramps are shortened.
        endless: keep moving past ``goal`` in the same direction (goal then only
            gives the direction), as the formation-change scenario's frame that
            "moves along +x at 0.3 m/s".
    """

    start: tuple[float, float, float]
    goal: tuple[float, float, float]
    speed: float
    ramp_time: float = 2.0
    endless: bool = False

    @functools.cached_property
    def _line(self) -> tuple[np.ndarray, np.ndarray, float]:
        """(start (m), unit direction, length (m)), computed once (read-only arrays)."""
        start, unit, length = self._compute_geometry()
        start.setflags(write=False)
        unit.setflags(write=False)
        return start, unit, length

    def _geometry(self) -> tuple[np.ndarray, np.ndarray, float]:
        return self._line

    @functools.cached_property
    def _line_floats(self) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """(start, unit direction) of :attr:`_line` as Python floats (for :func:`target`)."""
        start, unit, _ = self._line
        return tuple(float(c) for c in start), tuple(float(c) for c in unit)

    def _compute_geometry(self) -> tuple[np.ndarray, np.ndarray, float]:
        start = np.array(self.start, dtype=float)
        delta = np.asarray(self.goal, dtype=float) - start
        length = float(np.linalg.norm(delta))
        unit = delta / length if length > 0 else np.zeros(3)
        return start, unit, length

    def _arc(self, t: float) -> tuple[float, float]:
        """(distance travelled (m), speed (m/s)) along the line at time t."""
        _, _, length = self._geometry()
        V = self.speed
        if V <= 0.0 or (length == 0.0 and not self.endless) or t <= 0.0:
            return 0.0, 0.0
        tr = self.ramp_time
        if not self.endless and V * tr > length:
            tr = length / V  # two half-distance ramps
        ramp_dist = 0.5 * V * tr
        if t < tr:
            s = 0.5 * V * (t - tr / math.pi * math.sin(math.pi * t / tr))
            return s, 0.5 * V * (1.0 - math.cos(math.pi * t / tr))
        if self.endless:
            return ramp_dist + V * (t - tr), V
        cruise = (length - 2.0 * ramp_dist) / V
        if t < tr + cruise:
            return ramp_dist + V * (t - tr), V
        tau = t - tr - cruise
        if tau < tr:
            s_down = 0.5 * V * (tau + tr / math.pi * math.sin(math.pi * tau / tr))
            return ramp_dist + V * cruise + s_down, 0.5 * V * (1.0 + math.cos(math.pi * tau / tr))
        return length, 0.0

    def frame(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Frame origin (m) and velocity (m/s) at time t (s)."""
        start, unit, _ = self._geometry()
        s, v = self._arc(float(t))
        return start + s * unit, v * unit

    def duration(self) -> float:
        """Time (s) at which the frame stops (inf for an endless path)."""
        if self.endless:
            return math.inf
        _, _, length = self._geometry()
        if self.speed <= 0.0 or length == 0.0:
            return 0.0
        tr = min(self.ramp_time, length / self.speed)
        return 2.0 * tr + (length - self.speed * tr) / self.speed


@dataclass(frozen=True)
class UAVTarget:
    """One UAV's offset in the formation frame, possibly changing over time."""

    offset: tuple[float, float, float]
    target_offset: tuple[float, float, float]
    change_start: float = 0.0  # s
    change_duration: float = 0.0  # s; 0 = offset equals target_offset throughout

    @functools.cached_property
    def _ends(self) -> tuple[np.ndarray, np.ndarray, bool]:
        """(offset, target offset, constant?) as read-only arrays, computed once."""
        a = np.asarray(self.offset, dtype=float)
        b = np.asarray(self.target_offset, dtype=float)
        a.setflags(write=False)
        b.setflags(write=False)
        return a, b, self.change_duration <= 0.0 or bool(np.array_equal(a, b))

    @functools.cached_property
    def _offset_floats(self) -> tuple[float, ...]:
        """The constant offset (see :meth:`offset_at`) as Python floats."""
        a, b, _ = self._ends
        return tuple(float(c) for c in (b if self.change_duration <= 0.0 else a))

    def offset_at(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Offset (m) and its rate (m/s) at time t."""
        a, b, constant = self._ends
        if constant:
            return b.copy() if self.change_duration <= 0.0 else a.copy(), np.zeros(3)
        s, ds = smoothstep((t - self.change_start) / self.change_duration)
        return a + s * (b - a), (ds / self.change_duration) * (b - a)


def target(path: FormationPath, uav: UAVTarget, t: float) -> tuple[np.ndarray, np.ndarray]:
    """p_ref_i(t) (m) and its velocity (m/s).

    With a constant offset (the common case) the three components are computed in
    Python floats, the same operations in the same order as the array form
    ``frame(t) + offset_at(t)`` (so the same bits), without its five temporaries.
    """
    if not uav._ends[2]:  # the offset changes over time
        p, v = path.frame(t)
        o, do = uav.offset_at(t)
        return p + o, v + do
    start, unit = path._line_floats
    s, speed = path._arc(float(t))
    o = uav._offset_floats
    return (
        np.array([(start[j] + s * unit[j]) + o[j] for j in range(3)]),
        np.array([speed * unit[j] + 0.0 for j in range(3)]),
    )
