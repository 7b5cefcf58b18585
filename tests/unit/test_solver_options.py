"""The solver built from one settings object: SolverOptions and its mapping from the config."""

from __future__ import annotations

import dataclasses
import inspect
import math

import pytest

from ccmpc.avoidance.config import ControllerConfig, SolverSettings
from ccmpc.avoidance.solver_session import solver_options
from ccmpc.errors import ProblemDefinitionError
from ccmpc.ocp import CGMRES
from ccmpc.ocp.options import SolverOptions

pytestmark = pytest.mark.unit


def test_every_option_is_a_solver_keyword_with_its_default():
    """The fields of SolverOptions are CGMRES's keywords, each with CGMRES's default (or
    none where CGMRES has none), so that an options object means what the keywords mean
    and none is out of its reach."""
    parameters = inspect.signature(CGMRES.__init__).parameters
    keywords = set(parameters) - {"self", "ocp"}
    assert {f.name for f in dataclasses.fields(SolverOptions)} == keywords
    for f in dataclasses.fields(SolverOptions):
        assert f.name in parameters, f.name
        default = parameters[f.name].default
        if default is inspect.Parameter.empty:
            assert f.default is dataclasses.MISSING, f.name
        else:
            assert f.default == default, f.name


def test_config_maps_every_shared_setting_by_name():
    """Every SolverSettings field that is a solver keyword reaches the options with the
    config's value (not the default), the monitor's 0 becoming inf."""
    shared = {f.name for f in dataclasses.fields(SolverSettings)} & {
        f.name for f in dataclasses.fields(SolverOptions)
    }
    assert {"horizon", "steps", "kmax", "regularization", "unconverged_steps"} <= shared
    config = ControllerConfig(horizon=1.5, steps=30, kmax=7, zeta=50.0, regularization=3.0,
                              fd_epsilon=2e-8, unconverged_steps=4, min_dummy=2e-3)  # fmt: skip
    options = solver_options(config)
    for name in shared:
        assert getattr(options, name) == getattr(config, name), name
    off = solver_options(ControllerConfig(unconverged_residual=0.0))
    assert off.unconverged_residual == math.inf
    # what no setting names keeps the solver's default
    assert options.max_abs_solution == SolverOptions(1.0, 1, 0.01, 1.0, 1).max_abs_solution


def test_build_makes_the_solver_the_keywords_make(integrator_ocp):
    ocp = integrator_ocp
    options = SolverOptions(horizon=0.5, steps=10, sampling_time=0.01, zeta=50.0, kmax=3,
                            regularization=2.0, warm_start=False)  # fmt: skip
    solver = options.build(ocp)
    assert isinstance(solver, CGMRES)
    assert (solver.horizon, solver.steps, solver.kmax, solver.zeta) == (0.5, 10, 3, 50.0)
    assert options.keywords()["regularization"] == 2.0 and not options.keywords()["warm_start"]
    with pytest.raises(ProblemDefinitionError, match="kmax"):
        dataclasses.replace(options, kmax=0).build(ocp)
