"""The C/GMRES solver's settings as one frozen value.

:class:`SolverOptions` holds the keywords of :class:`~ccmpc.ocp.cgmres.CGMRES`
(each field is one keyword, with the same default; the solver's docstring
explains them) so that a caller that keeps its settings in an object builds
the solver from it (:meth:`SolverOptions.build`) instead of copying them one
by one. Validation stays in the solver: ``build`` raises what ``CGMRES(...)``
raises.

Examples:
    >>> import sympy as sp
    >>> import ccmpc
    >>> from ccmpc.ocp.options import SolverOptions
    >>> x, u = sp.symbols("x u")
    >>> ocp = ccmpc.OCP([x], [u], [], [u], (x**2 + u**2) / 2, x**2 / 2, name="integrator")
    >>> options = SolverOptions(horizon=1.0, steps=20, sampling_time=0.01, zeta=100.0, kmax=5)
    >>> options.build(ocp).steps
    20
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

from ccmpc.ocp.cgmres import CGMRES
from ccmpc.ocp.codegen import CompiledOCP
from ccmpc.ocp.problem import OCP

__all__ = ["SolverOptions"]


@dataclass(frozen=True)
class SolverOptions:
    """The keywords of :class:`~ccmpc.ocp.cgmres.CGMRES`, by name (units as there:
    horizon and sampling_time in s, zeta and alpha in 1/s)."""

    horizon: float
    steps: int
    sampling_time: float
    zeta: float
    kmax: int
    alpha: float = 0.0
    shooting: str = "single"
    fd_epsilon: float = 1e-8
    max_residual: float = 1e8
    max_abs_solution: float = 1e8
    condense_bounds: bool = False
    min_dummy: float = 1e-3
    fraction_to_boundary: float = 0.995
    project_multipliers: bool = False
    project_inputs: bool = True
    refuse_wrong_branch: bool = True
    input_step_limit: float = 0.0
    regularization: float = 0.0
    warm_start: bool = True
    measure_residual_after: bool = False
    residual_growth_factor: float = 100.0
    residual_growth_floor: float = 1e-2
    unconverged_residual: float = math.inf
    unconverged_steps: int = 10
    cache_dir: str | None = None

    def keywords(self) -> dict[str, Any]:
        """The options as CGMRES keywords (a new dict)."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}

    def build(self, ocp: OCP | CompiledOCP) -> CGMRES:
        """A new solver of ``ocp`` with these options."""
        return CGMRES(ocp, **self.keywords())
