"""No compilation after construction: the first update costs what any update costs.

Every numba kernel the solver (both shootings, bounds by dummy input, condensed or
not) and the formation controller call is compiled, or loaded from the code cache,
when they are built. The cold-cache tests run in a subprocess with fresh code
folders (``CCMPC_CACHE_DIR`` for the generated modules, ``NUMBA_CACHE_DIR`` for
numba's machine code, of ccmpc's own kernels too), so that neither the disk nor
the memory of this process holds any compiled kernel; together they take about
three minutes on two cores (marked ``slow``). The others reuse the suite's cache
and check that no call after construction adds a specialisation to any entry
point, and what the ``ccmpc.compile`` log records say.
"""

from __future__ import annotations

import json
import logging
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from ccmpc.examples import mobilerobot
from ccmpc.ocp import CGMRES, OCP
from ccmpc.ocp.eager import compile_for_call, is_compiled_for, kernel_array
from ccmpc.ocp.progress import LOGGER_NAME, estimate_seconds, kernel_build

#: the first update after initialize, with every kernel built at construction (s)
FIRST_UPDATE_LIMIT = 0.050

_LQ = """
import sympy as sp
from ccmpc.ocp import OCP

def lq_problem():
    x = sp.symbols("x0 x1")
    u = sp.symbols("u0")
    X, U = sp.Matrix(x), sp.Matrix([u])
    f = sp.Matrix([[0.0, 1.0], [-1.0, -0.5]]) * X + sp.Matrix([0.0, 1.0]) * U
    L = ((X.T * sp.diag(1.0, 0.5) * X)[0] + 0.1 * u**2) / 2
    phi = (X.T * sp.diag(2.0, 1.0) * X)[0] / 2
    return OCP(x, [u], [], f, L, phi, name="lq_first_update")
"""

_LQ_SCRIPT = (
    _LQ
    + """
import json, time
import numpy as np
from ccmpc.ocp import CGMRES

start = time.perf_counter()
solver = CGMRES(lq_problem(), horizon=1.0, steps=20, sampling_time=0.01, zeta=100.0, kmax=5)
built = time.perf_counter()
x = np.array([1.0, 0.0])
solver.initialize(0.0, x)
entry = [f for f in dir(solver._core.module) if f.startswith("run_")]
before = {f: len(getattr(solver._core.module, f).signatures) for f in entry}
t0 = time.perf_counter()
solver.update(0.01, x)
t1 = time.perf_counter()
solver.update(0.02, x)
t2 = time.perf_counter()
after = {f: len(getattr(solver._core.module, f).signatures) for f in entry}
print(json.dumps({"build": built - start, "first": t1 - t0, "second": t2 - t1,
                  "before": before, "after": after, "generated": solver.compiled.generated}))
"""
)

_FORMATION_SCRIPT = """
import json, time
import numpy as np
import ccmpc
from ccmpc.avoidance.diagnostics import chance_margins
from ccmpc.avoidance.parameter_packing import write_parameters

scenario = ccmpc.builtin_scenario("paper-dynamic-obstacles")
start = time.perf_counter()
controller = ccmpc.controller_for(scenario, 0)
built = time.perf_counter()
estimate = ccmpc.filter_for(scenario, 0).estimate()
trackers = [ccmpc.tracker_for(scenario, k) for k in range(len(scenario.obstacles))]
others = [ccmpc.filter_for(scenario, j) for j in range(1, len(scenario.uavs))]
bodies = [t.prediction(0.5) for t in trackers] + [f.prediction(0.1) for f in others]
reference = ccmpc.reference_for(scenario, 0)
solver = controller.solver
module = solver._core.module
kernels = {f: getattr(module, f) for f in dir(module) if f.startswith("run_")}
kernels["chance_margins"] = chance_margins
kernels["write_parameters"] = write_parameters
before = {f: len(k.signatures) for f, k in kernels.items()}
t0 = time.perf_counter()
controller.command(0.0, estimate, reference(0.0), bodies)
t1 = time.perf_counter()
controller.command(0.05, estimate, reference(0.05), bodies)
t2 = time.perf_counter()
# the solver alone: initialize, then the first update
p = controller.layout.pack(0.1, reference(0.1).position, reference(0.1).velocity,
                           estimate.position_covariance_poly, bodies, controller.kappa)
solver.initialize(0.1, estimate.x, p)
t3 = time.perf_counter()
solver.update(0.15, estimate.x, p)
t4 = time.perf_counter()
after = {f: len(k.signatures) for f, k in kernels.items()}
print(json.dumps({"build": built - start, "first": t1 - t0, "second": t2 - t1,
                  "solver_first": t4 - t3, "before": before, "after": after,
                  "generated": controller.compiled.generated}))
"""


def _cold_run(script: str, tmp_path) -> dict:
    """Run ``script`` in a fresh interpreter with empty code folders; its JSON line."""
    env = dict(os.environ)
    env["CCMPC_CACHE_DIR"] = str(tmp_path / "ccmpc")
    env["NUMBA_CACHE_DIR"] = str(tmp_path / "numba")
    done = subprocess.run(
        [sys.executable, "-c", textwrap.dedent(script)],
        env=env,
        capture_output=True,
        text=True,
        timeout=1800,
        check=False,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    return json.loads(done.stdout.strip().splitlines()[-1])


@pytest.mark.integration
@pytest.mark.slow
def test_cold_cache_first_lq_update_compiles_nothing(tmp_path):
    result = _cold_run(_LQ_SCRIPT, tmp_path)
    assert result["generated"]  # cold indeed: this process wrote the module
    assert result["before"] == result["after"]  # no specialisation added by update
    assert all(n == 1 for n in result["before"].values()), result["before"]
    assert result["first"] < FIRST_UPDATE_LIMIT, result


@pytest.mark.integration
@pytest.mark.slow
def test_cold_cache_first_formation_command_compiles_nothing(tmp_path):
    result = _cold_run(_FORMATION_SCRIPT, tmp_path)
    assert result["generated"]
    assert result["before"] == result["after"]
    assert all(n == 1 for n in result["before"].values()), result["before"]
    # the first command initializes the solver, refines it and takes the first step
    assert result["first"] < FIRST_UPDATE_LIMIT, result
    assert result["solver_first"] < FIRST_UPDATE_LIMIT, result


# ------------------------------------------------------- warm: every route
def _fb_problem() -> OCP:
    """The mobile robot with Fischer-Burmeister input bounds (and obstacle constraints),
    as its closed-loop test flies it: the suite compiles its solver core once."""
    params = mobilerobot.MobileRobotParameters(
        speed_bounds=(-0.5, 0.5), turn_rate_bounds=(-0.75, 0.75)
    )
    return mobilerobot.problem(params, bound_method="fb")


def _signatures(solver: CGMRES) -> dict[str, int]:
    # the core's module, and the single-shooting one (multiple shooting's zero horizon)
    modules = {solver._core.module, solver.compiled.module}
    return {
        f"{m.__name__}.{f}": len(getattr(m, f).signatures)
        for m in modules
        for f in dir(m)
        if f.startswith("run_")
    }


def _assert_no_call_compiles(solver: CGMRES, x: np.ndarray) -> None:
    built = _signatures(solver)
    solver.initialize(0.0, x)
    solver.update(0.01, x)
    solver.update(0.02, x.tolist())  # a list: converted to the compiled type
    solver.refine(0.02, x, iterations=2, kmax=solver.kmax + 3)
    solver.predicted_states(0.02, x)
    solver.optimality_residual(0.02, x)
    solver.update(0.03, x.reshape(1, -1)[0])  # a view
    read_only = x.copy()
    read_only.flags.writeable = False
    solver.update(0.04, read_only)  # copied to a writeable array
    assert _signatures(solver) == built
    assert all(n == 1 for n in built.values()), built


@pytest.mark.unit
@pytest.mark.parametrize(
    ("shooting", "condense"), [("single", False), ("single", True), ("multiple", False)]
)
def test_no_call_after_construction_adds_a_specialisation(cartpole_compiled, shooting, condense):
    # the cart-pole's force is bounded by a dummy input; the suite compiles it anyway
    solver = CGMRES(
        cartpole_compiled, horizon=2.0, steps=20, sampling_time=0.01, zeta=100.0, kmax=5,
        shooting=shooting, condense_bounds=condense,
    )  # fmt: skip
    _assert_no_call_compiles(solver, np.zeros(cartpole_compiled.n_x))


@pytest.mark.integration
def test_no_call_after_construction_adds_a_specialisation_fb_bounds():
    solver = CGMRES(_fb_problem(), horizon=1.0, steps=10, sampling_time=0.01, zeta=100.0, kmax=4)
    assert solver.ocp.bound_method == "fb" and solver.ocp.n_bounds == 0  # no dummy inputs
    _assert_no_call_compiles(solver, np.array([0.0, 0.0, 0.0]))


@pytest.mark.unit
def test_kernel_array_keeps_a_matching_array_and_copies_others():
    a = np.zeros(3)
    assert kernel_array(a) is a
    read_only = np.zeros(3)
    read_only.flags.writeable = False
    strided = np.zeros(6)[::2]
    for value in (read_only, strided, [0, 0, 0], np.zeros(3, dtype=np.float32)):
        b = kernel_array(value)
        assert b is not value
        assert b.dtype == np.float64 and b.flags.c_contiguous and b.flags.writeable


@pytest.mark.unit
def test_compile_for_call_compiles_once_without_running():
    from numba import njit

    @njit
    def fill(out, value):
        out[:] = value

    out = np.zeros(2)
    assert not is_compiled_for(fill, (out, 1.0))
    assert compile_for_call(fill, (out, 1.0))
    assert is_compiled_for(fill, (out, 1.0))
    assert not compile_for_call(fill, (out, 2.0))  # same types: nothing to do
    assert np.all(out == 0.0)  # not run
    assert not is_compiled_for(fill, (out, 1))  # an int is another specialisation


# ------------------------------------------------ the ccmpc.compile records
class _Records(logging.Handler):
    def __init__(self):
        super().__init__(level=logging.INFO)
        self.records: list[logging.LogRecord] = []

    def emit(self, record):
        self.records.append(record)


@pytest.fixture
def compile_records():
    logger = logging.getLogger(LOGGER_NAME)
    handler = _Records()
    level = logger.level
    logger.setLevel(logging.INFO)
    logger.addHandler(handler)
    try:
        yield handler.records
    finally:
        logger.removeHandler(handler)
        logger.setLevel(level)


@pytest.mark.unit
def test_the_library_installs_no_handler():
    assert logging.getLogger(LOGGER_NAME).handlers == []


@pytest.mark.unit
def test_a_build_logs_start_and_end_once_nested_builds_log_nothing(compile_records):
    with kernel_build("demo", 4000, ("generate", "single")) as build:
        with kernel_build("inner", 10, ("generate",)) as inner:
            assert inner is build
            inner.generating()
        build.compiling(cold=True)  # already started: no second record
    start, end = compile_records
    assert start.ccmpc_phase == "start" and end.ccmpc_phase == "end"
    assert start.levelno == end.levelno == logging.INFO
    expected = estimate_seconds(4000, ("generate", "single"), cold=True)
    assert start.ccmpc_estimate_s == pytest.approx(expected)
    assert "generating and compiling the kernels of OCP 'demo'" in start.getMessage()
    assert "(cold cache, about " in start.getMessage()
    assert end.ccmpc_elapsed_s >= 0.0
    assert end.getMessage().startswith("built in ")


@pytest.mark.unit
def test_a_warm_build_says_it_loads_and_a_failed_one_that_it_stopped(compile_records):
    with pytest.raises(RuntimeError), kernel_build("demo", 100, ("single",)) as build:
        build.compiling(cold=False)
        raise RuntimeError("boom")
    start, end = compile_records
    assert start.getMessage() == "loading the compiled kernels of OCP 'demo' from the cache"
    assert start.ccmpc_estimate_s == pytest.approx(estimate_seconds(100, ("single",), cold=False))
    assert end.getMessage().startswith("stopped after ")


@pytest.mark.unit
def test_a_build_with_nothing_to_do_logs_nothing(compile_records):
    with kernel_build("demo", 100, ("single",)):
        pass
    assert compile_records == []


@pytest.mark.unit
def test_a_solver_logs_its_build_unless_its_kernels_are_in_memory(
    cartpole_compiled, compile_records
):
    module = cartpole_compiled.module
    entry_points = ("run_zero_horizon", "run_step", "run_residual", "run_predict")
    in_memory = all(getattr(module, f).overloads for f in entry_points)
    settings = {"horizon": 1.0, "steps": 10, "sampling_time": 0.01, "zeta": 100.0, "kmax": 5}
    CGMRES(cartpole_compiled, **settings)
    phases = [r.ccmpc_phase for r in compile_records]
    assert phases == ([] if in_memory else ["start", "end"])
    compile_records.clear()
    CGMRES(cartpole_compiled, **settings)  # compiled in this process now
    assert compile_records == []
