"""RotorPy's rigid body as the true plant: hover holds, tilt and climb commands act
the way eq. 1 says, wind blows it downwind, the 11-state mapping is consistent, a
short closed loop runs; a clear one-line error when rotorpy is missing."""

from __future__ import annotations

import sys

import numpy as np
import pytest

from ccmpc.errors import ScenarioError
from ccmpc.vehicles import AttitudeMultirotor

pytestmark = pytest.mark.integration

MODEL = AttitudeMultirotor()
A, V, P, S = (
    MODEL.state.slice(b) for b in ("acceleration", "velocity", "position", "sensor_velocity")
)


def test_missing_rotorpy_is_a_one_line_error(monkeypatch):
    from ccmpc.plants import rotorpy_plant

    monkeypatch.setitem(sys.modules, "rotorpy.vehicles.multirotor", None)
    with pytest.raises(ScenarioError) as info:
        rotorpy_plant.RotorPyPlant()
    assert "pip install 'ccmpc[rotorpy]'" in str(info.value)
    assert "\n" not in str(info.value)


rotorpy = pytest.importorskip("rotorpy")
from ccmpc.plants.rotorpy_plant import RotorPyPlant  # noqa: E402


def fly(u, seconds, **kwargs):
    plant = RotorPyPlant(MODEL, **kwargs)
    for _ in range(round(seconds / 0.01)):
        plant.step(np.asarray(u, dtype=float), 0.01)
    return plant


def test_hover_holds():
    x0 = np.zeros(MODEL.n_x)
    x0[P] = [1.0, -2.0, 0.5]
    plant = fly([0, 0, 0, 0], 1.0, x0=x0)
    assert np.all(np.isfinite(plant.state))
    np.testing.assert_allclose(plant.state[P], x0[P], atol=1e-3)
    np.testing.assert_allclose(plant.state[V], 0, atol=1e-3)


@pytest.mark.parametrize(
    ("u", "axis", "sign"),
    [([0.0, 0.1, 0.0, 0.0], 0, +1), ([0.0, -0.1, 0.0, 0.0], 0, -1), ([0.1, 0.0, 0.0, 0.0], 1, -1)],
)
def test_tilt_accelerates_the_way_the_model_says(u, axis, sign):
    """theta_c > 0 accelerates +x, phi_c > 0 accelerates -y (eq. 1 at psi = 0), with
    about the model's magnitude g tan(k theta_c) before drag builds up; height held."""
    plant = fly(u, 0.5)
    a_model = 9.81 * np.tan(1.1 * 0.1)
    v = plant.state[V]
    assert sign * v[axis] > 0.3 * 0.5 * a_model
    assert abs(v[1 - axis]) < 0.05 * abs(v[axis])
    assert abs(plant.state[P][2]) < 0.02
    assert sign * plant.state[A][axis] > 0.5 * a_model


def test_climb_command_reaches_the_models_vertical_speed():
    plant = fly([0, 0, 0, 0.5], 4.0)
    assert plant.state[V][2] == pytest.approx(MODEL.vertical_gain * 0.5, rel=0.03)


def test_sensor_velocity_is_the_lagged_velocity():
    plant = fly([0.0, 0.1, 0.0, 0.0], 1.0)
    v, s = plant.state[V][:2], plant.state[S]
    assert 0 < s[0] < v[0]  # lags an increasing velocity
    # the lag of a first-order filter tau_s behind a ramp: about a * tau_s
    assert v[0] - s[0] == pytest.approx(plant.state[A][0] * MODEL.sensor_time_constant, rel=0.3)


def test_wind_pushes_downwind():
    plant = RotorPyPlant(MODEL)
    plant.wind = np.array([3.0, 0.0, 0.0])
    for _ in range(100):
        plant.step(np.zeros(4), 0.01)
    assert plant.state[V][0] > 0.01


def test_perturbed_mass_sinks_until_the_climb_loop_integrates():
    """The thrust loop keeps the nominal mass: a 20 % heavier body sinks at first,
    and the loop's integral brings its vertical speed back to zero."""
    heavy = RotorPyPlant(MODEL, factors={"mass": 1.2})
    z, vz = [], []
    for _ in range(500):
        heavy.step(np.zeros(4), 0.01)
        z.append(heavy.state[P][2])
        vz.append(heavy.state[V][2])
    assert min(z) < -0.02
    assert abs(vz[-1]) < 0.02 and abs(vz[-1]) < 0.2 * max(np.abs(vz))


@pytest.mark.slow  # compiles the formation OCP in a fresh cache (about a minute)
def test_short_closed_loop_with_the_rotorpy_plant():
    from ccmpc.scenarios import resolve_scenario
    from ccmpc.sim.simulate import RunStatus, simulate

    scenario = resolve_scenario("paper-dynamic-obstacles")
    result = simulate(scenario, duration=0.3, plant="rotorpy", record_timing=False)
    assert result.status is RunStatus.COMPLETED
    assert np.all(np.isfinite(result.p))
    with pytest.raises(ScenarioError, match="--plant"):
        simulate(scenario, duration=0.3, plant="gazebo")
