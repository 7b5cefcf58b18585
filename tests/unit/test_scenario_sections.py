"""Every scenario section checks itself: built in Python, read from TOML or changed by
``--set``, a bad value raises the same message naming its key."""

from __future__ import annotations

import dataclasses
import math

import pytest

from ccmpc.avoidance.config import ControllerConfig
from ccmpc.errors import ConfigError, ScenarioError
from ccmpc.scenarios import parse_scenario, resolve_scenario
from ccmpc.scenarios.sections import (
    CommunicationConfig,
    FormationSpec,
    NoiseConfig,
    ObstacleSpec,
    PlantConfig,
    RandomTransitions,
    Scenario,
    SensingConfig,
    SimulationConfig,
    UAVSpec,
    WindConfig,
)
from ccmpc.sweep.grid import apply_params
from ccmpc.validation import Interval, check_number
from ccmpc.vehicles import AttitudeMultirotor, DoubleIntegrator

pytestmark = pytest.mark.unit

UAV = {"offset": [0.0, 0.0, 0.0], "target_offset": [0.0, 0.0, 0.0]}
OBSTACLE = {"center": [1.0, 0.0, 0.0], "velocity": [0.0, 0.0, 0.0], "axes": [0.4, 0.4, 0.4]}
BOX = {"count": 2, "box_min": [0.0, 0.0, 0.0], "box_max": [1.0, 1.0, 0.0], "spacing": 1.0}

#: (TOML table, dataclass, a table with one bad value, the message relative to the table)
BAD = [
    ("formation", FormationSpec, {"speed": -1}, "speed: must be >= 0, got -1"),
    ("formation", FormationSpec, {"ramp_time": 0.0}, "ramp_time: must be > 0, got 0"),
    ("formation", FormationSpec, {"endless": 1}, "endless: expected true or false, got 1"),
    ("formation", FormationSpec, {"start": [0, 0]},
     "start: expected a list of 3 numbers, got [0, 0]"),
    ("uav", UAVSpec, {**UAV, "radius": -0.1}, "radius: must be > 0, got -0.1"),
    ("uav", UAVSpec, {**UAV, "offset": [0.0, math.inf, 0.0]}, "offset[1]: must be finite, got inf"),
    ("obstacle", ObstacleSpec, {**OBSTACLE, "axes": [0.4, -0.4, 0.4]},
     "axes[1]: must be > 0, got -0.4"),
    ("obstacle", ObstacleSpec, {**OBSTACLE, "motion": "teleport"},
     "motion: unknown motion 'teleport'; valid: constant-velocity, white-noise, manoeuvring"),
    ("obstacle", ObstacleSpec, {**OBSTACLE, "motion": "manoeuvring", "turn_std": -0.1},
     "turn_std: must be >= 0, got -0.1"),
    ("noise", NoiseConfig, {"position_std": -1.0}, "position_std: must be >= 0, got -1"),
    ("noise", NoiseConfig, {"velocity_std": "x"}, "velocity_std: expected a number, got str 'x'"),
    ("simulation", SimulationConfig, {"plant_substeps": 0}, "plant_substeps: must be >= 1, got 0"),
    ("plant", PlantConfig, {"model": "x"}, "model: expected one of model, rotorpy, got 'x'"),
    ("plant", PlantConfig, {"parameter_perturbation": 1.0},
     "parameter_perturbation: must lie in [0, 1), got 1"),
    ("plant", PlantConfig, {"substeps": 1.5}, "substeps: expected an integer, got float 1.5"),
    ("wind", WindConfig, {"std": [-0.1, 0.0, 0.0]}, "std[0]: must be >= 0, got -0.1"),
    ("wind", WindConfig, {"time_constant": 0}, "time_constant: must be > 0, got 0"),
    ("sensing", SensingConfig, {"latency_steps": -1}, "latency_steps: must be >= 0, got -1"),
    ("sensing", SensingConfig, {"dropout_probability": 1.0},
     "dropout_probability: must lie in [0, 1), got 1"),
    ("sensing", SensingConfig, {"estimate": "magic"},
     "estimate: expected one of kalman, raw, got 'magic'"),
    ("communication", CommunicationConfig, {"delay": -1.0}, "delay: must be >= 0, got -1"),
    ("communication", CommunicationConfig, {"loss": 1.0}, "loss: must lie in [0, 1), got 1"),
    ("random_transitions", RandomTransitions, {**BOX, "count": 0}, "count: must be >= 1, got 0"),
    ("random_transitions", RandomTransitions, {**BOX, "count": 5},
     "count: 5 UAVs but only 4 grid points in the box"),
    ("random_transitions", RandomTransitions, {**BOX, "box_max": [1.0, -1.0, 0.0]},
     "box_max[1]: must be >= box_min[1] = 0"),
    ("random_transitions", RandomTransitions, {**BOX, "radius": 0.5},
     "spacing: must exceed two radii (1 m)"),
    ("vehicle", AttitudeMultirotor, {"max_tilt": 0.0}, "max_tilt: must be > 0, got 0"),
    ("vehicle", AttitudeMultirotor, {"drag_x": -0.1}, "drag_x: must be >= 0, got -0.1"),
    ("vehicle", DoubleIntegrator, {"max_acceleration": -1},
     "max_acceleration: must be > 0, got -1"),
    ("controller", ControllerConfig, {"delta": 0.7}, "delta: must lie in (0, 0.5), got 0.7"),
    ("controller", ControllerConfig, {"kmax": 0}, "kmax: must be >= 1, got 0"),
]  # fmt: skip


def _document(table: str, cls: type, entry: dict) -> dict:
    """A minimal scenario document holding ``entry`` as its table ``table``."""
    data: dict = {"name": "x", "duration": 1.0, "uav": [UAV]}
    if table in ("uav", "obstacle"):
        data[table] = [entry]
    elif table == "random_transitions":
        del data["uav"]
        data[table] = entry
    elif table == "vehicle":
        data[table] = {"model": cls.name, **entry}
    else:
        data[table] = entry
    return data


def _ids(case) -> str:
    return f"{case[0]}-{case[3].split(':')[0]}"


@pytest.mark.parametrize(("table", "cls", "entry", "message"), BAD, ids=[_ids(c) for c in BAD])
def test_a_section_built_in_python_refuses_a_bad_value_naming_its_key(table, cls, entry, message):
    with pytest.raises(ConfigError) as info:
        cls(**entry)
    assert str(info.value) == message
    assert info.value.field == message.split(":")[0]


@pytest.mark.parametrize(("table", "cls", "entry", "message"), BAD, ids=[_ids(c) for c in BAD])
def test_the_reader_names_the_file_and_the_table_of_the_same_message(table, cls, entry, message):
    prefix = f"{table}[0]" if table in ("uav", "obstacle") else table
    with pytest.raises(ScenarioError) as info:
        parse_scenario(_document(table, cls, entry), source="s.toml")
    assert str(info.value) == f"s.toml: {prefix}.{message}"


def test_good_sections_convert_their_values_to_the_declared_types():
    uav = UAVSpec(offset=[1, 2, 3], target_offset=(0, 0, 1), radius=1)
    assert uav.offset == (1.0, 2.0, 3.0) and isinstance(uav.offset, tuple)
    assert type(uav.target_offset[2]) is float and type(uav.radius) is float
    assert SensingConfig(latency_steps=2).latency_steps == 2
    assert WindConfig(std=[0, 0.5, 0]).std == (0.0, 0.5, 0.0)
    assert AttitudeMultirotor(drag_x=0).drag_x == 0.0  # may be 0


def test_an_obstacle_refuses_a_parameter_of_another_motion():
    with pytest.raises(ConfigError, match=r"acceleration_std: only for motion = 'white-noise'"):
        ObstacleSpec(**OBSTACLE, acceleration_std=0.3)
    assert (
        ObstacleSpec(**OBSTACLE, motion="white-noise", acceleration_std=0.3).acceleration_std == 0.3
    )


def _scenario(**changes) -> Scenario:
    base = {"name": "x", "duration": 1.0, "formation": FormationSpec(),
            "uavs": (UAVSpec((0.0, 0.0, 0.0), (0.0, 0.0, 0.0)),)}  # fmt: skip
    return Scenario(**{**base, **changes})


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"duration": -1.0}, "duration: must be > 0, got -1"),
        ({"duration": math.nan}, "duration: must be finite, got nan"),
        ({"name": ""}, "name: expected a non-empty string, got ''"),
        ({"seed": -1}, "seed: must be >= 0, got -1"),
        ({"uavs": ()}, "uav: at least one [[uav]] table is required"),
        ({"noise": "loud"}, "noise: expected a NoiseConfig, got str"),
        ({"obstacles": ("rock",)}, "obstacle[0]: expected a ObstacleSpec"),
        (
            {"vehicle": DoubleIntegrator(), "plant": PlantConfig(model="rotorpy")},
            "plant.model: 'rotorpy' flies the attitude-multirotor vehicle only",
        ),
        (
            {"vehicle": DoubleIntegrator(), "plant": PlantConfig(parameter_perturbation=0.1)},
            "plant.parameter_perturbation: the double-integrator model has no parameter to perturb",
        ),
    ],
)
def test_a_scenario_built_in_python_is_checked_like_a_file(changes, message):
    with pytest.raises(ConfigError) as info:
        _scenario(**changes)
    assert str(info.value) == message


def test_a_scenario_read_from_a_file_names_the_file_for_a_scenario_level_error():
    data = {"name": "x", "duration": -1.0, "uav": [UAV]}
    with pytest.raises(ScenarioError, match=r"^s\.toml: duration: must be > 0, got -1$"):
        parse_scenario(data, source="s.toml")
    data = {"name": "x", "duration": 1.0, "uav": [UAV], "vehicle": {"model": "double-integrator"},
            "plant": {"model": "rotorpy"}}  # fmt: skip
    with pytest.raises(ScenarioError, match=r"^s\.toml: plant\.model: 'rotorpy' flies"):
        parse_scenario(data, source="s.toml")


def test_replace_runs_the_checks_again():
    scenario = _scenario()
    with pytest.raises(ConfigError, match="uav: at least one"):
        scenario.replace(uavs=())
    with pytest.raises(ConfigError, match=r"^speed: must be >= 0"):
        dataclasses.replace(scenario.formation, speed=-0.5)


@pytest.mark.parametrize(
    ("params", "message"),
    [
        ({"wind.std": -1.0}, "--set wind.std[0]: must be >= 0, got -1"),
        ({"wind.time_constant": 0.0}, "--set wind.time_constant: must be > 0, got 0"),
        ({"formation.ramp_time": 0.0}, "--set formation.ramp_time: must be > 0, got 0"),
        ({"formation.speed": -0.1}, "--set formation.speed: must be >= 0, got -0.1"),
        ({"formation.offset_scale": 0.0}, "--set formation.offset_scale: must be > 0, got 0"),
        (
            {"sensing.dropout_probability": 1.0},
            "--set sensing.dropout_probability: must lie in [0, 1), got 1",
        ),
        ({"sensing.latency_steps": -1.0}, "--set sensing.latency_steps: must be >= 0, got -1"),
        ({"sensing.estimate": "magic"},
         "--set sensing.estimate: expected one of kalman, raw, got 'magic'"),
        ({"communication.loss": 1.0}, "--set communication.loss: must lie in [0, 1), got 1"),
        ({"noise.position_std": -1.0}, "--set noise.position_std: must be >= 0, got -1"),
        ({"controller.delta": 0.7}, "--set controller.delta: must lie in (0, 0.5), got 0.7"),
        ({"controller.kmax": 2.5}, "--set controller.kmax: expected an integer, got 2.5"),
        ({"controller.kmax": 0.0}, "--set controller.kmax: must be >= 1, got 0"),
        (
            {"obstacles.acceleration_std_scale": -1.0},
            "--set obstacles.acceleration_std_scale: must be >= 0, got -1",
        ),
    ],
)  # fmt: skip
def test_set_of_a_bad_value_names_the_key(params, message):
    scenario = resolve_scenario("paper-dynamic-obstacles")
    with pytest.raises(ScenarioError) as info:
        apply_params(scenario, params)
    assert str(info.value) == message


def test_set_replaces_the_field_of_its_section_and_nothing_else():
    scenario = resolve_scenario("paper-dynamic-obstacles")
    changed = apply_params(scenario, {"controller.kmax": 7.0, "sensing.latency_steps": 2.0,
                                      "wind.std": 0.2, "wind.time_constant": 4.0})  # fmt: skip
    assert changed.controller.kmax == 7 and type(changed.controller.kmax) is int
    assert changed.sensing == dataclasses.replace(scenario.sensing, latency_steps=2)
    assert changed.wind == WindConfig(std=(0.2, 0.2, 0.2), time_constant=4.0)
    assert changed.replace(controller=scenario.controller, sensing=scenario.sensing,
                           wind=scenario.wind) == scenario  # fmt: skip


def _required(cls: type) -> dict:
    return dict(UAV) if cls is UAVSpec else (
        dict(OBSTACLE) if cls is ObstacleSpec else dict(BOX) if cls is RandomTransitions else {}
    )  # fmt: skip


def _outside(interval: Interval) -> float:
    """A number just outside ``interval``, below it if it has a lower end."""
    if interval.low is not None:
        return interval.low if interval.low_open else interval.low - 1.0
    return interval.high if interval.high_open else interval.high + 1.0


SECTIONS = (FormationSpec, UAVSpec, ObstacleSpec, NoiseConfig, SimulationConfig, PlantConfig,
            WindConfig, SensingConfig, CommunicationConfig, RandomTransitions)  # fmt: skip
LIMITED = [
    (cls, f)
    for cls in SECTIONS
    for f in dataclasses.fields(cls)
    if f.metadata.get("interval") is not None
]


@pytest.mark.parametrize(("cls", "f"), LIMITED, ids=[f"{c.__name__}.{f.name}" for c, f in LIMITED])
def test_every_documented_range_is_enforced_by_its_dataclass(cls, f):
    value = _outside(f.metadata["interval"])
    if f.type == "int":
        value = int(value)
    if f.type.startswith("tuple"):
        value = (value, value, value)
    with pytest.raises(ConfigError) as info:
        cls(**{**_required(cls), f.name: value})
    assert info.value.field in (f.name, f"{f.name}[0]")


def test_interval_refusals_and_numbers_against_literals():
    assert Interval(0.0).refusal(-1.0) == "must be >= 0, got -1"
    assert Interval(0.0, low_open=True).refusal(0.0) == "must be > 0, got 0"
    assert Interval(0.0, 1.0, high_open=True).refusal(1.0) == "must lie in [0, 1), got 1"
    assert Interval(0.0, 1.0, high_open=True).refusal(0.5) is None
    assert check_number("k", 3) == 3.0 and type(check_number("k", 3)) is float
    for bad, reason in ((True, "expected a number, got bool True"), ("1", "expected a number"),
                        (math.nan, "must be finite, got nan")):  # fmt: skip
        with pytest.raises(ConfigError, match=reason):
            check_number("k", bad)


# --- the horizon's grid against the vehicle model ----------------------------------------


def test_the_fastest_time_constant_is_the_models_quickest_first_order_response():
    assert AttitudeMultirotor().fastest_time_constant == pytest.approx(0.1)  # tau_s
    # with a slow sensor, the quicker root of s^2 + s / tau_att + k_D,x / tau_att
    slow = AttitudeMultirotor(sensor_time_constant=0.5)
    tau, k = slow.attitude_time_constant, slow.drag_x
    root = (1 / tau + math.sqrt(1 / tau**2 - 4 * k / tau)) / 2
    assert slow.fastest_time_constant == pytest.approx(1 / root)
    assert DoubleIntegrator().fastest_time_constant is None


@pytest.mark.parametrize(
    ("controller", "vehicle", "message"),
    [
        ({"steps": 9}, AttitudeMultirotor(),
         "controller.steps: 9 stages over the 1 s horizon are 0.111111 s each, longer than "
         "the attitude-multirotor model's fastest time constant (0.1 s), which the Euler "
         "prediction of one stage cannot follow: at least 10 steps"),
        ({"steps": 20, "horizon": 3.0}, AttitudeMultirotor(),
         "controller.steps: 20 stages over the 3 s horizon are 0.15 s each, longer than "
         "the attitude-multirotor model's fastest time constant (0.1 s), which the Euler "
         "prediction of one stage cannot follow: at least 30 steps"),
        ({"steps": 10, "kmax": 31}, AttitudeMultirotor(),
         "controller.kmax: 31 GMRES iterations for 30 unknowns (10 stages x 3 inputs): at "
         "most 30"),
        ({"steps": 2, "kmax": 7}, DoubleIntegrator(),
         "controller.kmax: 7 GMRES iterations for 6 unknowns (2 stages x 3 inputs): at most 6"),
    ],
)  # fmt: skip
def test_a_grid_the_ocp_cannot_use_is_refused_naming_the_key(controller, vehicle, message):
    with pytest.raises(ConfigError) as info:
        _scenario(controller=ControllerConfig(**controller), vehicle=vehicle)
    assert str(info.value) == message


@pytest.mark.parametrize(
    ("controller", "vehicle"),
    [
        ({"steps": 10}, AttitudeMultirotor()),  # a stage of exactly tau_s
        ({"steps": 10, "kmax": 40, "yaw_mode": "bounded"}, AttitudeMultirotor()),  # 4 inputs
        ({"steps": 10, "kmax": 31, "shooting": "multiple"}, AttitudeMultirotor()),
        ({"steps": 1, "kmax": 3}, DoubleIntegrator()),  # no time constant
        ({"steps": 2, "method": "orca"}, AttitudeMultirotor()),  # no OCP
    ],
)  # fmt: skip
def test_a_grid_the_ocp_can_use_is_accepted(controller, vehicle):
    scenario = _scenario(controller=ControllerConfig(**controller), vehicle=vehicle)
    assert scenario.controller.steps == controller["steps"]


def test_check_and_run_refuse_a_too_coarse_grid_in_one_line(tmp_path):
    import subprocess
    import sys

    bad = tmp_path / "coarse.toml"
    bad.write_text('name = "coarse"\nduration = 1.0\n[controller]\nsteps = 5\n'
                   "[[uav]]\noffset = [0.0, 0.0, 0.0]\n")  # fmt: skip
    reason = "controller.steps: 5 stages over the 1 s horizon are 0.2 s each"
    for args, prefix in (
        (["check", str(bad)], f"ccmpc: error: {bad}: {reason}"),
        (["run", str(bad), "--out", str(tmp_path / "o")], f"ccmpc: error: {bad}: {reason}"),
        (["run", "swap-2", "--set", "controller.steps=5", "--out", str(tmp_path / "o")],
         f"ccmpc: error: --set {reason}"),
    ):  # fmt: skip
        proc = subprocess.run([sys.executable, "-m", "ccmpc.cli", *args], capture_output=True,
                              text=True, check=False)  # fmt: skip
        assert proc.returncode == 2, proc.stderr
        assert proc.stderr.startswith(prefix) and len(proc.stderr.splitlines()) == 1
    assert not (tmp_path / "o").exists()
