"""Generic optimal control: symbolic OCPs, generated kernels and the C/GMRES solver.

>>> from ccmpc.ocp import OCP, CGMRES  # doctest: +SKIP
"""

from ccmpc.ocp.cgmres import CGMRES
from ccmpc.ocp.codegen import CompiledOCP, compile_ocp, default_cache_dir
from ccmpc.ocp.problem import OCP, InputBound

__all__ = ["CGMRES", "OCP", "CompiledOCP", "InputBound", "compile_ocp", "default_cache_dir"]
