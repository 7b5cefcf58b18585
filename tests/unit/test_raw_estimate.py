"""The deliberately weak estimate ``[sensing] estimate = "raw"``: the latest readings
as the estimate, the sensors' R as their covariance (checked by sampling)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from ccmpc.estimation import VehicleFilter, poly_covariance
from ccmpc.estimation.raw_estimate import RawReadingEstimate
from ccmpc.scenarios import resolve_scenario
from ccmpc.sensors.state_sensor import StateSensor
from ccmpc.vehicles import AttitudeMultirotor

pytestmark = pytest.mark.unit


def _filter(model, std):
    n = model.n_x
    return VehicleFilter.for_model(
        model,
        0.01,
        np.diag(np.full(n, 1e-4)),
        std,
        np.zeros(n),
        np.eye(n) * 1e-2,
        (1.0, 100),
        0.3,
    )


def test_raw_estimate_reports_the_reading_with_the_sensor_covariance():
    model = AttitudeMultirotor()
    std = model.measurement_std(0.09, 0.05)
    inner = _filter(model, std)
    raw = RawReadingEstimate(inner)
    idx = model.measurement_indices()
    truth = np.linspace(0.1, 1.1, model.n_x)
    sensor = StateSensor(idx, std, np.random.default_rng(3))
    errors = []
    for _ in range(4000):
        y = sensor.measure(truth)
        raw.correct(y)
        x, P = raw.mean_and_covariance()
        assert np.array_equal(x[idx], y)  # the measured entries are the reading
        errors.append(x[idx] - truth[idx])
        raw.predict(np.zeros(model.n_u))
    errors = np.array(errors)
    R = np.diag(np.asarray(std) ** 2)
    # the covariance the estimate states is what its errors have (sampling check)
    sample = np.cov(errors.T)
    assert np.allclose(np.diag(sample), np.diag(R), rtol=0.1)
    corr = sample / np.sqrt(np.outer(np.diag(sample), np.diag(sample)))
    assert np.abs(corr - np.eye(len(idx))).max() < 0.07  # 4.4 sigma of 1/sqrt(4000)
    raw.correct(sensor.measure(truth))
    x, P = raw.mean_and_covariance()
    assert np.allclose(P[np.ix_(idx, idx)], R)
    others = np.setdiff1d(np.arange(model.n_x), idx)
    assert np.all(P[np.ix_(idx, others)] == 0.0)
    # the horizon cubic starts from that P: at tau = 0 the position block is R's
    pos = model.state.indices("position")
    cov0 = poly_covariance(raw.estimate().position_covariance_poly, 0.0)
    assert np.allclose(cov0, R[:3, :3], rtol=0.05)
    assert np.allclose(inner.horizon_covariance(1.0, 100, P)[0], P[np.ix_(pos, pos)])
    # the prediction the others use has the reading's position and R's covariance
    pred = raw.prediction(0.1)
    assert np.array_equal(pred.position, x[pos])
    assert np.allclose(poly_covariance(pred.covariance_poly, 0.0), R[:3, :3], rtol=0.05)


def test_without_a_reading_the_raw_estimate_is_the_filters():
    model = AttitudeMultirotor()
    inner = _filter(model, model.measurement_std(0.09, 0.09))
    raw = RawReadingEstimate(inner)
    raw.correct(None)  # a dropout
    x, P = raw.mean_and_covariance()
    assert np.array_equal(x, inner.x) and np.array_equal(P, inner.P)


def test_raw_estimate_is_a_scenario_setting_and_refuses_unknown_names(tmp_path):
    sc = resolve_scenario("paper-dynamic-obstacles")
    assert sc.sensing.estimate == "kalman"
    bad = tmp_path / "s.toml"
    bad.write_text(
        'name = "s"\nduration = 1.0\n[[uav]]\noffset = [0, 0, 0]\n[sensing]\nestimate = "magic"\n'
    )
    from ccmpc.errors import ScenarioError
    from ccmpc.scenarios import load_scenario

    with pytest.raises(ScenarioError, match=r"sensing\.estimate"):
        load_scenario(bad)
    assert dataclasses.replace(sc.sensing, estimate="raw").estimate == "raw"
