"""The compiled slot packing against the list route (select -> Slots -> pack_slots)."""

from __future__ import annotations

import numpy as np
import pytest

from ccmpc.avoidance.config import NeighbourhoodSettings
from ccmpc.avoidance.formation_ocp import formation_parameters
from ccmpc.avoidance.neighbourhood import Neighbourhood
from ccmpc.avoidance.parameter_packing import stacked_bodies
from ccmpc.avoidance.slot_packing import SlotPacker
from ccmpc.errors import ProblemDefinitionError
from ccmpc.estimation.predictor import BodyPrediction
from ccmpc.world.obstacles import Ellipsoid

pytestmark = pytest.mark.unit


def _scene(rng, n_obstacles, n_uavs):
    obstacles = [
        Ellipsoid(rng.uniform(-3, 3, 3), np.zeros(3), rng.uniform(0.2, 0.6, 3),
                  rng.uniform(-1, 1, 3))
        for _ in range(n_obstacles)
    ]  # fmt: skip
    radii = list(rng.uniform(0.08, 0.2, n_uavs))
    return obstacles, radii


def _bodies(rng, n):
    return [
        BodyPrediction(rng.uniform(-3, 3, 3), rng.normal(0, 0.5, 3), rng.normal(0, 1e-3, (4, 6)))
        for _ in range(n)
    ]


@pytest.mark.parametrize(
    ("n_obstacles", "n_uavs", "obstacle_slots", "neighbour_slots"),
    [(5, 19, 2, 5), (3, 4, 2, 2), (0, 8, 2, 3), (4, 0, 2, 5)],
)
def test_compiled_packing_writes_the_list_routes_vector(
    n_obstacles, n_uavs, obstacle_slots, neighbour_slots
):
    """Over 200 random steps (bodies in and out of the sensing radius, so slots
    empty, fill and switch), ``assign`` + ``SlotPacker.pack`` give the assignment
    and the vector, bit for bit, that ``select`` + ``pack_slots`` give."""
    rng = np.random.default_rng(n_obstacles * 100 + n_uavs)
    obstacles, radii = _scene(rng, n_obstacles, n_uavs)
    settings = NeighbourhoodSettings(
        obstacle_slots=obstacle_slots, neighbour_slots=neighbour_slots, sensing_radius=2.0
    )
    reference = Neighbourhood(settings, 0.1, obstacles, radii, 1.0)
    compiled = Neighbourhood(settings, 0.1, obstacles, radii, 1.0)
    layout = formation_parameters(*reference.slot_counts, slotted=True)
    packer = SlotPacker(layout, compiled.shapes)
    empty_seen = filled_seen = 0
    for step in range(200):
        bodies = _bodies(rng, n_obstacles + n_uavs)
        position, velocity = rng.uniform(-1, 1, 3), rng.normal(0, 0.5, 3)
        own = rng.normal(0, 1e-3, (4, 6))
        p_ref, v_ref, kappa = rng.normal(size=3), rng.normal(size=3), rng.uniform(0, 3)
        slots = reference.select(position, velocity, bodies)
        expected = layout.pack_slots(0.01 * step, p_ref, v_ref, own, slots, kappa)
        stacked = stacked_bodies(bodies)
        assignment = compiled.assign(position, velocity, stacked.positions, stacked.velocities)
        got = packer.pack(0.01 * step, p_ref, v_ref, own, stacked, assignment, kappa)
        assert np.array_equal(assignment, reference.assignment)
        assert np.array_equal(got, expected)
        empty_seen += int(np.sum(assignment < 0))
        filled_seen += int(np.sum(assignment >= 0))
    assert empty_seen > 0 and filled_seen > 0  # both kinds of slot were written


def test_packing_writes_into_a_given_vector_and_checks_the_slot_count():
    rng = np.random.default_rng(5)
    obstacles, radii = _scene(rng, 3, 4)
    nb = Neighbourhood(NeighbourhoodSettings(), 0.1, obstacles, radii, 1.0)
    layout = formation_parameters(*nb.slot_counts, slotted=True)
    packer = SlotPacker(layout, nb.shapes)
    stacked = stacked_bodies(_bodies(rng, 7))
    positions, velocities = stacked.positions, stacked.velocities
    assignment = nb.assign(np.zeros(3), np.zeros(3), positions, velocities)
    out = np.full(layout.size, np.nan)
    result = packer.pack(0.0, np.zeros(3), np.zeros(3), np.zeros((4, 6)), stacked, assignment,
                         1.0, out=out)  # fmt: skip
    assert result is out and np.all(np.isfinite(out))
    with pytest.raises(ProblemDefinitionError, match="slots assigned"):
        packer.pack(0.0, np.zeros(3), np.zeros(3), np.zeros((4, 6)), stacked, assignment[:-1])
    with pytest.raises(ProblemDefinitionError, match="bodies given"):
        nb.assign(np.zeros(3), np.zeros(3), positions[:-1], velocities[:-1])
    with pytest.raises(ProblemDefinitionError, match="slotted layout"):
        SlotPacker(formation_parameters(2, 2), nb.shapes)
