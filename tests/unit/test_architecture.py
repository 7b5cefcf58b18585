"""The architecture's contracts: named layouts, vehicle models, the method registry,
the split configuration and the thin loop's run status (with fake components)."""

from __future__ import annotations

import dataclasses
import math
import pkgutil

import numpy as np
import pytest
import sympy as sp

import ccmpc.avoidance.methods as methods_package
from ccmpc.avoidance.config import (
    AvoidanceSettings,
    ControllerConfig,
    CostWeights,
    PredictionSettings,
    SolverSettings,
)
from ccmpc.avoidance.formation_ocp import formation_parameters
from ccmpc.avoidance.registry import get_method, method_names
from ccmpc.components import ControlInfo, Reference
from ccmpc.errors import ConfigError, ProblemDefinitionError
from ccmpc.estimation.predictor import BodyPrediction, Estimate
from ccmpc.sim.components import RunStatus
from ccmpc.sim.log import RunLog
from ccmpc.sim.loop import ClosedLoop, Vehicle, run_loop
from ccmpc.vehicles import VEHICLES, AttitudeMultirotor, Block, DoubleIntegrator, NamedLayout

pytestmark = pytest.mark.unit


# ------------------------------------------------------------------ layouts
def test_named_layout_gives_every_offset_once():
    layout = NamedLayout.of(
        Block("a", ("a0",)), Block("b", ("b0", "b1", "b2")), Block("c", ("c0",))
    )
    assert layout.size == 5 and layout.slice("b") == slice(1, 4) and layout.index("c") == 4
    assert [str(s) for s in layout.symbols()] == ["a0", "b0", "b1", "b2", "c0"]
    v = layout.pack({"a": 1.0, "b": [2, 3, 4], "c": 5})
    assert v.tolist() == [1, 2, 3, 4, 5]
    with pytest.raises(ProblemDefinitionError, match="no value for block"):
        layout.pack({"a": 1.0})
    with pytest.raises(ProblemDefinitionError, match="no block 'd'"):
        layout.slice("d")
    with pytest.raises(ProblemDefinitionError, match="declared twice"):
        NamedLayout.of(Block("a", ("x",)), Block("a", ("y",)))


def test_formation_parameters_follow_the_declaration():
    layout = formation_parameters(2, 1)
    assert layout.size == 32 + 3 * 30
    assert layout.slice("kappa") == slice(31, 32)
    assert layout.slice("body1.position") == slice(62, 65)
    symbols = [str(s) for s in layout.layout.symbols()]
    assert symbols == [f"q{i}" for i in range(layout.size)]  # names follow the offsets


# ------------------------------------------------------------------ vehicles
@pytest.mark.parametrize("model", [AttitudeMultirotor(), DoubleIntegrator()])
def test_vehicle_models_declare_what_the_loop_reads(model):
    assert VEHICLES[model.name] is type(model)
    for name in ("position", "velocity"):
        assert model.state.block(name).size == 3
    f = model.dynamics(sp.Matrix(model.state_symbols()), sp.Matrix(model.input_symbols()))
    assert f.shape == (model.n_x, 1) and len(model.input_bounds()) == model.n_u
    p = model.state.symbols()
    dp = f[model.state.slice("position"), 0]
    assert list(dp) == list(p[model.state.slice("velocity")])  # dp/dt = v in every model
    assert set(model.input_weights) == set(model.input.names)
    assert all(hasattr(CostWeights(), w) for w in model.input_weights.values())
    assert len(model.measurement_indices()) == len(model.measurement_std(0.1, 0.2))
    # the brake opposes the velocity and keeps the bounds
    u = model.safe_command(np.array([1.0, -2.0, 0.5]))
    lo, hi = np.array(model.input_bounds()).T
    assert np.all(u >= lo) and np.all(u <= hi)


def test_double_integrator_brake_decelerates():
    u = DoubleIntegrator(max_acceleration=3.0).safe_command(np.array([1.0, -5.0, 0.2]))
    assert np.allclose(u, [-1.0, 3.0, -0.2])


# ------------------------------------------------------------------ registry
def test_registry_lists_every_method_module():
    import importlib

    modules = [m.name for m in pkgutil.iter_modules(methods_package.__path__)]
    names = {
        importlib.import_module(f"{methods_package.__name__}.{m}").METHOD.name for m in modules
    }
    assert set(method_names()) == names and len(names) == len(modules)  # one method per file
    assert method_names()[:2] == ("ccmpc", "deterministic")
    assert {"deterministic-squared", "deterministic-matched", "orca", "potential-field"} <= names
    assert get_method("ccmpc").uses_covariance and not get_method("deterministic").uses_covariance
    with pytest.raises(ConfigError, match="unknown method 'nope'; choose one of ccmpc"):
        get_method("nope")


# ------------------------------------------------------------------ configuration
@pytest.mark.parametrize(
    "build, field",
    [
        (lambda: ControllerConfig(delta=0.7), "delta"),
        (lambda: AvoidanceSettings(delta=0.7), "delta"),
        (lambda: AvoidanceSettings(delta=0.0), "delta"),
        (lambda: AvoidanceSettings(method="orca-typo"), "method"),
        (lambda: SolverSettings(zeta=200.0), "zeta"),  # zeta * Ts = 2
        (lambda: SolverSettings(kmax=0), "kmax"),
        (lambda: SolverSettings(shooting="triple"), "shooting"),
        (lambda: CostWeights(q_position=-1.0), "q_position"),
        (
            lambda: PredictionSettings(neighbour_acceleration_std=float("nan")),
            "neighbour_acceleration_std",
        ),
        (lambda: ControllerConfig(not_a_setting=1.0), "not_a_setting"),
    ],
)
def test_each_section_validates_itself(build, field):
    with pytest.raises(ConfigError) as info:
        build()
    assert info.value.field == field


def test_flat_names_read_and_replace_their_section():
    cfg = ControllerConfig(kmax=10, delta=0.01, q_position=2.0)
    assert cfg.solver.kmax == 10 and cfg.kmax == 10
    assert cfg.avoidance.delta == 0.01 and cfg.q_position == 2.0
    changed = dataclasses.replace(cfg, method="deterministic")
    assert changed.method == "deterministic" and changed.kmax == 10 and changed.cost == cfg.cost
    names = [f.name for f in ControllerConfig.setting_fields()]
    assert len(names) == len(set(names))  # every flat name belongs to one section
    assert set(cfg.flat()) == set(names)
    sweep = ControllerConfig.sweep_keys()
    assert "delta" in sweep and "kmax" in sweep
    assert "fd_epsilon" not in sweep and "method" not in sweep and "sampling_time" not in sweep
    assert math.erf(cfg.erfinv_term) == pytest.approx(1.0 - 2.0 * 0.01, rel=1e-12)


# ------------------------------------------------------------------ the loop
class _FakePlant:
    def __init__(self, blow_up_at=None):
        self.state = np.zeros(6)
        self.steps = 0
        self.blow_up_at = blow_up_at

    def step(self, u, duration):
        self.steps += 1
        self.state = self.state + duration * np.concatenate([u, self.state[:3]])
        if self.steps == self.blow_up_at:
            self.state[3] = np.nan


class _FakeEstimator:
    def __init__(self, plant):
        self.plant = plant
        self.x = np.zeros(6)

    def correct(self, y):
        self.x = y.copy()

    def predict(self, u):
        pass

    def estimate(self):
        return Estimate(self.x, np.zeros((4, 6)))

    def prediction(self, size=0.0):
        return BodyPrediction(self.x[3:], self.x[:3], np.zeros((4, 6)), size)


class _FakeController:
    def __init__(self):
        self.seen = []

    def command(self, t, estimate, reference, predictions):
        self.seen.append(len(predictions))
        return -estimate.x[:3], ControlInfo(residual=0.0, status=0, mode=0)


def _loop(blow_up_at=None, n=2):
    vehicles = []
    for _ in range(n):
        plant = _FakePlant(blow_up_at)
        vehicles.append(
            Vehicle(
                plant=plant,
                sensor=type("S", (), {"measure": staticmethod(lambda x: x)})(),
                estimator=_FakeEstimator(plant),
                controller=_FakeController(),
                reference=lambda t: Reference(np.ones(3), np.zeros(3)),
                size=0.1,
                position=slice(3, 6),
            )
        )
    return ClosedLoop(vehicles, [], 0.1)


def test_loop_runs_to_the_end_and_each_controller_sees_the_others():
    loop = _loop()
    log = RunLog(0.1 * np.arange(11), 2, 3, 0, record_timing=False)
    assert run_loop(loop, log) is RunStatus.COMPLETED
    assert log.t.size == 11 and np.all(log.target == 1.0)
    assert all(v.controller.seen == [1] * 11 for v in loop.vehicles)
    assert all(v.plant.steps == 10 for v in loop.vehicles)


def test_non_finite_state_stops_the_run_with_numerical_failure():
    loop = _loop(blow_up_at=4)
    log = RunLog(0.1 * np.arange(11), 2, 3, 0, record_timing=False)
    assert run_loop(loop, log) is RunStatus.NUMERICAL_FAILURE
    assert log.t.size == 4 and log.p.shape == (4, 2, 3) and np.all(np.isfinite(log.p))
