"""SymPy -> numba code generation for an :class:`~ccmpc.ocp.problem.OCP`, cached on disk.

What is generated (all derivatives by SymPy, with common-subexpression
elimination, never by hand):

``dynamics(t, x, u, p, out)``
    f(x, u, p, t).
``stage_gradients(t, x, z, lam, p, hx, hz)``
    H_x and H_z of the Hamiltonian H = L + lam^T f + sum mu_j C_j - w sum v_j,
    with z = [u, v, mu] (the bound rows C_j come out as the last rows of H_z).
``stage_parameters(t, p, q)``, ``stage_gradients_pre(t, x, z, lam, p, q, hx, hz)``
    ``stage_gradients`` in two parts: the subexpressions of (t, p) alone into q,
    then the rest (:func:`_split_gradient_sources`; the single-shooting sweeps).
``terminal_gradient(t, x, p, out)``
    phi_x.
``bound_row_derivatives(z, out)``
    dC/du, dC/dv, dH_v/dv, dH_v/dmu of each bound row, used to eliminate the
    dummy inputs and multipliers from the GMRES system (condensing).
``stage_cost``, ``terminal_cost``, ``hamiltonian``
    scalar values, for diagnostics and tests.
``stage_terms(t, x, p, out)``, ``dynamics_with(t, x, u, p, s, out)``,
``stage_gradients_with(t, x, z, lam, p, s, hx, hz)`` (multiple shooting only)
    the function calls of (t, x, p) computed once per stage, and the dynamics
    and stage gradients reading them (:func:`_shared_stage_terms`).

The kernels are pasted into a copy of ``_shooting_template.py`` (the C/GMRES
core) and written to ``<cache dir>/<module>.py``, where the module name holds a
hash of the problem, the template, the GMRES kernels, this generator and the
numba version. numba compiles each function once with ``cache=True`` and stores
the machine code beside the file, so a second process pays neither SymPy nor
numba again: it only hashes the problem and loads the cached module.

The cache directory is ``$CCMPC_CACHE_DIR`` if set, else
``$XDG_CACHE_HOME/ccmpc`` or ``~/.cache/ccmpc``. Files are written to a
temporary name and renamed, so concurrent processes (e.g. Dask workers) never
see a half-written module.

About 470 lines: the kernels' SymPy derivation and the cache are one concern (the cache key must
cover exactly what the derivation reads).
"""

from __future__ import annotations

import hashlib
import importlib.util
import os
import re
import sys
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from types import ModuleType

import numba
import numpy as np
import sympy as sp
from sympy.printing.pycode import PythonCodePrinter

from ccmpc.errors import ProblemDefinitionError
from ccmpc.files import atomic_write_text
from ccmpc.ocp.problem import OCP
from ccmpc.ocp.progress import kernel_build

__all__ = ["CompiledOCP", "compile_ocp", "default_cache_dir", "import_generated_module"]

#: Bump when the generated code changes in a way the hashed inputs do not show.
CODEGEN_VERSION = "2"

_BEGIN = "# ccmpc:kernels-begin"
_END = "# ccmpc:kernels-end"
_DECORATOR = '@njit(cache=True, error_model="numpy")'
#: the kernels only the solver calls (the Hamiltonian and its gradients) may fuse
#: multiply-adds (LLVM's ``contract`` fast-math flag): 9 % less time per residual
#: sweep of the paper's formation OCP, within 2e-14 (relative) of the unfused
#: result, and the same bits whether numba compiles the module or loads it from
#: its cache. The other fast-math flags (reassociation, reciprocals, approximate
#: functions) gave 35 % but different bits from a fresh compile and from the cache,
#: which would break reproducible runs, so they are not used. The dynamics and
#: the costs stay unfused: plants, filters and reports call them too. So does
#: ``stage_terms``: a shared call's argument is computed unfused, as in the
#: dynamics, also inside the gradients, where it could be fused (last bits only).
_SOLVER_DECORATOR = '@njit(cache=True, error_model="numpy", fastmath={"contract"})'
_SOLVER_KERNELS = frozenset(
    {"stage_gradients", "stage_gradients_with", "terminal_gradient", "hamiltonian"}
)


def default_cache_dir() -> Path:
    """Directory for generated modules and numba's cache (see module docs)."""
    env = os.environ.get("CCMPC_CACHE_DIR")
    if env:
        return Path(env).expanduser()
    xdg = os.environ.get("XDG_CACHE_HOME")
    base = Path(xdg).expanduser() if xdg else Path.home() / ".cache"
    return base / "ccmpc"


class _KernelPrinter(PythonCodePrinter):
    """Python/numba printer: small integer powers become products, sqrt is math.sqrt."""

    def _print_Pow(self, expr, rational=False):
        base, exponent = expr.as_base_exp()
        b = f"({self._print(base)})"
        if exponent.is_Integer:
            n = int(exponent)
            if 1 <= n <= 6:
                return "(" + "*".join([b] * n) + ")"
            if -6 <= n <= -1:
                return "(1.0/(" + "*".join([b] * (-n)) + "))"
        if exponent == sp.Rational(1, 2):
            return f"math.sqrt{b}"
        if exponent == sp.Rational(-1, 2):
            return f"(1.0/math.sqrt{b})"
        # x^(3/2) = x sqrt(x): a multiply beside a square root the kernel usually
        # computes anyway (a norm), instead of a call to pow (12 % of a formation
        # OCP's residual sweep, measured)
        if exponent == sp.Rational(3, 2):
            return f"({b}*math.sqrt{b})"
        if exponent == sp.Rational(-3, 2):
            return f"(1.0/({b}*math.sqrt{b}))"
        return f"math.pow({self._print(base)}, {self._print(sp.Float(exponent))})"


@dataclass(frozen=True)
class _Arg:
    """One array argument of a kernel: its name and the SymPy symbols it holds."""

    name: str
    symbols: tuple[sp.Symbol, ...]


def _cse_kernel(
    args: list[_Arg], time: sp.Symbol | None, exprs: list[sp.Expr]
) -> tuple[dict[sp.Symbol, str], list[tuple[sp.Symbol, sp.Expr]], list[sp.Expr]]:
    """The arguments' symbols renamed to their local names (``x_0``, ...), and SymPy's
    common subexpressions of ``exprs``: (local name -> array element, replacements
    in order, the reduced expressions)."""
    local: dict[sp.Symbol, sp.Symbol] = {}
    unpack: dict[sp.Symbol, str] = {}
    for arg in args:
        for k, sym in enumerate(arg.symbols):
            new = sp.Symbol(f"{arg.name}_{k}")
            local[sym] = new
            unpack[new] = f"{arg.name}[{k}]"
    if time is not None:
        local[time] = sp.Symbol("t")
    exprs = [sp.sympify(e).xreplace(local) for e in exprs]
    replacements, reduced = sp.cse(exprs, symbols=sp.numbered_symbols("c_"), order="none")
    return unpack, replacements, reduced


def _printer() -> _KernelPrinter:
    return _KernelPrinter({"fully_qualified_modules": True, "standard": "python3"})


def _body_lines(
    unpack: dict[sp.Symbol, str],
    replacements: list[tuple[sp.Symbol, sp.Expr]],
    outputs: list[tuple[str, list[sp.Expr]]],
    returned: sp.Expr | None = None,
) -> list[str]:
    """Unpacking of the arguments the lines use, the replacements, the outputs (and
    the expression ``returned``, printed by the caller)."""
    printer = _printer()
    used = set().union(
        *(e.free_symbols for _, items in outputs for e in items),
        *([returned.free_symbols] if returned is not None else []),
        *(r.free_symbols for _, r in replacements),
    )
    lines = [f"    {new} = {source}" for new, source in unpack.items() if new in used]
    lines += [f"    {sym} = {printer.doprint(value)}" for sym, value in replacements]
    for out_name, items in outputs:
        lines += [f"    {out_name}[{k}] = {printer.doprint(e)}" for k, e in enumerate(items)]
    return lines


def _kernel_source(
    fname: str,
    signature: str,
    args: list[_Arg],
    time: sp.Symbol | None,
    outputs: list[tuple[str, list[sp.Expr]]] | None = None,
    scalar: sp.Expr | None = None,
) -> str:
    """Source of one numba kernel that fills ``outputs`` (or returns ``scalar``)."""
    exprs: list[sp.Expr] = []
    if outputs is not None:
        for _, items in outputs:
            exprs.extend(items)
    if scalar is not None:
        exprs.append(scalar)
    unpack, replacements, reduced = _cse_kernel(args, time, exprs)
    decorator = _SOLVER_DECORATOR if fname in _SOLVER_KERNELS else _DECORATOR
    shaped: list[tuple[str, list[sp.Expr]]] = []
    cursor = 0
    for out_name, items in outputs or []:
        shaped.append((out_name, reduced[cursor : cursor + len(items)]))
        cursor += len(items)
    lines = [decorator, f"def {fname}({signature}):"]
    lines += _body_lines(
        unpack, replacements, shaped, reduced[cursor] if scalar is not None else None
    )
    if scalar is not None:
        lines.append(f"    return {_printer().doprint(reduced[cursor])}")
    elif cursor == 0:
        lines.append("    pass")
    return "\n".join(lines) + "\n"


def _split_gradient_sources(
    args: list[_Arg], time: sp.Symbol | None, hx: list[sp.Expr], hz: list[sp.Expr], split: bool
) -> tuple[str, str, str, int]:
    """``stage_parameters(t, p, q)`` and ``stage_gradients_pre(t, x, z, lam, p, q, hx,
    hz)``: ``stage_gradients`` cut in two after its common-subexpression elimination.

    The first part holds the subexpressions of the stage time and the parameters
    alone (a covariance cubic, a predicted body position, a rotated shape) and
    writes those the second part reads into ``q``; the second computes the rest.
    A residual sweep's stages all share their times and parameters with the
    other sweeps of the same step (GMRES's products are taken at one time), so
    the single-shooting template computes ``q`` once per stage and time instead
    of once per sweep. The statements are those of ``stage_gradients``, in the
    same order: the same values up to the last bit (LLVM may fuse a multiply-add
    across the cut in ``stage_gradients`` and cannot in the parts; the tests
    compare them).

    Without ``split`` (:attr:`OCP.precompute_parameter_terms` off) q is empty and
    ``stage_gradients_pre`` holds ``stage_gradients``' statements unchanged: the
    sweeps then compute exactly what ``stage_gradients`` computes.

    Returns:
        (sources of stage_gradients, stage_parameters and stage_gradients_pre, from
        one common-subexpression elimination; NQ = len(q)).
    """
    unpack, replacements, reduced = _cse_kernel(args, time, [*hx, *hz])
    outputs = [("hx", reduced[: len(hx)]), ("hz", reduced[len(hx) :])]
    whole = [_SOLVER_DECORATOR, "def stage_gradients(t, x, z, lam, p, hx, hz):"]
    whole += _body_lines(unpack, replacements, outputs)
    if not split:  # q unused: the sweeps run stage_gradients' own statements
        first = [_SOLVER_DECORATOR, "def stage_parameters(t, p, q):", "    pass"]
        second = [_SOLVER_DECORATOR, "def stage_gradients_pre(t, x, z, lam, p, q, hx, hz):"]
        second += whole[2:]
        return (*("\n".join(lines) + "\n" for lines in (whole, first, second)), 0)
    varying_inputs = {s for s in unpack if not str(s).startswith("p_")}
    varying: set[sp.Symbol] = set()
    fixed_part, varying_part = [], []
    for sym, value in replacements:
        if value.free_symbols & (varying_inputs | varying):
            varying.add(sym)
            varying_part.append((sym, value))
        else:
            fixed_part.append((sym, value))
    read = set().union(
        *(e.free_symbols for e in reduced), *(v.free_symbols for _, v in varying_part)
    )
    handed = [sym for sym, _ in fixed_part if sym in read]
    first = [_SOLVER_DECORATOR, "def stage_parameters(t, p, q):"]
    first += _body_lines(unpack, fixed_part, [("q", handed)]) or ["    pass"]
    second = [_SOLVER_DECORATOR, "def stage_gradients_pre(t, x, z, lam, p, q, hx, hz):"]
    loads = {sym: f"q[{k}]" for k, sym in enumerate(handed)}
    second += _body_lines({**unpack, **loads}, varying_part, outputs)
    sources = ("\n".join(lines) + "\n" for lines in (whole, first, second))
    return (*sources, len(handed))


def generate_kernels(ocp: OCP, shared_terms: bool = False) -> str:
    """Python source of all problem kernels (the block pasted into the template).

    With ``shared_terms`` (the multiple-shooting template) also ``stage_terms``,
    ``dynamics_with`` and ``stage_gradients_with`` (:func:`_shared_stage_terms`)
    and the count NT; the single-shooting template does without them (the
    extra SymPy work would lengthen every formation OCP's first build).

    One stage's decision vector is z = [u (NU), mu_c (NC), v (NB), mu_b (NB)]
    and ``stage_gradients`` writes hz in the same order: H_u, the FB rows
    FB(mu_c, -h_c), H_v, and the bound rows C_b (= H_mu_b). The constants
    NX, NU, NC, NUC = NU + NC, NB and NZ = NUC + 2 NB open the block.
    """
    # long, but a list: the derivatives, then one _kernel_source call per generated kernel
    x, u, p = ocp.state, ocp.input, ocp.params
    v, mu = ocp.stage_symbols()
    muc = ocp.constraint_symbols()
    z = (*u, *muc, *v, *mu)
    lam = ocp.costate_symbols()
    H = ocp.hamiltonian()
    hx = [sp.diff(H, s) for s in x]
    hz = [
        *(sp.diff(H, s) for s in u),
        *ocp.fb_rows(),
        *(sp.diff(H, s) for s in v),
        *(sp.diff(H, s) for s in mu),
    ]
    phix = [sp.diff(ocp.terminal_cost, s) for s in x]

    ax, au, az, al, ap = (
        _Arg("x", x),
        _Arg("u", u),
        _Arg("z", z),
        _Arg("lam", lam),
        _Arg("p", p),
    )
    terms, shared = (
        _shared_stage_terms(ocp, [*ocp.dynamics, *hx, *hz]) if shared_terms else ([], {})
    )
    a_s = _Arg("s", tuple(shared[f] for f in terms))
    split = _split_gradient_sources(
        [ax, az, al, ap], ocp.time, hx, hz, ocp.precompute_parameter_terms
    )
    blocks = [
        "\n".join(
            [
                f"NX = {ocp.n_x}  # number of states",
                f"NU = {ocp.n_u}  # number of inputs",
                f"NC = {ocp.n_constraints}  # number of FB constraint rows (multipliers mu_c)",
                f"NUC = {ocp.n_uc}  # size of the [u, mu_c] block",
                f"NB = {ocp.n_bounds}  # number of dummy-input bounds",
                f"NZ = {ocp.n_stage}  # size of one stage's z = [u, mu_c, v, mu_b]",
                f"NQ = {split[3]}  # values stage_parameters hands to stage_gradients_pre",
            ]
        ),
        _kernel_source(
            "dynamics",
            "t, x, u, p, out",
            [ax, au, ap],
            ocp.time,
            outputs=[("out", list(ocp.dynamics))],
        ),
        split[0],
        split[1],
        split[2],
        _kernel_source(
            "terminal_gradient",
            "t, x, p, out",
            [ax, ap],
            ocp.time,
            outputs=[("out", phix)],
        ),
        _kernel_source("stage_cost", "t, x, u, p", [ax, au, ap], ocp.time, scalar=ocp.stage_cost),
        _kernel_source("terminal_cost", "t, x, p", [ax, ap], ocp.time, scalar=ocp.terminal_cost),
        _kernel_source("hamiltonian", "t, x, z, lam, p", [ax, az, al, ap], ocp.time, scalar=H),
        _kernel_source(
            "constraint_values",
            "t, x, u, p, out",
            [ax, au, ap],
            ocp.time,
            outputs=[("out", list(ocp.inequality_constraints()))],
        ),
        _bound_kernel(ocp, z, H),
        _projection_kernel(ocp),
    ]
    if shared_terms:
        blocks[0] += f"\nNT = {len(terms)}  # number of shared stage terms (stage_terms)"
        blocks += [
            _kernel_source(
                "stage_terms",
                "t, x, p, out",
                [ax, ap],
                ocp.time,
                outputs=[("out", terms)],
            ),
            _kernel_source(
                "dynamics_with",
                "t, x, u, p, s, out",
                [ax, au, ap, a_s],
                ocp.time,
                outputs=[("out", [sp.sympify(e).xreplace(shared) for e in ocp.dynamics])],
            ),
            _kernel_source(
                "stage_gradients_with",
                "t, x, z, lam, p, s, hx, hz",
                [ax, az, al, ap, a_s],
                ocp.time,
                outputs=[
                    ("hx", [e.xreplace(shared) for e in hx]),
                    ("hz", [sp.sympify(e).xreplace(shared) for e in hz]),
                ],
            ),
        ]
    return "\n\n".join(blocks)


def _shared_stage_terms(
    ocp: OCP, exprs: list[sp.Expr]
) -> tuple[list[sp.Expr], dict[sp.Expr, sp.Symbol]]:
    """The function calls (sin, cos, exp, ...) in ``exprs`` that depend only on the
    stage's time, state and parameters, and a placeholder symbol for each.

    A residual sweep evaluates the dynamics and the stage gradients at the same
    (t_i, x_i): ``stage_terms`` computes these calls once per stage and
    ``dynamics_with`` / ``stage_gradients_with`` read them (the multiple-shooting
    sweeps use them; 15 % of the hexacopter's update, measured, where three
    sin/cos pairs of the attitude were computed twice). Calls with no free
    symbol are constants and stay where they are; nested calls are replaced
    whole where they are nested (``xreplace`` works from the outside in), and an
    inner call that also appears on its own is shared too.
    """
    allowed = set(ocp.state) | set(ocp.params)
    if ocp.time is not None:
        allowed.add(ocp.time)
    found: set[sp.Expr] = set()
    for e in exprs:
        for call in sp.sympify(e).atoms(sp.Function):
            if call.free_symbols and call.free_symbols <= allowed:
                found.add(call)
    terms = sorted(found, key=sp.default_sort_key)
    return terms, {f: sp.Symbol(f"_stage_term_{k}") for k, f in enumerate(terms)}


def _projection_kernel(ocp: OCP) -> str:
    """Kernel that projects one stage's bounded inputs back inside their bounds.

    The bound row ``(u - lo)(u - hi) + v^2 = 0`` is the circle
    ``(u - c)^2 + v^2 = r^2`` (c the middle of the bound, r half its width). Where
    an input lies outside its bound (``|u - c| > r``, possible while the row's
    residual is not zero), the pair (u - c, v) is scaled radially onto the circle:
    u comes back to the bound's inside and v keeps its sign. ``z`` is a 1-D stage
    vector [u, mu_c, v, mu_b] starting at offset ``o``.

    Bounds imposed by FB rows (``bound_method="fb"``) have no dummy input: an input
    outside such a bound is clipped onto it (the nearest point of the box; its FB
    rows are then non-zero and decay under the continuation like any other
    residual).
    """
    lines = [_DECORATOR, "def project_stage_inputs(z, o):"]
    lines.append('    """Projection of the bounded inputs of the stage at z[o:] back onto their')
    lines.append('    bounds where they lie outside; True if one moved."""')
    lines.append("    moved = False")
    for bound in ocp.fb_input_bounds:
        lines += [
            f"    if z[o + {bound.index}] < {bound.lower!r}:",
            f"        z[o + {bound.index}] = {bound.lower!r}",
            "        moved = True",
            f"    elif z[o + {bound.index}] > {bound.upper!r}:",
            f"        z[o + {bound.index}] = {bound.upper!r}",
            "        moved = True",
        ]
    for j, bound in enumerate(ocp.input_bounds):
        c = 0.5 * (bound.lower + bound.upper)
        r = 0.5 * (bound.upper - bound.lower)
        lines += [
            f"    d = z[o + {bound.index}] - {c!r}",
            f"    if d * d > {r * r!r}:",
            f"        v = z[o + NUC + {j}]",
            f"        f = {r!r} / math.sqrt(d * d + v * v)",
            f"        z[o + {bound.index}] = {c!r} + f * d",
            f"        z[o + NUC + {j}] = f * v",
            "        moved = True",
        ]
    lines.append("    return moved")
    return "\n".join(lines) + "\n"


def _bound_kernel(ocp: OCP, z: tuple[sp.Symbol, ...], H: sp.Expr) -> str:
    """Kernel with the derivatives of the bound rows used to condense v and mu_b.

    For dummy bound j on input k: dC_j/du_k, dC_j/dv_j, d(H_vj)/dv_j,
    d(H_vj)/dmu_j, written into ``out[0..3, j]`` (``out`` is (4, NB)). ``z``
    is one stage's full decision vector [u, mu_c, v, mu_b], so the kernel
    reads v_j at z[NUC + j] and mu_j at z[NUC + NB + j].
    """
    v, mu = ocp.stage_symbols()
    nuc, nb = ocp.n_uc, ocp.n_bounds
    if tuple(z[nuc : nuc + nb]) != v or tuple(z[nuc + nb :]) != mu:  # pragma: no cover
        raise ProblemDefinitionError("internal error: z is not laid out as [u, mu_c, v, mu_b]")
    rows: list[sp.Expr] = []
    for bound, vj, muj in zip(ocp.input_bounds, v, mu, strict=True):
        C = sp.diff(H, muj)
        Hv = sp.diff(H, vj)
        rows.append(
            (sp.diff(C, ocp.input[bound.index]), sp.diff(C, vj), sp.diff(Hv, vj), sp.diff(Hv, muj))
        )
    outputs = [(f"out[{r}]", [row[r] for row in rows]) for r in range(4)]
    if not rows:
        return _DECORATOR + "\ndef bound_row_derivatives(z, out):\n    pass\n"
    return _kernel_source("bound_row_derivatives", "z, out", [_Arg("z", z)], None, outputs=outputs)


def _template_text() -> str:
    return resources.files("ccmpc.ocp").joinpath("_shooting_template.py").read_text()


def _gmres_text() -> str:
    return resources.files("ccmpc.ocp").joinpath("gmres.py").read_text()


def _generator_texts() -> tuple[str, ...]:
    """Sources that shape the generated code besides the template: this generator,
    the problem's derived forms (Hamiltonian, FB rows) and the status table."""
    package = resources.files("ccmpc.ocp")
    return tuple(package.joinpath(name).read_text() for name in _GENERATOR_FILES)


_GENERATOR_FILES = (
    "codegen.py",
    "problem.py",
    "status.py",
    "_arena.py",
    "_layouts.py",
    "_borrowed.py",
)


def module_key(ocp: OCP) -> str:
    """Hash naming the generated module: problem, template, GMRES, generator, and the
    versions of SymPy (which writes the kernels: another version may simplify or
    order them differently), numba, NumPy and Python."""
    digest = hashlib.sha256()
    for part in (
        ocp.cache_key(),
        CODEGEN_VERSION,
        _template_text(),
        _gmres_text(),
        *_generator_texts(),
        sp.__version__,
        numba.__version__,
        np.__version__,
        sys.version,
    ):
        digest.update(part.encode())
        digest.update(b"\0")
    return digest.hexdigest()[:24]


def _module_source(
    ocp: OCP, key: str, template: str | None = None, shared_terms: bool = False
) -> str:
    """The generated module: ``template`` (default: single shooting) with the kernels
    (with ``shared_terms`` also the shared-stage-term kernels)."""
    if template is None:
        template = _template_text()
    begin = template.index(_BEGIN)
    end = template.index(_END) + len(_END)
    header = (
        f"# Generated by ccmpc.ocp.codegen for problem {ocp.name!r} (key {key}).\n"
        "# Do not edit: delete the file to regenerate it.\n"
    )
    kernels = generate_kernels(ocp, shared_terms=shared_terms)
    return header + template[:begin] + kernels + "\n" + template[end:]


def import_generated_module(name: str, path: Path) -> ModuleType:
    """The module ``name`` from the generated file ``path`` (imported once per process)."""
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, path)
    if spec is None or spec.loader is None:  # pragma: no cover - defensive
        raise ProblemDefinitionError(f"cannot import the generated module {path}")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    try:
        spec.loader.exec_module(module)
    except BaseException:
        del sys.modules[name]
        raise
    return module


class CompiledOCP:
    """An OCP with its generated, numba-compiled kernels and C/GMRES core.

    Attributes:
        ocp: the symbolic problem.
        module: the generated module (kernels + core functions). From Python
            call only its kernels (``dynamics``, ``stage_gradients``, ...), the
            ``run_*`` entry points and ``workspace_views``: the core functions
            below the kernels are compiled without a Python wrapper (for compile
            time, docs/explanation/solver.md) and calling one from Python crashes.
        path: where the generated source lives.
        key: the hash naming it.
        generated: True if this process generated the source (False: loaded
            from the cache).
    """

    def __init__(self, ocp: OCP, module: ModuleType, path: Path, key: str, generated: bool):
        self.ocp = ocp
        self.module = module
        self.path = path
        self.key = key
        self.generated = generated
        self.n_x = ocp.n_x
        self.n_u = ocp.n_u
        self.n_p = ocp.n_p
        self.n_stage = ocp.n_stage
        self.n_bounds = ocp.n_bounds
        self.n_constraints = ocp.n_constraints
        self.n_uc = ocp.n_uc
        self.bounded = np.array([b.index for b in ocp.input_bounds], dtype=np.int64)
        self.lower = np.array([b.lower for b in ocp.input_bounds], dtype=np.float64)
        self.upper = np.array([b.upper for b in ocp.input_bounds], dtype=np.float64)

    # Thin numeric wrappers, convenient for tests and plant simulation.
    def dynamics(self, t: float, x: np.ndarray, u: np.ndarray, p: np.ndarray) -> np.ndarray:
        """f(x, u, p, t) as a new (n_x,) array."""
        out = np.empty(self.n_x)
        self.module.dynamics(float(t), _f64(x), _f64(u), _f64(p), out)
        return out

    def stage_gradients(
        self, t: float, x: np.ndarray, z: np.ndarray, lam: np.ndarray, p: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """(H_x, H_z) at one stage."""
        hx = np.empty(self.n_x)
        hz = np.empty(self.n_stage)
        self.module.stage_gradients(float(t), _f64(x), _f64(z), _f64(lam), _f64(p), hx, hz)
        return hx, hz

    def terminal_gradient(self, t: float, x: np.ndarray, p: np.ndarray) -> np.ndarray:
        """phi_x(x, p, t)."""
        out = np.empty(self.n_x)
        self.module.terminal_gradient(float(t), _f64(x), _f64(p), out)
        return out

    def hamiltonian(
        self, t: float, x: np.ndarray, z: np.ndarray, lam: np.ndarray, p: np.ndarray
    ) -> float:
        """H(x, z, lam, p, t)."""
        return float(self.module.hamiltonian(float(t), _f64(x), _f64(z), _f64(lam), _f64(p)))

    def stage_cost(self, t: float, x: np.ndarray, u: np.ndarray, p: np.ndarray) -> float:
        """L(x, u, p, t)."""
        return float(self.module.stage_cost(float(t), _f64(x), _f64(u), _f64(p)))

    def terminal_cost(self, t: float, x: np.ndarray, p: np.ndarray) -> float:
        """phi(x, p, t)."""
        return float(self.module.terminal_cost(float(t), _f64(x), _f64(p)))

    def module_for(self, template: str) -> ModuleType:
        """The generated module built on another solver-core template.

        ``"single"`` is :attr:`module` (``_shooting_template.py``);
        ``"multiple"`` pastes the same kernels into
        ``_multiple_shooting_template.py``. The module lives beside
        :attr:`path`, named by a hash of :attr:`key` and that template's text,
        and is generated, written and imported once per process.
        """
        if template == "single":
            return self.module
        if template not in _CORE_TEMPLATES:
            known = ", ".join(repr(k) for k in ("single", *_CORE_TEMPLATES))
            raise ProblemDefinitionError(f"unknown template {template!r}; use one of {known}")
        modules = self.__dict__.setdefault("_template_modules", {})
        if template not in modules:
            text = resources.files("ccmpc.ocp").joinpath(_CORE_TEMPLATES[template]).read_text()
            digest = hashlib.sha256()
            for part in (self.key, template, text):
                digest.update(part.encode())
                digest.update(b"\0")
            key = digest.hexdigest()[:24]
            safe = re.sub(r"[^0-9a-zA-Z_]", "_", self.ocp.name)[:40]
            name = f"ccmpc_generated_{template}_{safe}_{key}"
            path = self.path.parent / f"{name}.py"
            if not path.exists():
                ocp = self.ocp
                with kernel_build(ocp.name, ocp.statement_size, ("generate",)) as build:
                    build.generating()
                    atomic_write_text(path, _module_source(ocp, key, text, shared_terms=True))
            modules[template] = import_generated_module(name, path)
        return modules[template]


#: Solver-core templates besides the single-shooting one (see CompiledOCP.module_for).
_CORE_TEMPLATES = {"multiple": "_multiple_shooting_template.py"}


def _f64(a: object) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.float64).reshape(-1)


_LOADED: dict[tuple[str, str], CompiledOCP] = {}


def compile_ocp(
    ocp: OCP | CompiledOCP, *, cache_dir: str | os.PathLike[str] | None = None
) -> CompiledOCP:
    """Generate (or load from the disk cache) the kernels and solver core of ``ocp``.

    Args:
        ocp: the symbolic problem.
        cache_dir: where generated modules live; default :func:`default_cache_dir`.

    Returns:
        The compiled problem; the same object is returned for the same problem
        within a process.
    """
    if isinstance(ocp, CompiledOCP):
        return ocp
    if not isinstance(ocp, OCP):
        raise ProblemDefinitionError(f"expected an ccmpc.ocp.OCP, got {type(ocp).__name__}")
    directory = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    key = module_key(ocp)
    memo = (str(directory.resolve()), key)
    if memo in _LOADED:
        return _LOADED[memo]
    safe = re.sub(r"[^0-9a-zA-Z_]", "_", ocp.name)[:40]
    name = f"ccmpc_generated_{safe}_{key}"
    path = directory / f"{name}.py"
    generated = False
    if not path.exists():
        with kernel_build(ocp.name, ocp.statement_size, ("generate",)) as build:
            build.generating()
            atomic_write_text(path, _module_source(ocp, key))
        generated = True
    module = import_generated_module(name, path)
    compiled = CompiledOCP(ocp, module, path, key, generated)
    _LOADED[memo] = compiled
    return compiled
