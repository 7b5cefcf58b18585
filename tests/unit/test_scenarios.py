"""Scenario TOML validation: every bad input names its key; built-ins load."""

from __future__ import annotations

import pytest

from ccmpc.errors import ScenarioError
from ccmpc.scenarios import builtin_names, load_scenario, parse_scenario, resolve_scenario

pytestmark = pytest.mark.unit

GOOD = """
name = "t"
duration = 5.0
[formation]
start = [0.0, 0.0, 0.0]
goal = [1.0, 0.0, 0.0]
speed = 0.3
[[uav]]
offset = [0.0, 0.0, 0.0]
[[obstacle]]
center = [1.0, -5.0, 0.0]
velocity = [0.0, 0.5, 0.0]
axes = [0.4, 0.4, 0.4]
"""


def write(tmp_path, text, name="s.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_builtins_load_with_the_paper_geometry():
    assert {"paper-dynamic-obstacles", "paper-formation-change"} <= set(builtin_names())
    s = resolve_scenario("paper-dynamic-obstacles")
    assert [u.offset for u in s.uavs] == [(0, 0, 0), (1.2, 0.3, 0), (0.3, 1.2, 0)]
    assert s.obstacles[0].axes == (0.4, 0.4, 0.4) and s.obstacles[1].axes == (0.2, 0.8, 0.4)
    assert s.obstacles[1].velocity == (0.1, 0.3, 0.0)
    assert s.controller.delta == 0.003 and s.controller.steps == 100
    assert s.controller.horizon == 1.0 and s.controller.sampling_time == 0.01
    fc = resolve_scenario("paper-formation-change")
    assert len(fc.uavs) == 5 and fc.formation.speed == 0.3 and fc.formation.endless


def test_good_file_loads(tmp_path):
    s = load_scenario(write(tmp_path, GOOD))
    assert s.name == "t" and s.uavs[0].radius == 0.1 and s.uavs[0].target_offset == (0, 0, 0)


@pytest.mark.parametrize(
    ("change", "key"),
    [
        (("duration = 5.0", 'duration = "long"'), "duration: expected a number"),
        (("duration = 5.0", "duration = -1.0"), "duration: must be > 0"),
        (("duration = 5.0", "duration = nan"), "duration: must be finite"),
        (("speed = 0.3", "speed = 0.3\nspeeed = 1"), "formation.speeed: unknown key"),
        (("axes = [0.4, 0.4, 0.4]", "axes = [0.4, -0.4, 0.4]"), "obstacle[0].axes[1]: must be > 0"),
        (("axes = [0.4, 0.4, 0.4]", "axes = [0.4, 0.4]"), "obstacle[0].axes: expected a list of 3"),
        (
            ("offset = [0.0, 0.0, 0.0]", "offset = [0.0, 0.0, 0.0]\nradius = -0.1"),
            "uav[0].radius: must be > 0",
        ),
        (
            ("offset = [0.0, 0.0, 0.0]", "offset = [0.0, inf, 0.0]"),
            "uav[0].offset[1]: must be finite",
        ),
        (('name = "t"', 'name = "t"\ncolour = "red"'), "colour: unknown key"),
        (("speed = 0.3", "speed = 0.3\n[controller]\ndelta = 0.9"), "controller.delta"),
        (("speed = 0.3", "speed = 0.3\n[controller]\nmethod = 'magic'"), "controller.method"),
        (("speed = 0.3", "speed = 0.3\n[controller]\nkmax = 0"), "controller.kmax: must be >= 1"),
        (("speed = 0.3", "speed = 0.3\n[controller]\nzeta = 500.0"), "controller.zeta"),
        (("speed = 0.3", "speed = 0.3\n[noise]\nposition_std = -1.0"), "noise.position_std"),
        (("speed = 0.3", "speed = 0.3\n[noise]\nwind = 1.0"), "noise.wind: unknown key"),
        (("speed = 0.3", "speed = 0.3\n[vehicle]\nmodel = 'blimp'"), "vehicle.model: unknown"),
        (
            ("speed = 0.3", "speed = 0.3\n[vehicle]\nmodel = 'double-integrator'\nmax_tilt = 0.3"),
            "vehicle.max_tilt: not a parameter of double-integrator",
        ),
        (
            (
                "speed = 0.3",
                "speed = 0.3\n[vehicle]\nmodel = 'double-integrator'\nmax_acceleration = 0.0",
            ),
            "vehicle.max_acceleration: must be > 0",
        ),
        (("speed = 0.3", "speed = 0.3\n[vehicle]\nmax_tilt = 'x'"), "vehicle.max_tilt: expected"),
    ],
)
def test_bad_values_name_the_key(tmp_path, change, key):
    old, new = change
    assert old in GOOD
    path = write(tmp_path, GOOD.replace(old, new, 1))
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    message = str(info.value)
    assert str(path) in message and key in message
    assert "\n" not in message


def test_vehicle_table_selects_the_model_and_its_parameters(tmp_path):
    from ccmpc.vehicles import AttitudeMultirotor, DoubleIntegrator

    assert load_scenario(write(tmp_path, GOOD)).vehicle == AttitudeMultirotor()
    text = GOOD + "[vehicle]\nmodel = 'double-integrator'\nmax_acceleration = 2.5\n"
    assert load_scenario(write(tmp_path, text)).vehicle == DoubleIntegrator(max_acceleration=2.5)
    tilted = load_scenario(write(tmp_path, GOOD + "[vehicle]\nmax_tilt = 0.3\n"))
    assert tilted.vehicle == AttitudeMultirotor(max_tilt=0.3)


def test_no_uav_is_an_error(tmp_path):
    text = GOOD.replace("[[uav]]\noffset = [0.0, 0.0, 0.0]\n", "")
    with pytest.raises(ScenarioError, match=r"uav: at least one \[\[uav\]\] table"):
        load_scenario(write(tmp_path, text))


def test_syntax_error_missing_file_unknown_scenario(tmp_path):
    with pytest.raises(ScenarioError, match="TOML syntax error"):
        load_scenario(write(tmp_path, "name = [unclosed"))
    with pytest.raises(ScenarioError, match="no such file"):
        load_scenario(tmp_path / "missing.toml")
    with pytest.raises(ScenarioError, match="unknown scenario 'nosuch'"):
        resolve_scenario("nosuch")


def test_missing_required_keys():
    with pytest.raises(ScenarioError, match="name: missing"):
        parse_scenario({"duration": 1.0, "uav": [{"offset": [0, 0, 0]}]})
    with pytest.raises(ScenarioError, match="duration: missing"):
        parse_scenario({"name": "x", "uav": [{"offset": [0, 0, 0]}]})
    with pytest.raises(ScenarioError, match=r"obstacle\[0\].axes: missing"):
        parse_scenario(
            {
                "name": "x",
                "duration": 1.0,
                "uav": [{"offset": [0, 0, 0]}],
                "obstacle": [{"center": [0, 0, 0]}],
            }
        )


@pytest.mark.parametrize(
    ("changes", "field"),
    [
        ({"delta": 0.7}, "delta"),  # erfinv(1 - 2 delta) < 0: a negative chance margin
        ({"delta": 0.0}, "delta"),
        ({"zeta": 200.0}, "zeta"),  # zeta * Ts = 2
        ({"shooting": "triple"}, "shooting"),
        ({"yaw_mode": "free"}, "yaw_mode"),
        ({"kmax": 0}, "kmax"),
        ({"fraction_to_boundary": 1.0}, "fraction_to_boundary"),
        ({"barrier_weight": float("nan")}, "barrier_weight"),
    ],
)
def test_controller_config_validates_itself_for_library_callers(changes, field):
    from ccmpc.avoidance.config import ControllerConfig
    from ccmpc.errors import ConfigError

    with pytest.raises(ConfigError) as info:
        ControllerConfig(**changes)
    assert info.value.field == field and field in str(info.value)
