"""Slot selection (avoidance/neighbourhood.py): distances against independent
references, nearest-first filling, the sensing radius, the hysteresis, stable slot
indices; the settings' validation; the random-transitions scenario table."""

from __future__ import annotations

import re

import numpy as np
import pytest

from ccmpc.avoidance.config import ControllerConfig, NeighbourhoodSettings
from ccmpc.avoidance.formation_ocp import INACTIVE_SLOT
from ccmpc.avoidance.neighbourhood import Neighbourhood, closest_approach
from ccmpc.errors import ConfigError, ScenarioError
from ccmpc.estimation.predictor import BodyPrediction
from ccmpc.scenarios import parse_scenario, resolve_scenario
from ccmpc.world.obstacles import Ellipsoid

pytestmark = pytest.mark.unit

COV = np.zeros((4, 6))


def _body(position, velocity=(0.0, 0.0, 0.0), size=0.1) -> BodyPrediction:
    return BodyPrediction(np.array(position, float), np.array(velocity, float), COV, size)


def test_closest_approach_matches_dense_sampling():
    rng = np.random.default_rng(3)
    d0, v = rng.normal(size=(50, 3)) * 2, rng.normal(size=(50, 3))
    tau = np.linspace(0.0, 1.5, 30001)
    brute = np.linalg.norm(d0[:, None, :] + v[:, None, :] * tau[None, :, None], axis=2).min(axis=1)
    assert np.allclose(closest_approach(d0, v, 1.5), brute, atol=1e-6)
    assert np.allclose(closest_approach(d0, np.zeros_like(v), 1.5), np.linalg.norm(d0, axis=1))


def test_obstacle_distance_is_a_lower_bound_exact_for_spheres():
    """The selection's surface distance never exceeds the exact distance to the
    enlarged ellipsoid (world/shapes.py), and equals it for a sphere."""
    tilted = Ellipsoid([0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.2, 0.8, 0.4], [0.7, 0.0, 0.7])
    sphere = Ellipsoid([0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.5, 0.5, 0.5])
    nb = Neighbourhood(NeighbourhoodSettings(), 0.1, [tilted, sphere], [], 1.0)
    rng = np.random.default_rng(0)
    for _ in range(30):
        p = rng.normal(size=3) * 2.0
        p *= (1.5 + rng.uniform()) / np.linalg.norm(p)  # outside both
        now, _ = nb.distances(p, np.zeros(3), [_body([0, 0, 0]), _body([0, 0, 0])], kind=0)
        exact = [tilted.distance(p, 0.0) - 0.1, sphere.distance(p, 0.0) - 0.1]
        assert now[0] <= exact[0] + 1e-9
        assert now[1] == pytest.approx(exact[1], abs=1e-9)


def _uavs(nb: Neighbourhood, positions) -> list[BodyPrediction]:
    return [_body(p) for p in positions]


def test_nearest_uavs_fill_the_slots_and_far_ones_stay_out():
    s = NeighbourhoodSettings(neighbour_slots=2, sensing_radius=3.0, slot_hysteresis=0.3)
    nb = Neighbourhood(s, 0.1, [], [0.1] * 4, 1.0)
    bodies = _uavs(nb, [[2.0, 0, 0], [1.0, 0, 0], [5.0, 0, 0], [0, 1.5, 0]])
    slots = nb.select(np.zeros(3), np.zeros(3), bodies)
    assert sorted(nb.assignment.tolist()) == [1, 3]  # 1.0 m and 1.5 m, not 2 m or 5 m
    assert all(sl.weight == 1.0 for sl in slots)
    # only the 5 m body is left but it is beyond the sensing radius: the slots empty
    slots = nb.select(np.zeros(3), np.zeros(3), _uavs(nb, [[9, 0, 0]] * 3 + [[5.0, 0, 0]]))
    assert nb.assignment.tolist() == [-1, -1] and all(sl is INACTIVE_SLOT for sl in slots)


def test_a_fast_body_ranks_by_its_closest_approach():
    s = NeighbourhoodSettings(neighbour_slots=1, sensing_radius=3.0, slot_hysteresis=0.0)
    nb = Neighbourhood(s, 0.1, [], [0.1, 0.1], 1.0)
    slow = _body([1.0, 0.0, 0.0])
    fast = _body([0.0, 2.5, 0.0], [0.0, -2.5, 0.0])  # reaches the UAV within the horizon
    nb.select(np.zeros(3), np.zeros(3), [slow, fast])
    assert nb.assignment.tolist() == [1]


def test_hysteresis_keeps_a_boundary_body_and_its_slot_index():
    s = NeighbourhoodSettings(neighbour_slots=2, sensing_radius=2.0, slot_hysteresis=0.3)
    nb = Neighbourhood(s, 0.1, [], [0.1] * 3, 1.0)
    # surface distance = centre distance - 0.2 m
    nb.select(np.zeros(3), np.zeros(3), _uavs(nb, [[1.0, 0, 0], [2.1, 0, 0], [9, 0, 0]]))
    assert nb.assignment.tolist() == [0, 1]
    # body 1 drifts just beyond the sensing radius (2.05 m > 2 m, < 2.3 m): it stays
    nb.select(np.zeros(3), np.zeros(3), _uavs(nb, [[1.0, 0, 0], [2.25, 0, 0], [9, 0, 0]]))
    assert nb.assignment.tolist() == [0, 1]
    # a body first seen there is not taken
    fresh = Neighbourhood(s, 0.1, [], [0.1] * 3, 1.0)
    fresh.select(np.zeros(3), np.zeros(3), _uavs(fresh, [[1.0, 0, 0], [2.25, 0, 0], [9, 0, 0]]))
    assert fresh.assignment.tolist() == [0, -1]
    # body 2 comes slightly nearer than body 1 (by less than the hysteresis): no swap
    nb.select(np.zeros(3), np.zeros(3), _uavs(nb, [[1.0, 0, 0], [1.8, 0, 0], [1.6, 0, 0]]))
    assert nb.assignment.tolist() == [0, 1] and nb.switches == 2
    # nearer by more than the hysteresis: body 2 takes body 1's slot (index 1), body 0 keeps 0
    nb.select(np.zeros(3), np.zeros(3), _uavs(nb, [[1.0, 0, 0], [1.8, 0, 0], [1.2, 0, 0]]))
    assert nb.assignment.tolist() == [0, 2] and nb.switches == 3


def _reference_choice(nb, position, velocity, predictions):
    """The slot choice written with NumPy from :meth:`Neighbourhood._distances` (the
    selection before it was compiled): per kind, the chosen bodies best first."""
    s = nb.settings
    d = position - np.array([b.position for b in predictions])
    dv = velocity - np.array([b.velocity for b in predictions])
    out, first_slot, first_body = [], 0, 0
    for kind, spec in enumerate(nb._kinds):
        n = nb.n_obstacles if kind == 0 else nb.n_neighbours
        current = nb.assignment[first_slot : first_slot + spec.slots]
        held = np.zeros(n, dtype=bool)
        held[current[current >= 0] - first_body] = True
        part = slice(first_body, first_body + n)
        now, ahead = nb._distances(d[part], dv[part], kind)
        reach = np.where(held, s.sensing_radius + s.slot_hysteresis, s.sensing_radius)
        score = np.where(held, ahead - s.slot_hysteresis, ahead)
        eligible = np.flatnonzero(now <= reach)
        out.append(set((eligible[np.argsort(score[eligible], kind="stable")[: spec.slots]]
                        + first_body).tolist()))  # fmt: skip
        first_slot += spec.slots
        first_body += n
    return out


def test_the_compiled_choice_is_the_numpy_choice_over_random_flights():
    """Twenty random bodies (five ellipsoids, fifteen UAVs) drifting for 600 steps
    around a moving UAV: at every step the compiled selection picks the bodies the
    NumPy reference picks, from the same held slots."""
    rng = np.random.default_rng(11)
    obstacles = [
        Ellipsoid(rng.uniform(-3, 3, 3), np.zeros(3), rng.uniform(0.2, 0.6, 3),
                  rng.uniform(-1, 1, 3))
        for _ in range(5)
    ]  # fmt: skip
    s = NeighbourhoodSettings(obstacle_slots=2, neighbour_slots=5, sensing_radius=2.5)
    nb = Neighbourhood(s, 0.1, obstacles, [0.1] * 15, 1.0)
    centres = rng.uniform(-3, 3, (20, 3))
    speeds = rng.normal(0, 0.8, (20, 3))
    speeds -= centres / 3.0  # towards the UAV's start, so that bodies pass through
    position, velocity = np.zeros(3), rng.normal(0, 0.5, 3)
    switched = 0
    for _ in range(600):
        speeds += rng.normal(0, 0.2, (20, 3)) - 0.02 * centres  # kept circling nearby
        centres += 0.05 * speeds
        position = position + 0.05 * velocity
        predictions = [_body(c, v) for c, v in zip(centres, speeds, strict=True)]
        expected = _reference_choice(nb, position, velocity, predictions)
        before = nb.switches
        nb.select(position, velocity, predictions)
        switched += nb.switches > before
        got = nb.assignment
        assert set(got[:2][got[:2] >= 0].tolist()) == expected[0]
        assert set(got[2:][got[2:] >= 0].tolist()) == expected[1]
    assert switched > 10  # the scene did change the slots


def test_obstacle_and_uav_slots_are_filled_separately():
    obstacles = [Ellipsoid([0, 0, 0], [0, 0, 0], [0.4, 0.4, 0.4], [0.0, 0.0, 0.3])] * 3
    s = NeighbourhoodSettings(obstacle_slots=2, neighbour_slots=1, sensing_radius=3.0)
    nb = Neighbourhood(s, 0.1, obstacles, [0.1, 0.1], 1.0)
    assert nb.slot_counts == (2, 1)
    bodies = [_body([2.5, 0, 0]), _body([1.5, 0, 0]), _body([1.0, 0, 0])]
    bodies += [_body([0, 0.5, 0]), _body([0, 2.0, 0])]  # UAVs: nearer than any obstacle
    slots = nb.select(np.zeros(3), np.zeros(3), bodies)
    assert sorted(nb.assignment[:2].tolist()) == [1, 2] and nb.assignment[2] == 3
    # obstacle slots carry the obstacle's shape, the UAV slot its radius
    assert np.allclose(slots[0].axes, 0.4) and slots[2].radius == 0.1
    assert np.allclose(slots[0].rotation, obstacles[0].rotation)
    with pytest.raises(Exception, match="bodies given"):
        nb.select(np.zeros(3), np.zeros(3), bodies[:4])


@pytest.mark.parametrize(
    ("changes", "field"),
    [
        ({"sensing_radius": 0.0}, "sensing_radius"),
        ({"slot_hysteresis": -0.1}, "slot_hysteresis"),
        ({"obstacle_slots": 0}, "obstacle_slots"),
        ({"neighbour_slots": 0}, "neighbour_slots"),
        ({"slot_mode": "never"}, "slot_mode"),
    ],
)
def test_neighbourhood_settings_validate_themselves(changes, field):
    with pytest.raises(ConfigError) as info:
        ControllerConfig(**changes)
    assert info.value.field == field
    cfg = ControllerConfig(neighbour_slots=6)
    assert cfg.neighbourhood.neighbour_slots == 6 and cfg.neighbour_slots == 6


# ------------------------------------------------------------- random transitions
def _transitions(**table):
    base = {"count": 20, "box_min": [-3, -3, 0], "box_max": [3, 3, 2], "spacing": 1.0}
    return {"name": "rt", "duration": 5.0, "random_transitions": {**base, **table}}


def test_random_transitions_are_seeded_by_the_run_seed():
    scenario = resolve_scenario("random-transitions-20")
    a, b = scenario.for_seed(1), scenario.for_seed(2)
    assert len(a.uavs) == 20 and a.uavs == scenario.for_seed(1).uavs and a.uavs != b.uavs
    assert scenario.uavs == a.uavs  # parsed with the scenario's seed (1)
    for s in (a, b):
        for points in ([u.offset for u in s.uavs], [u.target_offset for u in s.uavs]):
            p = np.array(points)
            assert np.all(p >= [-3, -3, 0]) and np.all(p <= [3, 3, 2])
            gaps = np.linalg.norm(p[:, None] - p[None], axis=2) + 10 * np.eye(20)
            assert gaps.min() >= 1.0 - 1e-12  # starts (goals) one grid spacing apart at least
            assert np.allclose(p, np.round(p))  # on the 1 m grid from box_min
    plain = resolve_scenario("swarm-20")
    assert plain.for_seed(5) is plain


@pytest.mark.parametrize(
    ("table", "key"),
    [
        ({"count": 200}, "random_transitions.count"),
        ({"spacing": 0.0}, "random_transitions.spacing"),
        ({"box_max": [3, -4, 2]}, "random_transitions.box_max[1]"),
        ({"colour": 1}, "random_transitions.colour"),
        ({"spacing": 0.15}, "random_transitions.spacing"),
    ],
)
def test_random_transitions_errors_name_the_key(table, key):
    with pytest.raises(ScenarioError, match=re.escape(key)):
        parse_scenario(_transitions(**table))


def test_random_transitions_exclude_uav_tables():
    data = _transitions()
    data["uav"] = [{"offset": [0, 0, 0]}]
    with pytest.raises(ScenarioError, match="uav: not with"):
        parse_scenario(data)


def test_slots_from_the_neighbour_search_are_the_slots_over_every_uav():
    """A team of 30 UAVs (radii 0.05 to 0.2 m) and two obstacles on random drifting
    flights for 300 steps: each UAV's slots filled from the k-d tree's candidates
    (fast_loop.nearby_uavs at the neighbourhoods' candidate radius) are, slot by
    slot, the slots of a twin neighbourhood that ranks every UAV; the search does
    leave most UAVs out."""
    from ccmpc.sim.fast_loop import nearby_uavs

    rng = np.random.default_rng(5)
    n = 30
    radii = rng.uniform(0.05, 0.2, n)
    obstacles = [Ellipsoid([0, 0, 0], [0, 0, 0], [0.3, 0.6, 0.4], [0.2, 0.0, 0.5])] * 2
    s = NeighbourhoodSettings(obstacle_slots=1, neighbour_slots=4, sensing_radius=1.2)

    def team():
        return [
            Neighbourhood(s, radii[i], obstacles, np.delete(radii, i).tolist(), 1.0)
            for i in range(n)
        ]

    searched, full = team(), team()
    radius = max(nb.candidate_radius for nb in searched) + 1e-6
    positions = rng.uniform(-4, 4, (n, 3)) * [1.0, 1.0, 0.2]
    velocities = rng.normal(0, 0.5, (n, 3))
    obstacle_p, obstacle_v = rng.uniform(-2, 2, (2, 3)), rng.normal(0, 0.3, (2, 3))
    candidates = 0
    for _ in range(300):
        velocities += rng.normal(0, 0.2, (n, 3)) - 0.03 * positions
        positions += 0.05 * velocities
        obstacle_p += 0.05 * obstacle_v
        nearby = nearby_uavs(positions, radius)
        for i in range(n):
            others = np.delete(np.arange(n), i)
            p_all = np.vstack([obstacle_p, positions[others]])
            v_all = np.vstack([obstacle_v, velocities[others]])
            searched[i].assign(positions[i], velocities[i], p_all, v_all, nearby[i])
            full[i].assign(positions[i], velocities[i], p_all, v_all)
            assert searched[i].assignment.tolist() == full[i].assignment.tolist()
            candidates += nearby[i].size
    assert sum(nb.switches for nb in full) > 50  # the slots did change
    assert candidates < 0.5 * 300 * n * (n - 1)  # most UAVs were not candidates
