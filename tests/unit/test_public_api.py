"""The public API: what ``import ccmpc`` exports, its docstring examples (run here as
doctests, so they cannot rot) and the onboard factories' checks of their arguments."""

from __future__ import annotations

import doctest
import pydoc

import numpy as np
import pytest

import ccmpc

pytestmark = pytest.mark.unit

PUBLIC = [name for name in ccmpc.__all__ if name != "__version__"]
#: the errors' examples: the base class shows how to catch them all
ERRORS = {name for name in PUBLIC if name.endswith("Error")} - {"CcmpcError"}


def test_help_lists_every_public_name():
    text = pydoc.render_doc(ccmpc, renderer=pydoc.plaintext)
    missing = [name for name in PUBLIC if name not in text]
    assert not missing, f"help(ccmpc) does not list {missing}"


def test_every_exported_name_exists_and_is_documented():
    for name in PUBLIC:
        obj = getattr(ccmpc, name)
        assert (obj.__doc__ or "").strip(), f"ccmpc.{name} has no docstring"


@pytest.mark.parametrize("name", sorted(set(PUBLIC) - ERRORS))
def test_every_public_object_has_an_example_that_runs(name):
    obj = getattr(ccmpc, name)
    tests = [t for t in doctest.DocTestFinder(recurse=False).find(obj, name) if t.examples]
    assert tests, f"ccmpc.{name}'s docstring has no example (>>>)"
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    for test in tests:
        runner.run(test)
    result = runner.summarize(verbose=False)
    assert result.failed == 0, f"{result.failed} of ccmpc.{name}'s examples failed (see above)"


def test_the_package_docstring_example_runs():
    tests = doctest.DocTestFinder(recurse=False).find(ccmpc, "ccmpc")
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS)
    for test in tests:
        runner.run(test)
    assert runner.summarize(verbose=False).failed == 0


@pytest.fixture(scope="module")
def paper():
    return ccmpc.builtin_scenario("paper-dynamic-obstacles")


@pytest.mark.parametrize("uav", [-1, 3, 1.0, "0"])
def test_a_uav_index_outside_the_scenario_is_refused(paper, uav):
    for factory in (ccmpc.filter_for, ccmpc.reference_for):
        with pytest.raises(ccmpc.InvalidArgumentError, match="uav"):
            factory(paper, uav)


@pytest.mark.parametrize("obstacle", [-1, 2])
def test_an_obstacle_index_outside_the_scenario_is_refused(paper, obstacle):
    with pytest.raises(ccmpc.InvalidArgumentError, match="obstacle"):
        ccmpc.tracker_for(paper, obstacle)


def test_an_initial_state_of_the_wrong_size_or_not_finite_is_refused(paper):
    with pytest.raises(ccmpc.InvalidArgumentError, match="x0"):
        ccmpc.filter_for(paper, 0, x0=np.zeros(9))
    x0 = np.zeros(11)
    x0[0] = np.nan
    with pytest.raises(ccmpc.InvalidArgumentError, match="x0"):
        ccmpc.filter_for(paper, 0, x0=x0)
    with pytest.raises(ccmpc.InvalidArgumentError, match="position"):
        ccmpc.tracker_for(paper, 0, position=np.zeros(2))


def test_an_unknown_method_names_the_registered_ones(paper):
    with pytest.raises(ccmpc.ScenarioError, match=r"method: .*ccmpc, deterministic"):
        ccmpc.controller_for(paper, 0, method="no-such-method")


def test_the_filter_starts_at_rest_at_the_uavs_place_in_the_formation(paper):
    start = np.asarray(paper.formation.start)
    for i, uav in enumerate(paper.uavs):
        x = ccmpc.filter_for(paper, i).estimate().x
        position = x[paper.vehicle.state.slice("position")]
        np.testing.assert_allclose(position, start + np.asarray(uav.offset))
        assert np.count_nonzero(x) == np.count_nonzero(position)


def test_the_reference_starts_at_the_uavs_place_and_ends_at_the_goal(paper):
    for i, uav in enumerate(paper.uavs):
        reference = ccmpc.reference_for(paper, i)
        start, end = reference(0.0), reference(paper.duration)
        np.testing.assert_allclose(start.position, np.add(paper.formation.start, uav.offset))
        np.testing.assert_allclose(end.position, np.add(paper.formation.goal, uav.offset))
        np.testing.assert_allclose(end.velocity, 0.0, atol=1e-12)


def test_the_tracker_starts_at_the_reading_with_unknown_velocity(paper):
    reading = np.array([1.0, 2.0, 3.0])
    body = ccmpc.tracker_for(paper, 1, position=reading).prediction(0.4)
    np.testing.assert_array_equal(body.position, reading)
    np.testing.assert_array_equal(body.velocity, np.zeros(3))
    assert body.size == 0.4
