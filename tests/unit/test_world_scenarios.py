"""Scenario keys of the uncertain world: defaults, good values, one-line errors
naming the key (exit 2 through the command line)."""

from __future__ import annotations

import numpy as np
import pytest

from ccmpc.errors import ScenarioError
from ccmpc.plants import ModelPlant
from ccmpc.scenarios import parse_scenario, resolve_scenario
from ccmpc.scenarios.sections import PlantConfig, SensingConfig, WindConfig
from ccmpc.sim import assembly

pytestmark = pytest.mark.unit


def doc(**tables):
    data = {
        "name": "t",
        "duration": 2.0,
        "uav": [{"offset": [0.0, 0.0, 0.0]}],
        "obstacle": [{"center": [1.0, 0.0, 0.0], "axes": [0.3, 0.3, 0.3]}],
    }
    for key, value in tables.items():
        if key == "obstacle":
            data["obstacle"][0].update(value)
        else:
            data[key] = value
    return data


def test_defaults_switch_everything_off():
    s = parse_scenario(doc())
    assert s.plant == PlantConfig() and s.plant.model == "model"
    assert s.wind == WindConfig() and not s.wind.active
    assert s.sensing == SensingConfig()
    assert s.obstacles[0].motion == "constant-velocity"
    assert resolve_scenario("paper-dynamic-obstacles").plant.model == "model"


def test_good_values_are_kept():
    s = parse_scenario(
        doc(
            obstacle={"motion": "manoeuvring", "manoeuvre_rate": 0.5, "turn_std": 0.4},
            plant={"model": "rotorpy", "parameter_perturbation": 0.1, "substeps": 2},
            wind={"mean": [1.0, -1.0, 0.0], "std": 0.5, "time_constant": 3},
            sensing={"latency_steps": 2, "dropout_probability": 0.2},
        )
    )
    o = s.obstacles[0]
    assert (o.motion, o.manoeuvre_rate, o.turn_std, o.speed_std) == ("manoeuvring", 0.5, 0.4, 0.0)
    assert s.plant == PlantConfig("rotorpy", 0.1, 2)
    assert s.wind == WindConfig((1.0, -1.0, 0.0), (0.5, 0.5, 0.5), 3.0) and s.wind.active
    assert s.sensing == SensingConfig(2, 0.2)
    w = parse_scenario(doc(obstacle={"motion": "white-noise", "acceleration_std": 0.2}))
    assert w.obstacles[0].acceleration_std == 0.2


@pytest.mark.parametrize(
    ("tables", "key"),
    [
        ({"obstacle": {"motion": "teleport"}}, "obstacle[0].motion"),
        ({"obstacle": {"acceleration_std": 0.1}}, "obstacle[0].acceleration_std"),
        ({"obstacle": {"motion": "white-noise", "turn_std": 0.1}}, "obstacle[0].turn_std"),
        (
            {"obstacle": {"motion": "white-noise", "acceleration_std": -1}},
            "obstacle[0].acceleration_std",
        ),
        (
            {"obstacle": {"motion": "manoeuvring", "manoeuvre_rate": "x"}},
            "obstacle[0].manoeuvre_rate",
        ),
        ({"obstacle": {"jitter": 1}}, "obstacle[0].jitter"),
        ({"plant": {"model": "gazebo"}}, "plant.model"),
        ({"plant": {"parameter_perturbation": 1.5}}, "plant.parameter_perturbation"),
        ({"plant": {"substeps": 0}}, "plant.substeps"),
        ({"plant": {"drag": 1}}, "plant.drag"),
        ({"plant": {"model": "rotorpy"}, "vehicle": {"model": "double-integrator"}}, "plant.model"),
        (
            {"plant": {"parameter_perturbation": 0.1}, "vehicle": {"model": "double-integrator"}},
            "plant.parameter_perturbation",
        ),
        ({"wind": {"std": -0.1}}, "wind.std[0]"),
        ({"wind": {"mean": [1.0, 2.0]}}, "wind.mean"),
        ({"wind": {"time_constant": 0}}, "wind.time_constant"),
        ({"wind": {"gusts": 1}}, "wind.gusts"),
        ({"sensing": {"latency_steps": 1.5}}, "sensing.latency_steps"),
        ({"sensing": {"latency_steps": -1}}, "sensing.latency_steps"),
        ({"sensing": {"dropout_probability": 1.0}}, "sensing.dropout_probability"),
    ],
)
def test_bad_values_give_one_line_errors_naming_the_key(tables, key):
    with pytest.raises(ScenarioError) as info:
        parse_scenario(doc(**tables), source="s.toml")
    message = str(info.value)
    assert message.startswith(f"s.toml: {key}") and "\n" not in message


def test_bad_key_exits_2_through_the_command_line(tmp_path, capsys):
    from ccmpc import cli

    path = tmp_path / "bad.toml"
    path.write_text(
        'name = "t"\nduration = 1.0\n[[uav]]\noffset = [0.0, 0.0, 0.0]\n'
        "[sensing]\ndropout_probability = 2.0\n"
    )
    assert cli.main(["run", str(path)]) == cli.EXIT_BAD_INPUT == 2
    err = capsys.readouterr().err.strip()
    assert "sensing.dropout_probability" in err and len(err.splitlines()) == 1


def test_assembly_plant_perturbation_and_shared_wind():
    s = parse_scenario(doc(plant={"parameter_perturbation": 0.2}, wind={"std": 0.5}))
    x0 = np.zeros(s.vehicle.n_x)
    rng = np.random.default_rng(0)
    a = assembly._plant(s, x0, None, None, np.random.default_rng(5))
    b = assembly._plant(s, x0, None, None, np.random.default_rng(5))
    assert isinstance(a, ModelPlant) and a.model == b.model != s.vehicle  # seeded, perturbed
    plain = assembly._plant(parse_scenario(doc()), x0, None, None, rng)
    assert plain.model == s.vehicle
    t = np.arange(0.0, 1.0, 0.01)
    history = assembly._wind_history(s, t, np.random.default_rng(2))
    assert history.shape == (t.size, 3) and np.std(history) > 0
    assert assembly._wind_history(parse_scenario(doc()), t, rng) is None


# --- the built-in swarms ---------------------------------------------------------------


def _start_distances(points: np.ndarray) -> np.ndarray:
    """The distinct pairwise distances of (n, 3) points (m)."""
    d = np.linalg.norm(points[:, None] - points[None], axis=-1)
    return d[np.triu_indices(len(points), 1)]


def test_swarm_100_is_a_10_by_10_grid_1_m_apart_crossing_six_moving_obstacles():
    scenario = resolve_scenario("swarm-100")
    offsets = np.array([u.offset for u in scenario.uavs])
    assert offsets.shape == (100, 3)
    assert sorted(set(offsets[:, 0])) == sorted(set(offsets[:, 1])) == [i - 4.5 for i in range(10)]
    assert len({tuple(o) for o in offsets}) == 100 and _start_distances(offsets).min() == 1.0
    assert len(scenario.obstacles) == 6
    assert all(np.linalg.norm(o.velocity) > 0 for o in scenario.obstacles)
    starts = offsets + np.array(scenario.formation.start)
    for o in scenario.obstacles:  # every obstacle starts clear of every UAV
        assert np.linalg.norm(starts - np.array(o.center), axis=1).min() - max(o.axes) > 4.5
    slots = scenario.controller.neighbourhood
    assert slots.neighbour_slots < 99 and slots.obstacle_slots < 6  # slotted neighbourhoods
    assert scenario.controller.steps == 25 and scenario.controller.horizon == 1.0


def test_random_transitions_100_draws_100_starts_and_goals_1_m_apart_in_its_box():
    scenario = resolve_scenario("random-transitions-100")
    box = scenario.random_transitions
    first, again, other = scenario.for_seed(1), scenario.for_seed(1), scenario.for_seed(2)
    assert first == again and first.uavs != other.uavs
    for points in ([u.offset for u in first.uavs], [u.target_offset for u in first.uavs]):
        p = np.array(points)
        assert p.shape == (100, 3) and _start_distances(p).min() >= 1.0
        assert (p >= np.array(box.box_min)).all() and (p <= np.array(box.box_max)).all()
    assert scenario.obstacles == () and scenario.controller.steps == 25
