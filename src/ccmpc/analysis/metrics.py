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

:class:`RunMetrics` is the typed record of one run that metrics.json, the
``metrics`` of every runs.jsonl line and every summary go through.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Literal, overload

import numpy as np

from ccmpc.errors import DataError
from ccmpc.world.obstacles import distances_to_ellipsoid

__all__ = ["RunMetrics", "UavMetrics", "compute_metrics", "convergence_time"]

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


class _Contacts:
    """Per step and UAV: the clearance to the nearest body (m) and whether the UAV is
    in contact; the number of contact events and the smallest UAV separation (m)."""

    def __init__(self, steps: int, n: int):
        self.clearance = np.full((steps, n), np.inf)
        self.in_contact = np.zeros((steps, n), dtype=bool)
        self.events = 0
        self.min_separation = np.inf

    def add_obstacles(self, p, radius, obs_p, axes, rot) -> None:
        """Every UAV against every obstacle's ellipsoid."""
        steps, n = self.clearance.shape
        for o in range(axes.shape[0]):
            body = np.einsum("ij,knj->kni", rot[o], p - obs_p[:, o : o + 1, :])
            d = distances_to_ellipsoid(body.reshape(-1, 3), axes[o]).reshape(steps, n)
            gap = d - radius[None, :]
            self.clearance = np.minimum(self.clearance, gap)
            for i in range(n):
                contact = gap[:, i] <= 0.0
                self.events += _events(contact)
                self.in_contact[:, i] |= contact

    def add_pairs(self, p, radius) -> None:
        """Every pair of UAVs (after the obstacles: the clearances' order of minima)."""
        n = p.shape[1]
        for i in range(n):
            for j in range(i + 1, n):
                sep = np.linalg.norm(p[:, i] - p[:, j], axis=1)
                self.min_separation = min(self.min_separation, float(sep.min()))
                gap = sep - radius[i] - radius[j]
                self.clearance[:, i] = np.minimum(self.clearance[:, i], gap)
                self.clearance[:, j] = np.minimum(self.clearance[:, j], gap)
                contact = gap <= 0.0
                self.events += _events(contact)
                self.in_contact[:, i] |= contact
                self.in_contact[:, j] |= contact


def _uav_metrics(t, p, dist, clearance) -> list[dict[str, Any]]:
    """Table 1's per-UAV metrics (within the metric window) and each smallest clearance."""
    window = t <= METRIC_WINDOW + 1e-9
    uavs = []
    for i in range(p.shape[1]):
        steps = np.diff(p[window, i], axis=0)
        smallest = clearance[:, i].min()
        uavs.append(
            {
                "id": i + 1,
                "convergence_time_s": convergence_time(t, dist[:, i]),
                "orbital_length_m": float(np.sum(np.linalg.norm(steps, axis=1))),
                "rms_m": float(np.sqrt(np.mean(dist[window, i] ** 2))),
                "min_clearance_m": float(smallest) if np.isfinite(smallest) else None,
            }
        )
    return uavs


def compute_metrics(arrays: dict[str, np.ndarray]) -> dict[str, Any]:
    """Metrics from the trajectory arrays (trajectory.npz keys)."""
    t, p, tgt = arrays["t"], arrays["p"], arrays["target"]
    radius = arrays["uav_radius"]
    contacts = _Contacts(t.size, p.shape[1])
    contacts.add_obstacles(
        p, radius, arrays["obstacle_p"], arrays["obstacle_axes"], arrays["obstacle_rotation"]
    )
    contacts.add_pairs(p, radius)
    in_contact = contacts.in_contact
    solve_ms = arrays["solve_time"].reshape(-1) * 1e3
    during = None
    if "control_mode" in arrays:
        # UAV-steps in contact, by what commanded the UAV then: a collision while
        # the solver had failed is not the method's (0 nominal, 1 recovery, 2 brake)
        mode = arrays["control_mode"]
        during = {
            name: int(np.sum(in_contact & (mode == code)))
            for code, name in enumerate(("nominal", "recovery", "brake"))
        }
    min_sep = contacts.min_separation
    return {
        "uavs": _uav_metrics(t, p, np.linalg.norm(p - tgt, axis=2), contacts.clearance),
        "collisions": int(contacts.events),
        "collision_steps": int(in_contact.sum()),
        "collision_steps_during": during,
        "uav_steps": int(in_contact.size),
        "min_separation_m": float(min_sep) if np.isfinite(min_sep) else None,
        "solve_time_ms": {
            "mean": float(solve_ms.mean()),
            "p99": float(np.percentile(solve_ms, 99)),
            "max": float(solve_ms.max()),
        },
    }


# --- the typed record of one run ------------------------------------------------------------


def _field(data: Mapping[str, Any], key: str, where: str) -> Any:
    try:
        return data[key]
    except (KeyError, TypeError):
        raise DataError(f"{where}{key}: missing") from None


@overload
def _number(value: Any, where: str, *, optional: Literal[False] = False) -> float: ...
@overload
def _number(value: Any, where: str, *, optional: bool) -> float | None: ...
def _number(value: Any, where: str, *, optional: bool = False) -> float | None:
    """A finite or infinite JSON number as a float (None where ``optional`` allows it);
    DataError naming ``where`` otherwise."""
    if value is None and optional:
        return None
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise DataError(f"{where}: expected a number, got {value!r}")
    return float(value)


def _count(value: Any, where: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 0:
        raise DataError(f"{where}: expected a count (integer >= 0), got {value!r}")
    return value


def _counts(value: Any, where: str) -> dict[str, int] | None:
    if value is None:
        return None
    if not isinstance(value, dict):
        raise DataError(f"{where}: expected an object of counts, got {value!r}")
    return {str(k): _count(v, f"{where}.{k}") for k, v in value.items()}


class _Reader:
    """Typed fields of one JSON object, each error naming the key after ``where``.

    ``required`` False: the key may be absent (read as null); ``optional`` True: its
    value may be null."""

    def __init__(self, data: Any, where: str):
        self.data, self.where = data, where

    def value(self, key: str, required: bool = True) -> Any:
        return _field(self.data, key, self.where) if required else self.data.get(key)

    def number(self, key: str, *, optional: bool = False, required: bool = True) -> Any:
        return _number(self.value(key, required), f"{self.where}{key}", optional=optional)

    def count(self, key: str, *, required: bool = True) -> Any:
        value = self.value(key, required)
        return None if value is None and not required else _count(value, f"{self.where}{key}")

    def counts(self, key: str) -> dict[str, int] | None:
        return _counts(self.data.get(key), f"{self.where}{key}")

    def part(self, key: str) -> _Reader:
        """The object under ``key`` (itself required)."""
        return _Reader(self.value(key), f"{self.where}{key}.")


@dataclass(frozen=True)
class UavMetrics:
    """Per-UAV metrics of one run (the paper's 4.2 definitions; see the module docstring).

    Attributes:
        id: 1-based UAV number.
        convergence_time_s: s; None if the UAV never converged.
        orbital_length_m: path length of the true position, 0-30 s, m.
        rms_m: RMS distance to the target, 0-30 s, m.
        min_clearance_m: smallest gap to any other body, m (negative in contact);
            None with no other body at all.
    """

    id: int
    convergence_time_s: float | None
    orbital_length_m: float
    rms_m: float
    min_clearance_m: float | None
    #: mean-square tracking error above 0.5 Hz, m^2 (None in records without it)
    tracking_power_above_0p5hz_m2: float | None = None
    #: sum over inputs of |du| per second (None in records without it)
    input_total_variation_per_s: float | None = None

    def to_dict(self) -> dict[str, Any]:
        return {
            "id": self.id,
            "convergence_time_s": self.convergence_time_s,
            "orbital_length_m": self.orbital_length_m,
            "rms_m": self.rms_m,
            "min_clearance_m": self.min_clearance_m,
            "tracking_power_above_0p5hz_m2": self.tracking_power_above_0p5hz_m2,
            "input_total_variation_per_s": self.input_total_variation_per_s,
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], where: str = "") -> UavMetrics:
        read = _Reader(data, where)
        return cls(
            id=read.count("id"),
            convergence_time_s=read.number("convergence_time_s", optional=True),
            orbital_length_m=read.number("orbital_length_m"),
            rms_m=read.number("rms_m"),
            min_clearance_m=read.number("min_clearance_m", optional=True),
            tracking_power_above_0p5hz_m2=read.number(
                "tracking_power_above_0p5hz_m2", optional=True, required=False
            ),
            input_total_variation_per_s=read.number(
                "input_total_variation_per_s", optional=True, required=False
            ),
        )


@dataclass(frozen=True)
class RunMetrics:
    """Everything measured of one run: what metrics.json and runs.jsonl's ``metrics`` hold.

    :meth:`to_dict` gives exactly the metrics.json object (docs/reference/output-files.md;
    same keys in the same order) and :meth:`from_dict` reads one back, raising
    :class:`~ccmpc.errors.DataError` naming the key if it is malformed. Fields a
    runs.jsonl record may lack (``recoveries``, ``solver_status``,
    ``collision_steps_during``) are None there.

    Attributes:
        scenario, method, seed: what ran (``seed`` None for an unseeded run).
        duration_s: simulated time, s.
        uavs: per-UAV metrics, in UAV order.
        collisions: contact events (UAV-UAV and UAV-obstacle, true geometry).
        collision_steps: UAV-steps spent in contact.
        collision_steps_during: those UAV-steps by control mode ("nominal",
            "recovery", "brake"); None if the run logged no control mode.
        uav_steps: UAV-steps in the run (steps x UAVs).
        min_separation_m: smallest centre distance between two UAVs, m (None: one UAV).
        fallbacks: solver failures survived by the safe brake.
        recoveries: failures survived by the shifted last good plan.
        solver_status: solver steps by status name.
        chance_margin_first_m, chance_margin_last_m: mean tightening of eqs. 9-10 at
            the first and last horizon stage, m (0 for the deterministic method).
        solve_time_mean_ms, solve_time_p99_ms, solve_time_max_ms: wall-clock solve
            time per step, ms.

    Examples:
        >>> import ccmpc
        >>> scenario = ccmpc.builtin_scenario("paper-dynamic-obstacles")
        >>> metrics = ccmpc.measure(ccmpc.simulate(scenario, seed=1, duration=0.5))
        >>> ccmpc.RunMetrics.from_dict(metrics.to_dict()) == metrics
        True
        >>> list(metrics.to_dict())[:4]
        ['scenario', 'method', 'seed', 'duration_s']
    """

    scenario: str
    method: str
    seed: int | None
    duration_s: float
    uavs: tuple[UavMetrics, ...]
    collisions: int
    collision_steps: int
    collision_steps_during: dict[str, int] | None
    uav_steps: int
    min_separation_m: float | None
    fallbacks: int
    recoveries: int | None
    solver_status: dict[str, int] | None
    chance_margin_first_m: float
    chance_margin_last_m: float
    solve_time_mean_ms: float
    solve_time_p99_ms: float
    solve_time_max_ms: float
    #: how the run ended (:class:`ccmpc.sim.components.RunStatus` value; None in records
    #: without it)
    status: str | None = None
    #: (UAV, body) encounters within 1 m of clearance, and those with contact
    encounters: int | None = None
    encounters_with_collision: int | None = None
    #: per calibration bin (ccmpc.analysis.encounters.CALIBRATION_BINS), per run:
    #: (samples, violations, predicted_sum), the sum of the samples' predicted
    #: stage-0 probabilities, or (samples, violations) in records without the sums
    #: (metrics.json: a list of 2- or 3-element lists)
    calibration: tuple[tuple[int, int] | tuple[int, int, float], ...] | None = None
    #: UAV-steps whose chance constraints used a delta above the configured one (the
    #: risk relaxation, ccmpc.avoidance.risk_relaxation); None (and no key in
    #: metrics.json) when the relaxation is off
    relaxed_steps: int | None = None

    @property
    def min_clearance_m(self) -> float | None:
        """Smallest clearance of any UAV, m (None: no UAV had any other body)."""
        values = [u.min_clearance_m for u in self.uavs if u.min_clearance_m is not None]
        return min(values) if values else None

    def to_dict(self) -> dict[str, Any]:
        """The metrics.json object."""
        return {
            "scenario": self.scenario,
            "method": self.method,
            "seed": self.seed,
            "duration_s": self.duration_s,
            "uavs": [u.to_dict() for u in self.uavs],
            "collisions": self.collisions,
            "collision_steps": self.collision_steps,
            "collision_steps_during": None
            if self.collision_steps_during is None
            else dict(self.collision_steps_during),
            "uav_steps": self.uav_steps,
            "min_separation_m": self.min_separation_m,
            "fallbacks": self.fallbacks,
            "recoveries": self.recoveries,
            "solver_status": None if self.solver_status is None else dict(self.solver_status),
            "chance_margin_m": {
                "first_stage": self.chance_margin_first_m,
                "last_stage": self.chance_margin_last_m,
            },
            "solve_time_ms": {
                "mean": self.solve_time_mean_ms,
                "p99": self.solve_time_p99_ms,
                "max": self.solve_time_max_ms,
            },
            "status": self.status,
            "encounters": self.encounters,
            "encounters_with_collision": self.encounters_with_collision,
            "calibration": None
            if self.calibration is None
            else [list(row) for row in self.calibration],
        } | ({} if self.relaxed_steps is None else {"relaxed_steps": self.relaxed_steps})

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], where: str = "") -> RunMetrics:
        """Read a metrics.json object; DataError naming the key (after ``where``) if bad."""
        if not isinstance(data, Mapping):
            raise DataError(f"{where.rstrip('.') or 'metrics'}: expected an object")
        uavs = _field(data, "uavs", where)
        if not isinstance(uavs, list) or not uavs:
            raise DataError(f"{where}uavs: expected a non-empty list, got {uavs!r}")
        scenario, method = _field(data, "scenario", where), _field(data, "method", where)
        for key, value in (("scenario", scenario), ("method", method)):
            if not isinstance(value, str):
                raise DataError(f"{where}{key}: expected a string, got {value!r}")
        read = _Reader(data, where)
        margin, solve = read.part("chance_margin_m"), read.part("solve_time_ms")
        return cls(
            scenario=scenario,
            method=method,
            seed=read.count("seed", required=False),
            duration_s=read.number("duration_s"),
            uavs=tuple(UavMetrics.from_dict(u, f"{where}uavs[{i}].") for i, u in enumerate(uavs)),
            collisions=read.count("collisions"),
            collision_steps=read.count("collision_steps"),
            collision_steps_during=read.counts("collision_steps_during"),
            uav_steps=read.count("uav_steps"),
            min_separation_m=read.number("min_separation_m", optional=True),
            fallbacks=read.count("fallbacks"),
            recoveries=read.count("recoveries", required=False),
            solver_status=read.counts("solver_status"),
            chance_margin_first_m=margin.number("first_stage"),
            chance_margin_last_m=margin.number("last_stage"),
            solve_time_mean_ms=solve.number("mean"),
            solve_time_p99_ms=solve.number("p99"),
            solve_time_max_ms=solve.number("max"),
            status=_optional_string(data.get("status"), f"{where}status"),
            encounters=read.count("encounters", required=False),
            encounters_with_collision=read.count("encounters_with_collision", required=False),
            calibration=_calibration(data.get("calibration"), f"{where}calibration"),
            relaxed_steps=read.count("relaxed_steps", required=False),
        )


def _optional_string(value: Any, key: str) -> str | None:
    if value is None or isinstance(value, str):
        return value
    raise DataError(f"{key}: expected a string, got {value!r}")


def _calibration(
    value: Any, key: str
) -> tuple[tuple[int, int] | tuple[int, int, float], ...] | None:
    """metrics.json ``calibration``: per bin [samples, violations, predicted_sum], or
    [samples, violations] in records without the predicted sums."""
    if value is None:
        return None
    if not isinstance(value, list):
        raise DataError(f"{key}: expected a list of [samples, violations], got {value!r}")
    rows: list[tuple[int, int] | tuple[int, int, float]] = []
    for i, row in enumerate(value):
        if not isinstance(row, list) or len(row) not in (2, 3):
            raise DataError(
                f"{key}[{i}]: expected [samples, violations(, predicted_sum)], got {row!r}"
            )
        samples = _count(row[0], f"{key}[{i}][0]")
        violations = _count(row[1], f"{key}[{i}][1]")
        if violations > samples:
            raise DataError(f"{key}[{i}]: more violations than samples, got {row!r}")
        if len(row) == 2:
            rows.append((samples, violations))
            continue
        total = _number(row[2], f"{key}[{i}][2]")
        if not 0.0 <= total <= samples:
            raise DataError(f"{key}[{i}][2]: predicted_sum must lie in [0, samples], got {row!r}")
        rows.append((samples, violations, total))
    return tuple(rows)
