"""Template of the generated C/GMRES module (single shooting).

:mod:`ccmpc.ocp.codegen` copies this file into the on-disk cache, replacing the
block between the ``kernels-begin`` and ``kernels-end`` markers by the numba
kernels that SymPy generated for one problem. Every function here is therefore
compiled once per problem, with the problem's kernels and sizes as constants,
and cached by numba next to the generated file. This file itself is never
imported; the placeholders below only keep it readable and lint-clean.

Discretisation (Ohtsuka 2004; AutoGenU): N stages of length dt = T/N,
explicit Euler ``x[i+1] = x[i] + dt f(x[i], u[i], t_i)``, costate
``lam[N] = phi_x(x[N])``, ``lam[i] = lam[i+1] + dt H_x(x[i], z[i], lam[i+1])``,
and the optimality residual ``F[i] = H_z(x[i], z[i], lam[i+1])``. One stage's
decision vector is ``z = [u (NU), mu_c (NC), v (NB), mu_b (NB)]``: inputs,
multipliers of the Fischer-Burmeister constraints, dummy inputs and the
multipliers of the dummy-input bound rows (``NUC = NU + NC``).

The kernels take two small objects instead of long argument lists: ``ws``, a
namedtuple of work arrays (:class:`ccmpc.ocp._layouts.SSWorkspace`), and
``st``, a namedtuple of settings. Every step fills ``ws.stats`` (layout in
:mod:`ccmpc.ocp.status`) and returns a status code from that module. Python
calls the ``run_*`` entry points at the end of this file, which take the
arrays one by one (a namedtuple argument costs microseconds of typing per
call; plain arrays are typed in C) and rebuild ``ws`` and ``st`` from them.

Bound safeguards: the dummy inputs v and bound multipliers mu_b must stay
positive (v = 0 is the singular point of the construction; past it the
continuation lands on the mirror root with mu < 0, a wrong KKT point). After
every step each v keeps at least the fraction 1 - tau of its value
(fraction-to-boundary, per entry), is clipped at ``min_dummy`` (AutoGenU), and
with ``project`` each mu_b is set to the solution of its own row,
mu = w / (2 v) > 0. A step that still leaves a non-positive v or mu_b (only
possible with the safeguards turned off) is refused with
``STATUS_WRONG_BRANCH``.

The conventions of both templates (one self-contained file, so long on purpose;
``_INTERNAL`` functions without a CPython wrapper, which only compiled code may call)
are in docs/explanation/architecture.md, "Generated code and its cache".
"""

import math

import numpy as np
from numba import njit

from ccmpc.ocp._borrowed import borrowed
from ccmpc.ocp._layouts import Krylov, ShootingSettings, SSWorkspace
from ccmpc.ocp.gmres import (
    BREAKDOWN_TOL,
    arnoldi_orthogonalize,
    givens_update,
    gmres_solution_update,
)
from ccmpc.ocp.status import (
    FIRST_FAILURE,
    STAT_GMRES_RESIDUAL,
    STAT_ITERATIONS,
    STAT_MIN_DUMMY,
    STAT_MIN_MULTIPLIER,
    STAT_RESIDUAL,
    STAT_RESIDUAL_AFTER,
    STAT_STATUS,
    STAT_STEP_FRACTION,
    STATUS_DIVERGED,
    STATUS_NONFINITE_RESIDUAL,
    STATUS_NONFINITE_SOLUTION,
    STATUS_OK,
    STATUS_SOLUTION_TOO_LARGE,
    STATUS_STEP_LIMITED,
    STATUS_WRONG_BRANCH,
)

# ccmpc:kernels-begin
NX = 1  # number of states
NU = 1  # number of inputs
NC = 0  # number of Fischer-Burmeister constraints
NUC = 1  # NU + NC
NB = 0  # number of inputs bounded by dummy inputs
NZ = 1  # size of one stage's decision vector [u, mu_c, v, mu_b]
NQ = 0  # values stage_parameters hands to stage_gradients_pre


@njit(cache=True)
def dynamics(t, x, u, p, out):
    raise NotImplementedError


@njit(cache=True)
def stage_gradients(t, x, z, lam, p, hx, hz):
    raise NotImplementedError


@njit(cache=True)
def stage_parameters(t, p, q):
    raise NotImplementedError


@njit(cache=True)
def stage_gradients_pre(t, x, z, lam, p, q, hx, hz):
    raise NotImplementedError


@njit(cache=True)
def terminal_gradient(t, x, p, out):
    raise NotImplementedError


@njit(cache=True)
def stage_cost(t, x, u, p):
    raise NotImplementedError


@njit(cache=True)
def terminal_cost(t, x, p):
    raise NotImplementedError


@njit(cache=True)
def hamiltonian(t, x, z, lam, p):
    raise NotImplementedError


@njit(cache=True)
def bound_row_derivatives(z, out):
    raise NotImplementedError


@njit(cache=True)
def project_stage_inputs(z, o):
    raise NotImplementedError


# ccmpc:kernels-end

#: matrix-vector products the one GMRES driver can form (see _product). Callers
#: pass them as np.int64(...): numba types a bare global int as a literal and
#: would compile _fd_gmres and _product once per mode.
PRODUCT_FULL = 0
PRODUCT_CONDENSED = 1
PRODUCT_ZERO_HORIZON = 2

#: numba options of the functions below the kernels that Python never calls: no
#: CPython or C wrapper is generated for them (the wrappers unpack every array
#: of the workspace and are a large part of the compile time), see codegen
_INTERNAL = {
    "cache": True,
    "error_model": "numpy",
    "no_cpython_wrapper": True,
    "no_cfunc_wrapper": True,
}


@njit(**_INTERNAL)
def horizon_length(elapsed, horizon, alpha):
    """T(t) = T_f (1 - exp(-alpha (t - t0))) if alpha > 0, else T_f."""
    if alpha > 0.0:
        return horizon * (1.0 - math.exp(-alpha * elapsed))
    return horizon


@njit(**_INTERNAL)
def forward_states(t, T, x0, z, p, n_steps, states, fbuf):
    """Explicit-Euler prediction of the states over the horizon into states."""
    dt = T / n_steps
    for j in range(NX):
        states[0, j] = x0[j]
    for i in range(n_steps):
        dynamics(t + i * dt, states[i], z[i * NZ : i * NZ + NU], p, fbuf)
        for j in range(NX):
            states[i + 1, j] = states[i, j] + dt * fbuf[j]


@njit(**_INTERNAL)
def optimality_residual(t, T, x0, z, p, n_steps, states, lam, fbuf, hxbuf, sq, F):
    """F(z, x0, t): forward states, backward costates, stage-wise H_z; sq[i] holds
    stage i's ``stage_parameters`` at its time t + i T / n_steps."""
    forward_states(t, T, x0, z, p, n_steps, states, fbuf)
    dt = T / n_steps
    terminal_gradient(t + T, states[n_steps], p, lam)
    for i in range(n_steps - 1, -1, -1):
        stage_gradients_pre(
            t + i * dt, states[i], z[i * NZ : (i + 1) * NZ], lam, p, sq[i], hxbuf,
            F[i * NZ : (i + 1) * NZ],
        )  # fmt: skip
        for j in range(NX):
            lam[j] += dt * hxbuf[j]


@njit(**_INTERNAL)
def _stage_parameters_at(ws, st, t, T):
    """ws.sq for the stages of a sweep starting at t over the horizon T, unless it
    already holds them: ws.sq_at = (t, T, 1) names what ws.sq holds, and every
    entry point (which may bring new parameters) resets the 1. One step's sweeps
    share two such sets (F at t; the drift and all GMRES products at t + h)."""
    if ws.sq_at[2] == 1.0 and ws.sq_at[0] == t and ws.sq_at[1] == T:
        return
    dt = T / st.n_steps
    for i in range(st.n_steps):
        stage_parameters(t + i * dt, ws.p, ws.sq[i])
    ws.sq_at[0] = t
    ws.sq_at[1] = T
    ws.sq_at[2] = 1.0


@njit(**_INTERNAL)
def _residual_at(ws, st, t, T, x, z, F):
    _stage_parameters_at(ws, st, t, T)
    optimality_residual(
        t, T, x, z, ws.p, st.n_steps, ws.states, ws.lam, ws.fbuf, ws.hxbuf, ws.sq, F
    )


@njit(**_INTERNAL)
def _norm(v):
    s = 0.0
    for i in range(v.shape[0]):
        s += v[i] * v[i]
    return math.sqrt(s)


@njit(**_INTERNAL)
def zero_horizon_residual(ws, t, x, zs, out):
    """Residual of the zero-horizon problem: H_z(x, z, phi_x(x)) at one stage."""
    terminal_gradient(t, x, ws.p, ws.lam)
    ws.sq_at[2] = 0.0  # ws.sq[0] is borrowed for this one stage
    stage_parameters(t, ws.p, ws.sq[0])
    stage_gradients_pre(t, x, zs, ws.lam, ws.p, ws.sq[0], ws.hxbuf, out)


@njit(**_INTERNAL)
def _product(mode, ws, st, t, Th, vec, out):
    """out = A vec for the system of ``mode``, by forward differences (step st.h).

    PRODUCT_FULL: A = dF/dz at (z, x + h xdot, t + h), vec and out of size N NZ.
    PRODUCT_CONDENSED: the [u, mu_c] block of dF/dz plus the condensing diagonal,
    vec and out of size N NUC.
    PRODUCT_ZERO_HORIZON: the zero-horizon Jacobian at ws.zs, size NZ.
    """
    h = st.h
    inv_h = 1.0 / h
    if mode == PRODUCT_ZERO_HORIZON:
        for i in range(NZ):
            ws.zh_trial[i] = ws.zs[i] + h * vec[i]
        zero_horizon_residual(ws, t, ws.xh, ws.zh_trial, ws.zh_f1)
        for i in range(NZ):
            out[i] = (ws.zh_f1[i] - ws.zh_f0[i]) * inv_h
        return
    dim = st.n_steps * NZ
    if mode == PRODUCT_FULL:
        for i in range(dim):
            ws.ztmp[i] = ws.z[i] + h * vec[i]
        _residual_at(ws, st, t, Th, ws.xh, ws.ztmp, ws.Fw)
        for i in range(dim):
            out[i] = (ws.Fw[i] - ws.Fxt[i]) * inv_h
        lm = st.regularization
        if lm != 0.0:
            for i in range(st.n_steps):
                for k in range(NU):
                    out[i * NZ + k] += lm * vec[i * NZ + k]
        return
    for i in range(dim):
        ws.ztmp[i] = ws.z[i]
    for i in range(st.n_steps):
        for k in range(NUC):
            ws.ztmp[i * NZ + k] += h * vec[i * NUC + k]
    _residual_at(ws, st, t, Th, ws.xh, ws.ztmp, ws.Fw)
    lm = st.regularization
    for i in range(st.n_steps):
        for k in range(NUC):
            q = i * NUC + k
            shift = ws.diag[q] + lm if k < NU else ws.diag[q]
            out[q] = (ws.Fw[i * NZ + k] - ws.Fxt[i * NZ + k]) * inv_h + shift * vec[q]


@njit(**_INTERNAL)
def _fd_gmres(mode, ws, kr, st, t, Th, b, x, kmax):
    """The one GMRES driver: x <- x + (kmax-step GMRES correction) for A x = b.

    ``kr`` holds the Krylov arrays sized for this system (``kr.r`` has its
    dimension n; the main system and the zero-horizon one have their own, so
    that every array stays contiguous). A is applied by :func:`_product`.
    Starts from the given x (warm start), at most kmax iterations, no restart.

    Returns:
        (GMRES residual estimate, iterations used).
    """
    n = kr.r.shape[0]
    r = kr.r
    nonzero = False
    for i in range(n):
        if x[i] != 0.0:
            nonzero = True
            break
    if nonzero:
        _product(mode, ws, st, t, Th, x, r)
        for i in range(n):
            r[i] = b[i] - r[i]
    else:
        for i in range(n):
            r[i] = b[i]
    beta = _norm(r)
    if not (beta > 0.0 and math.isfinite(beta)):
        return beta, 0
    basis = kr.basis
    inv_beta = 1.0 / beta
    for i in range(n):
        basis[0, i] = r[i] * inv_beta
    for k in range(kr.g.shape[0]):
        kr.g[k] = 0.0
    kr.g[0] = beta
    w = kr.w
    residual = beta
    m = 0
    for k in range(min(kmax, kr.hess.shape[1])):
        _product(mode, ws, st, t, Th, basis[k], w)
        h_next = arnoldi_orthogonalize(basis, kr.hess, k, w, False)  # sequential: see gmres.dot
        residual = givens_update(kr.hess, kr.cos, kr.sin, kr.g, k)
        m = k + 1
        if h_next <= BREAKDOWN_TOL:
            break
    gmres_solution_update(kr.hess, kr.g, basis, m, x, kr.y)
    return residual, m


@njit(**_INTERNAL)
def _residual_and_rhs(ws, st, t, elapsed, x, zeta, newton):
    """F0 = F(z, x, t) into ws.F0, the base point of the products into ws.Fxt and
    the right-hand side -zeta F0 - (F(z, x + h f, t + h) - F0) / h into ws.rhs.

    With ``newton`` the step is a Newton-GMRES step on F(U, x, t) = 0 at fixed
    (t, x): no drift term and the products are taken at (x, t).

    Returns:
        (status, ||F0||, time of the products, horizon at that time).
    """
    dim = st.n_steps * NZ
    h = st.h
    T = horizon_length(elapsed, st.horizon, st.alpha)
    dt_shift = 0.0 if newton else h
    Th = horizon_length(elapsed + dt_shift, st.horizon, st.alpha)
    dynamics(t, x, ws.z[0:NU], ws.p, ws.xdot)
    for j in range(NX):
        ws.xh[j] = x[j] + dt_shift * ws.xdot[j]
    _residual_at(ws, st, t, T, x, ws.z, ws.F0)
    residual = _norm(ws.F0)
    if not math.isfinite(residual):
        return STATUS_NONFINITE_RESIDUAL, residual, t, Th
    if residual > st.max_residual:
        return STATUS_DIVERGED, residual, t, Th
    if newton:
        for i in range(dim):
            ws.Fxt[i] = ws.F0[i]
    else:
        _residual_at(ws, st, t + h, Th, ws.xh, ws.z, ws.Fxt)
    inv_h = 1.0 / h
    for i in range(dim):
        ws.rhs[i] = -zeta * ws.F0[i] - (ws.Fxt[i] - ws.F0[i]) * inv_h
    return STATUS_OK, residual, t + dt_shift, Th


@njit(**_INTERNAL)
def safeguard_bounds(z, n_stages, min_dummy, dummy_weight, project, project_inputs):
    """With ``project_inputs``, bring every bounded input outside its bound back onto
    the bound circle (``project_stage_inputs``); clip each dummy input of z at
    ``min_dummy`` (AutoGenU's clip; 0 = off) and, with ``project``, set each bound
    multiplier to the exact solution of its own row H_v = 2 mu v - w = 0,
    mu = w / (2 v), which is positive whenever v is.

    Returns:
        True if a projection or a clip changed an input or a dummy input.
    """
    clipped = False
    for i in range(n_stages):
        if project_inputs and project_stage_inputs(z, i * NZ):
            clipped = True
        for j in range(NB):
            q = i * NZ + NUC + j
            if min_dummy > 0.0 and z[q] < min_dummy:
                z[q] = min_dummy
                clipped = True
            if project and z[q] > 0.0:
                z[q + NB] = dummy_weight / (2.0 * z[q])
    return clipped


@njit(**_INTERNAL)
def limit_dummy_steps(z_old, z_new, n_stages, tau):
    """Fraction-to-boundary on each dummy input and bound multiplier:
    v_new >= (1 - tau) v_old and mu_new >= (1 - tau) mu_old.

    A continuation step may not take a positive dummy input or multiplier through
    zero (v = 0 is the singular point of the construction, mu < 0 a wrong KKT
    point): each loses at most the fraction tau of its value per step. tau <= 0
    turns the rule off.

    Returns:
        The smallest ratio (taken change / computed change) over the limited
        entries, 1 if none was limited.
    """
    ratio = 1.0
    if tau <= 0.0:
        return ratio
    for i in range(n_stages):
        for j in range(2 * NB):
            q = i * NZ + NUC + j
            old = z_old[q]
            if old > 0.0:
                floor = (1.0 - tau) * old
                if z_new[q] < floor:
                    r = (old - floor) / (old - z_new[q])
                    if r < ratio:
                        ratio = r
                    z_new[q] = floor
    return ratio


@njit(**_INTERNAL)
def bound_extremes(z, n_stages):
    """(min v, min mu_b) over the stages of z; (inf, inf) without dummy bounds."""
    min_v = math.inf
    min_mu = math.inf
    for i in range(n_stages):
        for j in range(NB):
            v = z[i * NZ + NUC + j]
            mu = z[i * NZ + NUC + NB + j]
            if v < min_v:
                min_v = v
            if mu < min_mu:
                min_mu = mu
    return min_v, min_mu


@njit(**_INTERNAL)
def input_step_fraction(dz, du_max, n_stages, sampling_time):
    """Largest s in (0, 1] such that no input of any stage changes by more than
    du_max (per input, the same units; inf = no limit) in the step s Ts dz."""
    s = 1.0
    for i in range(n_stages):
        for k in range(NU):
            change = abs(sampling_time * dz[i * NZ + k])
            if change > du_max[k]:
                limit = du_max[k] / change
                if limit < s:
                    s = limit
    return s


@njit(**_INTERNAL)
def _commit(ws, st, sampling_time, refuse_wrong_branch):
    """z += Ts dz_new with the bound safeguards, unless the result is not finite,
    too large or (with ``refuse_wrong_branch``) off the interior branch: a step that
    leaves a dummy input or bound multiplier non-positive is then refused; without
    it the step is taken, as AutoGenU takes it. Returns the status code."""
    dim = st.n_steps * NZ
    scale = input_step_fraction(ws.dz_new, ws.du_max, st.n_steps, sampling_time)
    step = scale * sampling_time
    for i in range(dim):
        zi = ws.z[i] + step * ws.dz_new[i]
        if not math.isfinite(zi):
            return STATUS_NONFINITE_SOLUTION
        if abs(zi) > st.max_abs:
            return STATUS_SOLUTION_TOO_LARGE
        ws.ztmp[i] = zi
    ratio = min(scale, limit_dummy_steps(ws.z, ws.ztmp, st.n_steps, st.tau))
    clipped = safeguard_bounds(
        ws.ztmp, st.n_steps, st.min_dummy, st.dummy_weight, st.project, st.project_inputs
    )
    min_v, min_mu = bound_extremes(ws.ztmp, st.n_steps)
    ws.stats[STAT_STEP_FRACTION] = ratio
    ws.stats[STAT_MIN_DUMMY] = min_v
    ws.stats[STAT_MIN_MULTIPLIER] = min_mu
    if refuse_wrong_branch and not (min_v > 0.0 and min_mu > 0.0):
        return STATUS_WRONG_BRANCH
    inv_ts = 1.0 / sampling_time
    for i in range(dim):
        ws.dz[i] = (ws.ztmp[i] - ws.z[i]) * inv_ts
        ws.z[i] = ws.ztmp[i]
    if ratio < 1.0 or clipped:
        return STATUS_STEP_LIMITED
    return STATUS_OK


@njit(**_INTERNAL)
def _bound_row(ws, i, j):
    """Stage i, bound j: (the bounded input's index, C_u, C_v, Hv_v, Hv_mu, and the
    right-hand sides of the H_v and C rows)."""
    r = i * NB + j
    return (
        ws.bidx[j], ws.bder[0, r], ws.bder[1, r], ws.bder[2, r], ws.bder[3, r],
        ws.rhs[i * NZ + NUC + j], ws.rhs[i * NZ + NUC + NB + j],
    )  # fmt: skip


@njit(**_INTERNAL)
def _condensing_terms(ws, st):
    """Reduced right-hand side ws.rrhs and diagonal ws.diag of the [u, mu_c] system.

    The rows of F for v and mu_b are local to a stage, so (dv, dmu) follow from du:
    ``dv = (b_C - C_u du) / C_v`` and ``dmu = (b_v - Hv_v dv) / Hv_mu``.
    Substituting them leaves a GMRES system in the [u, mu_c] block alone,

        [J + diag(C_u^2 Hv_v / (C_v Hv_mu))] du = b_u - C_u b_v / Hv_mu
                                                + C_u Hv_v b_C / (C_v Hv_mu),

    whose extra diagonal is 2 mu C_u^2 / (4 v^2) for AutoGenU's rows: positive
    exactly while the solution is on the interior branch (v, mu > 0).
    """
    for i in range(st.n_steps):
        bound_row_derivatives(ws.z[i * NZ : (i + 1) * NZ], ws.bbuf)
        for r in range(4):
            for j in range(NB):
                ws.bder[r, i * NB + j] = ws.bbuf[r, j]
        for k in range(NUC):
            ws.rrhs[i * NUC + k] = ws.rhs[i * NZ + k]
            ws.diag[i * NUC + k] = 0.0
        for j in range(NB):
            k, cu, cv, hvv, hvmu, b_v, b_c = _bound_row(ws, i, j)
            ws.rrhs[i * NUC + k] += -cu * b_v / hvmu + cu * hvv * b_c / (cv * hvmu)
            ws.diag[i * NUC + k] += cu * cu * hvv / (cv * hvmu)


@njit(**_INTERNAL)
def _expand_condensed(ws, st):
    """dz_new from the [u, mu_c] solution ws.du: dv and dmu_b by the local rows."""
    for i in range(st.n_steps):
        for k in range(NUC):
            ws.dz_new[i * NZ + k] = ws.du[i * NUC + k]
        for j in range(NB):
            k, cu, cv, hvv, hvmu, b_v, b_c = _bound_row(ws, i, j)
            dv = (b_c - cu * ws.du[i * NUC + k]) / cv
            ws.dz_new[i * NZ + NUC + j] = dv
            ws.dz_new[i * NZ + NUC + NB + j] = (b_v - hvv * dv) / hvmu


@njit(**_INTERNAL)
def continuation_step(ws, st, t, elapsed, x, sampling_time, zeta, newton, refuse_wrong_branch):
    """One C/GMRES step: dz from dF/dt = -zeta F by forward-difference GMRES.

    With ``st.condensed`` the dummy inputs and bound multipliers are eliminated
    and GMRES works on the [u, mu_c] block (same exact step, shorter vectors).
    On success z <- z + s Ts dz (s: fraction-to-boundary) and dz is kept as the
    next warm start; on a refused step z and dz are left unchanged. ws.stats is
    filled in every case. ``refuse_wrong_branch``: see :func:`_commit`.

    Returns:
        The status code.
    """
    for k in range(ws.stats.shape[0]):
        ws.stats[k] = math.nan
    status, residual, tp, Th = _residual_and_rhs(ws, st, t, elapsed, x, zeta, newton)
    ws.stats[STAT_RESIDUAL] = residual
    ws.stats[STAT_ITERATIONS] = 0.0
    if status != STATUS_OK:
        ws.stats[STAT_STATUS] = status
        return status
    if st.condensed:
        _condensing_terms(ws, st)
        for i in range(st.n_steps):
            for k in range(NUC):
                ws.du[i * NUC + k] = ws.dz[i * NZ + k]
        gres, iters = _fd_gmres(
            np.int64(PRODUCT_CONDENSED), ws, ws.kr, st, tp, Th, ws.rrhs, ws.du, st.kmax
        )
        _expand_condensed(ws, st)
    else:
        n = st.n_steps * NZ
        for i in range(n):
            ws.dz_new[i] = ws.dz[i]
        gres, iters = _fd_gmres(
            np.int64(PRODUCT_FULL), ws, ws.kr, st, tp, Th, ws.rhs, ws.dz_new, st.kmax
        )
    ws.stats[STAT_GMRES_RESIDUAL] = gres
    ws.stats[STAT_ITERATIONS] = iters
    status = _commit(ws, st, sampling_time, refuse_wrong_branch)
    if status < FIRST_FAILURE and st.check_after:
        T_next = horizon_length(elapsed + sampling_time, st.horizon, st.alpha)
        dynamics(t, x, ws.z[0:NU], ws.p, ws.xdot)
        for j in range(NX):
            ws.xh[j] = x[j] + sampling_time * ws.xdot[j]
        _residual_at(ws, st, t + sampling_time, T_next, ws.xh, ws.z, ws.Fw)
        ws.stats[STAT_RESIDUAL_AFTER] = _norm(ws.Fw)
    ws.stats[STAT_STATUS] = status
    return status


@njit(**_INTERNAL)
def zero_horizon_newton(ws, st, t, x, tol, max_iter):
    """Newton-GMRES (forward-difference products) on the zero-horizon problem.

    Solves H_z(x, z, phi_x(x)) = 0 for one stage's z in ws.zs, in place, with the
    fraction-to-boundary rule on the dummy inputs and multipliers.

    Returns:
        (final residual norm, Newton iterations used).
    """
    for j in range(NX):
        ws.xh[j] = x[j]
    zero_horizon_residual(ws, t, x, ws.zs, ws.zh_f0)
    residual = _norm(ws.zh_f0)
    it = 0
    while it < max_iter and residual > tol and math.isfinite(residual):
        it += 1
        for i in range(NZ):
            ws.zh_rhs[i] = -ws.zh_f0[i]
            ws.zh_step[i] = 0.0
        _fd_gmres(
            np.int64(PRODUCT_ZERO_HORIZON),
            ws,
            ws.kr0,
            st,
            t,
            0.0,
            ws.zh_rhs,
            ws.zh_step,
            np.int64(NZ),
        )
        for i in range(NZ):
            ws.zh_trial[i] = ws.zs[i] + ws.zh_step[i]
        limit_dummy_steps(ws.zs, ws.zh_trial, 1, st.tau)
        safeguard_bounds(ws.zh_trial, 1, st.min_dummy, st.dummy_weight, False, st.project_inputs)
        for i in range(NZ):
            ws.zs[i] = ws.zh_trial[i]
        zero_horizon_residual(ws, t, x, ws.zs, ws.zh_f0)
        residual = _norm(ws.zh_f0)
    return residual, it


@njit(**_INTERNAL)
def evaluate_residual(ws, st, t, elapsed, x, F):
    """||F(z, x, t)|| for the current horizon; F is written into F."""
    T = horizon_length(elapsed, st.horizon, st.alpha)
    _residual_at(ws, st, t, T, x, ws.z, F)
    return _norm(F)


@njit(**_INTERNAL)
def predict(ws, st, t, elapsed, x, states):
    """Predicted states (N+1, NX) along the current input sequence; returns T."""
    T = horizon_length(elapsed, st.horizon, st.alpha)
    forward_states(t, T, x, ws.z, ws.p, st.n_steps, states, ws.fbuf)
    return T


# ----------------------------------------------------------------- entry points
#: returned by run_step (never a SolverStatus) when x or p holds NaN or inf
INVALID_STATE = -1
INVALID_PARAMS = -2


@njit(**_INTERNAL)
def _workspace(a):
    """SSWorkspace of the arrays in a: its fields in order, the Krylov sets kr and
    kr0 flattened (8 arrays each), then the settings array cfg (see
    SingleShootingCore._arrays)."""
    return SSWorkspace(
        a[0], a[1], a[2], a[3], a[4], a[5], a[6], a[7], a[8], a[9], a[10], a[11], a[12],
        a[13], a[14],
        Krylov(a[15], a[16], a[17], a[18], a[19], a[20], a[21], a[22]),  # kr
        Krylov(a[23], a[24], a[25], a[26], a[27], a[28], a[29], a[30]),  # kr0
        a[31], a[32], a[33], a[34], a[35], a[36], a[37], a[38], a[39], a[40], a[41], a[42],
        a[43], a[44], a[45], a[46],
    )  # fmt: skip


@njit(**_INTERNAL)
def _settings(a, kmax):
    """ShootingSettings from the settings array cfg, the last of a (layout:
    _layouts.shooting_cfg)."""
    cfg = a[47]
    return ShootingSettings(
        int(cfg[0]),
        cfg[1],
        cfg[2],
        cfg[3],
        kmax,
        cfg[5],
        cfg[6],
        cfg[7],
        cfg[8],
        cfg[9],
        cfg[10] != 0.0,
        cfg[11] != 0.0,
        cfg[12] != 0.0,
        cfg[13],
        cfg[14],
        cfg[15] != 0.0,
    )


@njit(**_INTERNAL)
def _load_params(ws, p):
    for j in range(p.shape[0]):
        ws.p[j] = p[j]
    ws.sq_at[2] = 0.0  # new parameters: the stage parameters are stale


@njit(cache=True, error_model="numpy")
def workspace_views(*a):
    """The SSWorkspace as the kernels see it (for the Python side's layout check)."""
    return _workspace(a)


# The run_* entry points release the GIL (nogil): the controllers of one control
# step may run them on several threads (ccmpc.sim.command_pool).


@njit(cache=True, error_model="numpy", nogil=True)
def run_step(kmax, t, elapsed, x, p, sampling_time, zeta, newton, check, refuse_wrong_branch, *a):
    """continuation_step on the workspace arrays a; p is copied to ws.p. With
    ``check`` x and p are checked first: INVALID_STATE / INVALID_PARAMS, nothing
    touched, if one holds NaN or inf. ``refuse_wrong_branch``: see :func:`_commit`.

    Returns:
        The status code.
    """
    if check:
        for j in range(x.shape[0]):
            if not math.isfinite(x[j]):
                return INVALID_STATE
        for j in range(p.shape[0]):
            if not math.isfinite(p[j]):
                return INVALID_PARAMS
    ws = _workspace(borrowed(a))
    _load_params(ws, p)
    return continuation_step(
        ws, _settings(a, kmax), t, elapsed, x, sampling_time, zeta, newton, refuse_wrong_branch
    )


@njit(cache=True, error_model="numpy", nogil=True)
def run_zero_horizon(kmax, t, x, p, tol, max_iter, *a):
    """zero_horizon_newton on the workspace arrays (p copied to ws.p, start in ws.zs)."""
    ws = _workspace(borrowed(a))
    _load_params(ws, p)
    return zero_horizon_newton(ws, _settings(a, kmax), t, x, tol, max_iter)


@njit(cache=True, error_model="numpy", nogil=True)
def run_residual(kmax, t, elapsed, x, p, F, *a):
    """evaluate_residual on the workspace arrays (p copied to ws.p)."""
    ws = _workspace(borrowed(a))
    _load_params(ws, p)
    return evaluate_residual(ws, _settings(a, kmax), t, elapsed, x, F)


@njit(cache=True, error_model="numpy", nogil=True)
def run_predict(kmax, t, elapsed, x, p, states, *a):
    """predict on the workspace arrays (p copied to ws.p)."""
    ws = _workspace(borrowed(a))
    _load_params(ws, p)
    return predict(ws, _settings(a, kmax), t, elapsed, x, states)
