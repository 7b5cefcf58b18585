"""The compiled simulation step against the Python loop: identical runs where it
applies, the Python loop where a component has no compiled form."""

from __future__ import annotations

import dataclasses
from collections import Counter

import numpy as np
import pytest

from ccmpc.components import ControlInfo
from ccmpc.estimation._lapack import AVAILABLE
from ccmpc.scenarios import builtin_names, resolve_scenario
from ccmpc.scenarios.sections import SensingConfig
from ccmpc.sim import fast_loop
from ccmpc.sim.components import RunStatus
from ccmpc.sim.run import run_metrics
from ccmpc.sim.simulate import simulate

pytestmark = [
    pytest.mark.integration,
    pytest.mark.skipif(not AVAILABLE, reason="NumPy without its bundled OpenBLAS"),
]


def _same(a: dict, b: dict) -> list[str]:
    """Names of the arrays that differ in shape, dtype or any bit (NaN equal)."""
    return [
        k
        for k in a
        if a[k].dtype != b[k].dtype
        or a[k].shape != b[k].shape
        or not np.array_equal(a[k], b[k], equal_nan=True)
    ]


def _spy_refusals(monkeypatch) -> list[str | None]:
    """The fast-path refusals of the runs that follow (None: the compiled step ran)."""
    refusals = []
    real = fast_loop.fast_path_refusal

    def spy(loop, log):
        refusals.append(real(loop, log))
        return refusals[-1]

    monkeypatch.setattr(fast_loop, "fast_path_refusal", spy)
    return refusals


def _both_loops(scenario, duration: float, **options):
    return [
        simulate(
            scenario, seed=4, duration=duration, record_timing=False, compiled_step=compiled,
            **options,
        )
        for compiled in (False, True)
    ]  # fmt: skip


#: built-ins the default suite runs on both loops: each vehicle model, with and without
#: slots; the others run with ``-m slow`` (every built-in is checked there)
REPRESENTATIVE = ("paper-dynamic-obstacles", "double-integrator-dynamic-obstacles", "swarm-20")


@pytest.mark.parametrize(
    "name",
    [
        name if name in REPRESENTATIVE else pytest.param(name, marks=pytest.mark.slow)
        for name in builtin_names()
    ],
)
def test_every_builtin_scenario_runs_identically_on_both_loops(name, monkeypatch):
    """Every built-in scenario (both vehicle models among them, the slotted
    neighbourhoods of the swarms) for a few steps: the compiled step runs and gives
    the Python loop's run bit for bit."""
    scenario = resolve_scenario(name)
    refusals = _spy_refusals(monkeypatch)
    runs = _both_loops(scenario, 0.3)
    assert refusals == [None]  # the compiled run was compiled (the other never asks)
    assert runs[0].t.size >= 3
    assert _same(runs[0].arrays(), runs[1].arrays()) == []
    assert run_metrics(runs[0]) == run_metrics(runs[1])


@pytest.mark.parametrize("name", ["paper-dynamic-obstacles", "double-integrator-dynamic-obstacles"])
def test_the_raw_estimate_runs_the_python_loop(name, monkeypatch):
    """The raw readings as estimate have no compiled form: the refusal names them and
    the default run is the Python loop's."""
    scenario = resolve_scenario(name)
    raw = scenario.replace(sensing=dataclasses.replace(scenario.sensing, estimate="raw"))
    refusals = _spy_refusals(monkeypatch)
    runs = _both_loops(raw, 0.2)
    assert refusals == ["estimator RawReadingEstimate has no compiled form"]
    assert _same(runs[0].arrays(), runs[1].arrays()) == []


@pytest.mark.parametrize("method", ["ccmpc", "deterministic"])
def test_compiled_and_python_loops_give_identical_runs(method):
    scenario = resolve_scenario("paper-dynamic-obstacles")
    runs = [
        simulate(
            scenario,
            method=method,
            seed=3,
            duration=0.6,
            record_timing=False,
            compiled_step=compiled,
        )
        for compiled in (False, True)
    ]
    assert _same(runs[0].arrays(), runs[1].arrays()) == []
    assert run_metrics(runs[0]) == run_metrics(runs[1])


def test_a_component_without_compiled_form_runs_the_python_loop(monkeypatch):
    scenario = resolve_scenario("paper-dynamic-obstacles")
    delayed = scenario.replace(sensing=dataclasses.replace(SensingConfig(), latency_steps=2))
    refusals = _spy_refusals(monkeypatch)
    monkeypatch.setattr(fast_loop, "run_fast_loop", lambda *a, **k: pytest.fail("compiled"))
    run = simulate(delayed, seed=2, duration=0.2, record_timing=False)
    assert refusals == ["sensor LatentSensor has no compiled form"]
    reference = simulate(delayed, seed=2, duration=0.2, record_timing=False, compiled_step=False)
    assert _same(run.arrays(), reference.arrays()) == []


class _Failing:
    """A controller that commands nothing, then NaN from its ``bad``-th call."""

    fallbacks = recoveries = 0

    def __init__(self, bad: int) -> None:
        self.calls, self.bad = 0, bad
        self.events, self.status_counts = [], Counter()

    def command(self, t, estimate, reference, predictions):
        self.calls += 1
        u = np.full(4, np.nan) if self.calls >= self.bad else np.zeros(4)
        return u, ControlInfo()


def test_a_non_finite_command_stops_both_loops_at_the_same_step(monkeypatch):
    import ccmpc.sim.simulate as simulate_module

    real = simulate_module.assemble

    def assemble(*args, **kwargs):
        loop = real(*args, **kwargs)
        for v in loop.vehicles:
            v.controller = _Failing(bad=5)
        return loop

    monkeypatch.setattr(simulate_module, "assemble", assemble)
    scenario = resolve_scenario("paper-dynamic-obstacles")
    runs = [
        simulate(scenario, seed=1, duration=0.2, record_timing=False, compiled_step=compiled)
        for compiled in (False, True)
    ]
    assert [r.status for r in runs] == [RunStatus.NUMERICAL_FAILURE] * 2
    assert runs[1].t.size == 5
    assert _same(runs[0].arrays(), runs[1].arrays()) == []


def test_one_uav_without_obstacles_runs_compiled_and_identical(tmp_path):
    """No other body at all (empty body arrays): the same run on both loops."""
    path = tmp_path / "solo.toml"
    path.write_text('name = "solo"\nduration = 5.0\n[[uav]]\noffset = [0.0, 0.0, 0.0]\n')
    scenario = resolve_scenario(str(path))
    runs = [
        simulate(scenario, seed=1, duration=0.2, record_timing=False, compiled_step=compiled)
        for compiled in (False, True)
    ]
    assert _same(runs[0].arrays(), runs[1].arrays()) == []


def test_commands_on_two_threads_give_the_run_of_one_thread():
    """swarm-20 (slotted OCPs, neighbour search) for 0.3 s on 1 and on 2 threads:
    identical arrays; the second run did split its UAVs across two threads."""
    from ccmpc.sim import command_pool

    scenario = resolve_scenario("swarm-20")
    one = simulate(scenario, seed=3, duration=0.3, record_timing=False, threads=1)
    threads_seen = set()
    real_map = command_pool.CommandPool.map

    def spy(self, command):
        import threading

        def seen(i):
            threads_seen.add(threading.get_ident())
            return command(i)

        return real_map(self, seen)

    command_pool.CommandPool.map = spy
    try:
        two = simulate(scenario, seed=3, duration=0.3, record_timing=False, threads=2)
    finally:
        command_pool.CommandPool.map = real_map
    assert len(threads_seen) == 2
    assert _same(one.arrays(), two.arrays()) == []
    with pytest.raises(Exception, match="threads must be an integer >= 1"):
        simulate(scenario, seed=3, duration=0.1, threads=0)


def test_per_obstacle_tracking_runs_identically_on_both_loops(monkeypatch):
    """Per-obstacle measurement noise and missed detections (the paper scenario's
    obstacles, so the compiled problem is the paper's): the compiled step runs them
    and gives the Python loop's run bit for bit; a missed step leaves the tracker
    predicting, so the poorly seen obstacle ends with the larger covariance."""
    scenario = resolve_scenario("paper-dynamic-obstacles")
    first, second = scenario.obstacles
    seen = scenario.replace(
        obstacles=(
            dataclasses.replace(first, measurement_std=0.02),
            dataclasses.replace(second, measurement_std=0.3, detection_probability=0.5),
        )
    )
    refusals = _spy_refusals(monkeypatch)
    runs = _both_loops(seen, 0.3)
    assert refusals == [None]
    assert _same(runs[0].arrays(), runs[1].arrays()) == []
    assert run_metrics(runs[0]) == run_metrics(runs[1])
    plain = simulate(scenario, seed=4, duration=0.3, record_timing=False)
    assert "u" in _same(runs[0].arrays(), plain.arrays())  # the obstacles are seen otherwise
