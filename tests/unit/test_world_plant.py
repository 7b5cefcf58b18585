"""Plant mismatch: perturbed parameters, Ornstein-Uhlenbeck wind and its action on
the model plant."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from ccmpc.errors import InvalidArgumentError
from ccmpc.plants import ModelPlant
from ccmpc.plants.perturbation import lambdified_dynamics, perturbable_fields, perturbed_model
from ccmpc.plants.wind import OrnsteinUhlenbeckWind, WindDriven, wind_forcing
from ccmpc.vehicles import AttitudeMultirotor, DoubleIntegrator
from ccmpc.vehicles.compiled import compiled_dynamics

pytestmark = pytest.mark.unit

MODEL = AttitudeMultirotor()


def test_perturbation_scales_physical_parameters_only():
    names = perturbable_fields(MODEL)
    assert "drag_x" in names and "attitude_time_constant" in names
    assert not {"gravity", "radius", "max_tilt", "max_yaw", "max_vertical_speed"} & set(names)
    same, factors = perturbed_model(MODEL, 0.0, np.random.default_rng(0))
    assert same == MODEL and set(factors.values()) == {1.0}
    model, factors = perturbed_model(MODEL, 0.2, np.random.default_rng(1))
    for f in dataclasses.fields(MODEL):
        ratio = getattr(model, f.name) / getattr(MODEL, f.name)
        expected = factors.get(f.name, 1.0)
        assert ratio == pytest.approx(expected)
        assert 0.8 <= ratio <= 1.2
    again, _ = perturbed_model(MODEL, 0.2, np.random.default_rng(1))
    assert again == model  # seeded


def test_perturbation_factors_are_uniform_in_the_band():
    f, rng = 0.3, np.random.default_rng(9)
    draws = np.array([list(perturbed_model(MODEL, f, rng)[1].values()) for _ in range(3000)])
    # U(1 - f, 1 + f): mean 1, variance f^2 / 3
    assert abs(draws.mean() - 1) < 5 * f / np.sqrt(3 * draws.size)
    assert draws.var() == pytest.approx(f**2 / 3, rel=0.05)
    assert draws.min() >= 1 - f and draws.max() <= 1 + f
    with pytest.raises(InvalidArgumentError, match="parameter_perturbation"):
        perturbed_model(MODEL, 1.0, rng)


@pytest.mark.parametrize("model", [AttitudeMultirotor(drag_x=0.4), DoubleIntegrator()])
def test_lambdified_dynamics_equals_the_compiled_code(model):
    rng = np.random.default_rng(4)
    f, g = lambdified_dynamics(model), compiled_dynamics(model)
    for _ in range(5):
        x = rng.normal(size=model.n_x)
        u = rng.uniform(-0.3, 0.3, size=model.n_u)
        np.testing.assert_allclose(f(x, u), g(x, u), rtol=1e-12, atol=1e-12)


def test_ou_wind_has_the_stationary_variance_and_correlation_time():
    """Var = std^2 at every instant (started stationary), corr(w(0), w(t)) = e^(-t/T)."""
    mean, std, T = np.array([1.0, -0.5, 0.0]), np.array([0.6, 0.3, 0.1]), 0.8
    wind = OrnsteinUhlenbeckWind(mean, std, T)
    t = np.arange(0.0, 1.61, 0.04)
    rng = np.random.default_rng(77)
    n = 3000
    paths = np.array([wind.velocities(t, rng) for _ in range(n)])  # (n, K, 3)
    tol = 5 * np.sqrt(2 / n)
    for k in (0, 20, 40):
        np.testing.assert_allclose(paths[:, k].var(axis=0), std**2, rtol=tol)
        assert np.all(np.abs(paths[:, k].mean(axis=0) - mean) < 5 * std / np.sqrt(n))
    for k in (5, 20, 40):
        rho = np.corrcoef(paths[:, 0, 0], paths[:, k, 0])[0, 1]
        assert rho == pytest.approx(np.exp(-t[k] / T), abs=5 / np.sqrt(n))


def test_ou_wind_validation():
    with pytest.raises(InvalidArgumentError, match="time_constant"):
        OrnsteinUhlenbeckWind(np.zeros(3), np.ones(3), 0.0)
    with pytest.raises(InvalidArgumentError, match="std"):
        OrnsteinUhlenbeckWind(np.zeros(3), -np.ones(3), 1.0)


def test_wind_is_drag_towards_the_air_velocity():
    """The horizontal term equals the model's own drag evaluated at v - w minus at v."""
    rng = np.random.default_rng(3)
    f = compiled_dynamics(MODEL)
    x, u, w = rng.normal(size=MODEL.n_x), np.zeros(4), np.array([0.7, -0.4, 0.2])
    shifted = x.copy()
    shifted[MODEL.state.slice("velocity")] -= w
    expected = f(shifted, u) - f(x, u)
    acc = MODEL.state.slice("acceleration")
    np.testing.assert_allclose(wind_forcing(MODEL, w)[acc][:2], expected[acc][:2], rtol=1e-12)


def test_model_plant_in_steady_wind_drifts_with_the_air():
    """Zero command, constant wind: the horizontal velocity settles at the wind's."""
    w = np.array([0.5, -0.3, 0.0])
    plant = WindDriven(ModelPlant(MODEL, substeps=2), np.tile(w, (3000, 1)))
    for _ in range(3000):  # 30 s, several drag time constants
        plant.step(np.zeros(4), 0.01)
    v = plant.state[MODEL.state.slice("velocity")]
    np.testing.assert_allclose(v[:2], w[:2], atol=0.01)
    calm = ModelPlant(MODEL, substeps=2)
    calm.step(np.zeros(4), 0.01)
    assert np.all(calm.state == 0)


def test_double_integrator_wind_is_an_added_acceleration():
    model = DoubleIntegrator()
    out = wind_forcing(model, np.array([1.0, 2.0, 3.0]))
    assert np.all(out[model.state.slice("position")] == 0)
    assert np.all(out[model.state.slice("velocity")] > 0)
