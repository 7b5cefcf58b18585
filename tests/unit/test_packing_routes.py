"""Every prediction input packs the same parameter vector, bit for bit.

The controller's routes (a list of BodyPredictions or a StackedPredictions; the
full layout or the slotted one through a slot assignment or Slot objects) all
end in one compiled kernel; these tests hold them to the vector of the generic
named-block route (:meth:`NamedLayout.pack`), an independent reference.
"""

from __future__ import annotations

import numpy as np
import pytest

from ccmpc.avoidance.config import NeighbourhoodSettings
from ccmpc.avoidance.formation_ocp import formation_parameters
from ccmpc.avoidance.neighbourhood import Neighbourhood
from ccmpc.avoidance.parameter_packing import stacked_bodies
from ccmpc.avoidance.slot_packing import SlotPacker
from ccmpc.errors import ProblemDefinitionError
from ccmpc.estimation.predictor import BodyPrediction, StackedPredictions
from ccmpc.world.obstacles import Ellipsoid

pytestmark = pytest.mark.unit


def _bodies(rng, n):
    return [
        BodyPrediction(rng.uniform(-3, 3, 3), rng.normal(0, 0.5, 3), rng.normal(0, 1e-3, (4, 6)),
                       float(rng.uniform(0.1, 0.5)))
        for _ in range(n)
    ]  # fmt: skip


def _strided(bodies):
    """The bodies as a StackedPredictions of views into wider arrays (not contiguous)."""
    n = len(bodies)
    wide = np.zeros((n, 8))
    wide[:, :3] = np.reshape([b.position for b in bodies], (n, 3))
    wide[:, 3:6] = np.reshape([b.velocity for b in bodies], (n, 3))
    return StackedPredictions(
        wide[:, :3], wide[:, 3:6], np.reshape([b.covariance_poly for b in bodies], (n, 4, 6)),
        np.array([b.size for b in bodies]),
    )  # fmt: skip


def _named(layout, own_args, bodies, kappa, slots=None):
    t_now, p_ref, v_ref, own = own_args
    values = {"t_now": t_now, "p_ref": p_ref, "v_ref": v_ref, "own_covariance": own,
              "kappa": kappa}  # fmt: skip
    for k, body in enumerate(bodies):
        values[f"body{k}.position"] = body.position
        values[f"body{k}.velocity"] = body.velocity
        values[f"body{k}.covariance"] = body.covariance_poly
    for k, slot in enumerate(slots or ()):
        values[f"body{k}.weight"] = slot.weight
        if k < layout.n_obstacles:
            values[f"body{k}.axes"] = slot.axes
            values[f"body{k}.rotation"] = slot.rotation
        else:
            values[f"body{k}.radius"] = slot.radius
    return layout.layout.pack(values)


@pytest.mark.parametrize(("n_obstacles", "n_uavs"), [(2, 3), (0, 4), (3, 0), (0, 0)])
def test_full_layout_every_input_form_packs_the_named_vector(n_obstacles, n_uavs):
    rng = np.random.default_rng(40 + 10 * n_obstacles + n_uavs)
    layout = formation_parameters(n_obstacles, n_uavs)
    bodies = _bodies(rng, n_obstacles + n_uavs)
    own_args = (0.7, rng.normal(size=3), rng.normal(size=3), rng.normal(size=(4, 6)))
    want = _named(layout, own_args, bodies, 1.3).tobytes()
    as_float32 = [BodyPrediction(b.position.astype(np.float32), b.velocity, b.covariance_poly)
                  for b in bodies]  # fmt: skip
    for form in (bodies, stacked_bodies(bodies), _strided(bodies)):
        assert layout.pack(*own_args, form, 1.3).tobytes() == want
    exact32 = _named(layout, own_args, as_float32, 1.3).tobytes()
    assert layout.pack(*own_args, as_float32, 1.3).tobytes() == exact32


def test_slotted_routes_pack_the_named_vector_of_the_selected_slots():
    """select + pack_slots, a list + assign + SlotPacker, and a StackedPredictions
    (contiguous or strided) + assign + SlotPacker: one vector, the named route's."""
    rng = np.random.default_rng(21)
    obstacles = [Ellipsoid(rng.uniform(-3, 3, 3), np.zeros(3), rng.uniform(0.2, 0.6, 3),
                           rng.uniform(-1, 1, 3)) for _ in range(5)]  # fmt: skip
    radii = list(rng.uniform(0.08, 0.2, 19))
    settings = NeighbourhoodSettings(obstacle_slots=2, neighbour_slots=5, sensing_radius=2.5)
    selecting = Neighbourhood(settings, 0.1, obstacles, radii, 1.0)
    assigning = Neighbourhood(settings, 0.1, obstacles, radii, 1.0)
    layout = formation_parameters(*selecting.slot_counts, slotted=True)
    packer = SlotPacker(layout, assigning.shapes)
    for step in range(40):
        bodies = _bodies(rng, 24)
        position, velocity = rng.uniform(-1, 1, 3), rng.normal(0, 0.5, 3)
        own_args = (0.01 * step, rng.normal(size=3), rng.normal(size=3),
                    rng.normal(0, 1e-3, (4, 6)))  # fmt: skip
        slots = selecting.select(position, velocity, bodies)
        want = _named(layout, own_args, [s.body for s in slots], 0.9, slots).tobytes()
        assert layout.pack_slots(*own_args, slots, 0.9).tobytes() == want
        for form in (bodies, _strided(bodies), stacked_bodies(bodies)):
            stacked = stacked_bodies(form)
            assignment = assigning.assign(position, velocity, stacked.positions,
                                          stacked.velocities)  # fmt: skip
            assert packer.pack(*own_args, stacked, assignment, 0.9).tobytes() == want


def test_stacked_bodies_keeps_kernel_ready_arrays_and_stacks_the_rest():
    rng = np.random.default_rng(2)
    bodies = _bodies(rng, 3)
    stacked = stacked_bodies(bodies)
    assert stacked_bodies(stacked) is stacked
    copied = stacked_bodies(_strided(bodies))
    assert copied.positions.flags.c_contiguous
    assert np.array_equal(copied.positions, stacked.positions)
    assert np.array_equal(stacked.sizes, [b.size for b in bodies])
    assert len(stacked_bodies([])) == 0


def test_a_slotted_layout_is_not_packed_as_a_full_one():
    layout = formation_parameters(1, 1, slotted=True)
    with pytest.raises(ProblemDefinitionError, match="pack_slots"):
        layout.pack(0.0, np.zeros(3), np.zeros(3), np.zeros((4, 6)), [], 1.0)
    with pytest.raises(ProblemDefinitionError, match="slotted layout"):
        formation_parameters(1, 1).pack_slots(0.0, np.zeros(3), np.zeros(3), np.zeros((4, 6)), [])
