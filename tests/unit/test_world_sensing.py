"""Degraded sensing: latency in control steps, dropouts, and the estimator that only
predicts over a lost reading; the assembly leaves everything as it was when off."""

from __future__ import annotations

import numpy as np
import pytest

from ccmpc.errors import InvalidArgumentError
from ccmpc.estimation import VehicleFilter
from ccmpc.scenarios import resolve_scenario
from ccmpc.scenarios.sections import SensingConfig
from ccmpc.sensors import DropoutSensor, LatentSensor, SkipMissing, StateSensor
from ccmpc.sim import assembly
from ccmpc.vehicles import AttitudeMultirotor

pytestmark = pytest.mark.unit

MODEL = AttitudeMultirotor()


class Exact:
    """A noiseless sensor that counts its calls."""

    calls = 0

    def measure(self, x):
        self.calls += 1
        return np.array(x, dtype=float)


def test_latency_reports_the_state_of_L_steps_ago():
    sensor = LatentSensor(Exact(), 3)
    readings = [sensor.measure(np.array([float(k)]))[0] for k in range(8)]
    assert readings == [0, 0, 0, 0, 1, 2, 3, 4]
    assert [LatentSensor(Exact(), 0).measure(np.array([k]))[0] for k in range(3)] == [0, 1, 2]
    with pytest.raises(InvalidArgumentError, match="latency_steps"):
        LatentSensor(Exact(), -1)


def test_dropouts_lose_the_given_fraction_and_keep_the_noise_stream_aligned():
    inner = Exact()
    p, n = 0.3, 20000
    sensor = DropoutSensor(inner, p, np.random.default_rng(8))
    lost = sum(sensor.measure(np.zeros(2)) is None for _ in range(n))
    assert inner.calls == n  # measured whether lost or not
    assert lost == sensor.lost
    assert abs(lost / n - p) < 5 * np.sqrt(p * (1 - p) / n)
    with pytest.raises(InvalidArgumentError, match="dropout_probability"):
        DropoutSensor(inner, 1.0, np.random.default_rng(0))


def _filter():
    ts = 0.01
    n = MODEL.n_x
    return VehicleFilter.for_model(
        MODEL, ts, 1e-4 * np.eye(n), np.full(6, 0.09), np.zeros(n), 0.01 * np.eye(n),
        (1.0, 10), 0.3,
    )  # fmt: skip


def test_a_lost_reading_leaves_the_filter_predicting_only():
    f, reference = SkipMissing(_filter()), _filter()
    y = np.full(6, 0.2)
    f.correct(None)  # lost: no update
    np.testing.assert_array_equal(f.inner.x, reference.x)
    np.testing.assert_array_equal(f.inner.P, reference.P)
    u = np.array([0.1, 0.0, 0.0, 0.2])
    f.predict(u)
    reference.predict(u)
    np.testing.assert_array_equal(f.estimate().x, reference.estimate().x)
    f.correct(y)
    reference.correct(y)
    np.testing.assert_array_equal(f.inner.P, reference.P)
    # over many lost readings the position variance only grows
    before = f.inner.P[6, 6]
    for _ in range(20):
        f.correct(None)
        f.predict(u)
    assert f.inner.P[6, 6] > before


def test_assembly_wraps_only_what_is_switched_on():
    scenario = resolve_scenario("paper-dynamic-obstacles")
    sensor = StateSensor(MODEL.measurement_indices(), np.full(6, 0.09), np.random.default_rng(0))
    estimator = _filter()
    same = assembly._degraded_sensing(scenario, sensor, estimator, np.random.default_rng(1))
    assert same == (sensor, estimator)
    degraded = scenario.replace(sensing=SensingConfig(latency_steps=2, dropout_probability=0.1))
    s, e = assembly._degraded_sensing(degraded, sensor, estimator, np.random.default_rng(1))
    assert isinstance(s, DropoutSensor) and isinstance(s.inner, LatentSensor)
    assert isinstance(e, SkipMissing) and e.inner is estimator


def test_the_skipping_estimator_copies_like_the_filter():
    """deepcopy (the steady-state covariances of deterministic-matched) works through
    the wrapper and leaves the original alone."""
    import copy

    wrapped = SkipMissing(_filter())
    twin = copy.deepcopy(wrapped)
    twin.predict(np.array([0.1, 0.0, 0.0, 0.0]))
    assert twin.inner is not wrapped.inner
    assert not np.array_equal(twin.P, wrapped.P)  # attributes forwarded to the filter
