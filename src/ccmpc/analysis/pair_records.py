"""The per-step encounter records of a run as one list of (step, UAV, body) records.

A run keeps a record of a (UAV, body) pair at a step when the UAV's OCP holds that
body then: in a slotted OCP (a :class:`~ccmpc.avoidance.neighbourhood.Neighbourhood`)
the bodies in the UAV's slots at that step, in an unslotted OCP every body (every
pair, every step). trajectory.npz stores them as coordinate lists, one entry per
record, in the order (step, UAV, body) (docs/reference/output-files.md):

* ``record_step``, ``record_uav``, ``record_body`` (R,) int32: the step k, the UAV i
  and the body b (obstacles first, then the other UAVs in index order);
* ``record_chance_g`` (R,), ``record_violation_probability`` (R, 2),
  ``record_in_violating_halfspace`` (R,) and ``record_clearance`` (R,) (m): the
  values :mod:`ccmpc.sim.records` describes.

Files written by earlier versions hold the same values dense over every pair
(``chance_g`` (K, n, B), ``violation_probability`` (K, n, B, 2),
``in_violating_halfspace`` (K, n, B), ``clearance`` (K, n, B));
:func:`pair_records` reads either form.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["COMPACT_NAMES", "PairRecords", "dense_arrays", "pair_records"]

#: the record arrays of the compact form, by field of :class:`PairRecords`
COMPACT_NAMES = {
    "step": "record_step",
    "uav": "record_uav",
    "body": "record_body",
    "chance_g": "record_chance_g",
    "violation_probability": "record_violation_probability",
    "in_violating_halfspace": "record_in_violating_halfspace",
    "clearance": "record_clearance",
}
_DENSE = ("chance_g", "violation_probability", "in_violating_halfspace")


@dataclass(frozen=True)
class PairRecords:
    """The records of a run of ``shape`` = (K steps, n UAVs, B bodies per UAV), one
    entry per record (module docs); ``clearance`` is None where not computed."""

    shape: tuple[int, int, int]
    step: np.ndarray
    uav: np.ndarray
    body: np.ndarray
    chance_g: np.ndarray
    violation_probability: np.ndarray
    in_violating_halfspace: np.ndarray
    clearance: np.ndarray | None = None

    def of_uav(self, i: int) -> np.ndarray:
        """The positions (indices into the record arrays) of UAV i's records."""
        return np.flatnonzero(self.uav == i)


def _shape(arrays: dict[str, np.ndarray]) -> tuple[int, int, int]:
    K, n = arrays["p"].shape[:2]
    return K, n, arrays["obstacle_axes"].shape[0] + n - 1


def pair_records(arrays: dict[str, np.ndarray]) -> PairRecords | None:
    """The records of a run's arrays (trajectory.npz's), compact or dense (module
    docs); None when the arrays hold none."""
    if COMPACT_NAMES["step"] in arrays:
        fields = {f: arrays.get(name) for f, name in COMPACT_NAMES.items()}
        if fields["clearance"] is None and "clearance" in arrays:  # a dense clearance
            fields["clearance"] = arrays["clearance"][fields["step"], fields["uav"], fields["body"]]
        return PairRecords(shape=_shape(arrays), **fields)
    if not all(name in arrays for name in _DENSE[1:]):
        return None
    probability = arrays["violation_probability"]
    K, n, B = probability.shape[:3]
    step, uav, body = (a.reshape(-1) for a in np.indices((K, n, B), dtype=np.int32))
    chance_g, clearance = arrays.get("chance_g"), arrays.get("clearance")
    return PairRecords(
        shape=(K, n, B),
        step=step,
        uav=uav,
        body=body,
        chance_g=np.full(K * n * B, np.nan) if chance_g is None else chance_g.reshape(-1),
        violation_probability=probability.reshape(-1, 2),
        in_violating_halfspace=arrays["in_violating_halfspace"].reshape(-1),
        clearance=None if clearance is None else clearance.reshape(-1),
    )


def dense_arrays(records: PairRecords) -> dict[str, np.ndarray]:
    """The records laid out dense over every (step, UAV, body), the layout of earlier
    versions (NaN and False where a pair has no record)."""
    K, n, B = records.shape
    at = (records.step, records.uav, records.body)
    out = {
        "chance_g": np.full((K, n, B), np.nan),
        "violation_probability": np.full((K, n, B, 2), np.nan),
        "in_violating_halfspace": np.zeros((K, n, B), dtype=bool),
    }
    out["chance_g"][at] = records.chance_g
    out["violation_probability"][at] = records.violation_probability
    out["in_violating_halfspace"][at] = records.in_violating_halfspace
    if records.clearance is not None:
        out["clearance"] = np.full((K, n, B), np.nan)
        out["clearance"][at] = records.clearance
    return out
