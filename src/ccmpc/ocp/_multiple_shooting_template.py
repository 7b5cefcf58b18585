"""Template of the generated C/GMRES module (multiple shooting).

:mod:`ccmpc.ocp.codegen` copies this file into the on-disk cache, replacing the
block between the ``kernels-begin`` and ``kernels-end`` markers by the numba
kernels that SymPy generated for one problem (the same block as for the
single-shooting template). This file itself is never imported; the
placeholders below only keep it readable and lint-clean.

The multiple-shooting system (the method of AutoGenU's
``MultipleShootingCGMRESSolver``; Ohtsuka 2004, Sec. 4). Over N stages of
length dt = T/N the unknowns are one stage's decision vector z_i = [u, mu_c,
v, mu_b] (i = 0..N-1), the states x_1..x_N and the costates lam_1..lam_N
(x_0 is the measured state). Stored as arrays:

* ``z`` (N, NZ); ``x`` (N+1, NX), ``x[0]`` the measured state of the last
  step; ``lam`` (N, NX), where ``lam[i]`` is lam_{i+1}, the costate that
  stage i uses.

The residual F stacks, in this order,

* ``rz[i] = H_z(t_i, x_i, z_i, lam[i])`` (N * NZ rows: H_u, the FB rows of the
  constraints, H_v, the bound rows C),
* ``rf[i] = x_{i+1} - x_i - dt f(t_i, x_i, u_i)`` (N * NX rows),
* ``rl[N-1] = lam[N-1] - phi_x(t + T, x_N)`` and
  ``rl[i-1] = lam[i-1] - lam[i] - dt H_x(t_i, x_i, z_i, lam[i])``
  (N * NX rows).

At rf = rl = 0 this is the single-shooting system: same Euler states, same
costate recursion, same rows.

One continuation step asks every residual to decay as dF/dt = -zeta F (with
``newton`` the time does not move: a Newton-GMRES step on F = 0). GMRES works
on the [u, mu_c] block of every stage (N * NUC unknowns); everything else is
condensed out and driven by the same zeta:

* states and costates: for a trial dU the states are re-simulated forward
  and the costates backward from the perturbed inputs, keeping the residual
  offsets ``(1 - h zeta) rf`` and ``(1 - h zeta) rl`` -- so rf and rl decay
  as prescribed, and x, lam follow the inputs exactly (a block-triangular
  solve, one sweep);
* dummy inputs and bound multipliers: their rows are local to a stage,
  ``C_u du + C_v dv = -zeta C`` and ``Hv_v dv + Hv_mu dmu = -zeta H_v``,
  solved in closed form from the derivatives of ``bound_row_derivatives``
  (H_v depends on v and mu_b only).

Every Jacobian product is a forward difference over one such sweep (N
dynamics and N stage-gradient evaluations, the cost of one single-shooting
residual), taken at the base point where the constant parts (time drift,
residual decay of rf, rl, H_v and C) are already applied. The final step
recovers dx, dlam by the same sweep with the solved dU, then applies the
fraction-to-boundary rule on (v, mu_b): a continuation step is scaled as a whole
by it, a Newton step (``refine``) is cut per entry (an entry that would pass the
rule stops there, the others take their exact step); then it clips v at
``min_dummy`` (optionally sets mu_b = w / 2v, ``project``) and refuses the step
if any v or mu_b is not positive.

Kernels take few arguments: ``cfg`` (float64 settings, CFG_* layout), ``st``
(namedtuple: z, du, x, lam), ``ws`` (namedtuple of work arrays, same-shaped
buffers stacked: ``ws.zb[ZB_*]`` are (N, NZ), ``ws.xb[XB_*]`` (N+1, NX),
``ws.lb[LB_*]`` (N, NX), ``ws.vb[VB_*]`` (N*NUC,), ``ws.bb[BB_*]`` (N, NB),
``ws.nb[NB_*]`` (NX,), ``ws.sb`` (N, NT): the shared stage terms of the last
forward pass), and ``stats`` (layout of ccmpc.ocp.status). The
Python side is :class:`ccmpc.ocp.multiple_shooting.MultipleShootingCore`,
which sizes the buffers from the N_* counts below; it calls the ``run_*``
entry points at the end of this file with the arrays one by one, which rebuild
``cfg``, ``st``, ``ws`` and ``stats`` from them (a namedtuple argument costs
microseconds of typing per call; plain arrays are typed in C).

The conventions of both templates (one self-contained file, so long on purpose;
``_INTERNAL`` functions without a CPython wrapper, which only compiled code may call)
are in docs/explanation/architecture.md, "Generated code and its cache".
"""

import math

import numpy as np
from numba import njit

from ccmpc.ocp._borrowed import borrowed
from ccmpc.ocp._layouts import MSState, MSWorkspace
from ccmpc.ocp.gmres import (
    BREAKDOWN_TOL,
    arnoldi_orthogonalize,
    dot,
    givens_update,
    gmres_solution_update,
)
from ccmpc.ocp.status import (
    N_STATS,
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
NC = 0  # number of FB constraint rows (multipliers mu_c)
NUC = 1  # size of the [u, mu_c] block
NB = 0  # number of dummy-input bounds
NZ = 1  # size of one stage's z = [u, mu_c, v, mu_b]
NT = 0  # number of shared stage terms (stage_terms)


@njit(cache=True)
def dynamics(t, x, u, p, out):
    raise NotImplementedError


@njit(cache=True)
def stage_terms(t, x, p, out):
    raise NotImplementedError


@njit(cache=True)
def dynamics_with(t, x, u, p, s, out):
    raise NotImplementedError


@njit(cache=True)
def stage_gradients_with(t, x, z, lam, p, s, hx, hz):
    raise NotImplementedError


@njit(cache=True)
def stage_gradients(t, x, z, lam, p, hx, hz):
    raise NotImplementedError


@njit(cache=True)
def terminal_gradient(t, x, p, out):
    raise NotImplementedError


@njit(cache=True)
def bound_row_derivatives(z, out):
    raise NotImplementedError


@njit(cache=True)
def project_stage_inputs(z, o):
    raise NotImplementedError


# ccmpc:kernels-end

#: numba options of the functions below the kernels that Python never calls: no
#: CPython or C wrapper is generated for them (the wrappers unpack every array
#: argument and are a large part of the compile time), see codegen
_INTERNAL = {
    "cache": True,
    "error_model": "numpy",
    "no_cpython_wrapper": True,
    "no_cfunc_wrapper": True,
}

# Layout of the float64 settings array ``cfg``.
CFG_HORIZON = 0  # final horizon length T_f (s)
CFG_ALPHA = 1  # horizon growth rate (1/s); 0: fixed T_f
CFG_FD_EPSILON = 2  # forward-difference step h
CFG_MAX_RESIDUAL = 3  # ||F|| above which the step is refused (STATUS_DIVERGED)
CFG_MAX_ABS = 4  # |entry| above which the step is refused (STATUS_SOLUTION_TOO_LARGE)
CFG_MIN_DUMMY = 5  # lower clip of the dummy inputs after the step (0: off)
CFG_TAU = 6  # fraction-to-boundary parameter, in [0, 1) (0: off)
CFG_PROJECT = 7  # 1: set mu_b = w / (2 v) after the step (w: dummy weight), 0: off
CFG_DUMMY_WEIGHT = 8  # w of the dummy inputs (for CFG_PROJECT)
CFG_CHECK_AFTER = 9  # 1: measure ||F|| after the step (STAT_RESIDUAL_AFTER), 0: NaN
CFG_PROJECT_INPUTS = 10  # 1: project bounded inputs outside their bounds onto them
N_CFG = 11

# Stacked work buffers of ``ws`` (first index).
ZB_RZ = 0  # stage rows H_z at the current point
ZB_ZC = 1  # base point of the products: z with the constant bound steps
ZB_ZT = 2  # trial z of a sweep
ZB_DZ = 3  # the full step dz/dt
ZB_DZT = 4  # trial direction
ZB_ZN = 5  # candidate z
ZB_HZ = 6  # stage rows from a sweep
N_ZB = 7
XB_XS = 0  # current states with x_0 = measured state
XB_XT = 1  # states from a sweep
XB_XN = 2  # candidate states
N_XB = 3
LB_RF = 0  # state rows rf
LB_RL = 1  # costate rows rl
LB_LT = 2  # costates from a sweep
LB_LN = 3  # candidate costates
N_LB = 4
VB_G3 = 0  # [u, mu_c] rows at the base point
VB_RHS = 1  # right-hand side of the GMRES system
VB_R0 = 2  # initial GMRES residual
VB_W = 3  # product A d
VB_DU = 4  # GMRES solution dU/dt
N_VB = 5
BB_CU = 0  # dC/du
BB_CV = 1  # dC/dv
BB_HVV = 2  # dH_v/dv
BB_HVMU = 3  # dH_v/dmu_b
BB_DVC = 4  # constant part of dv/dt
BB_DMUC = 5  # constant part of dmu_b/dt
N_BB = 6
NB_X01 = 0  # time-shifted measured state x0 + h f(x0, u0)
NB_F = 1  # dynamics output
NB_HX = 2  # H_x output
NB_LAM = 3  # costate of the zero-horizon problem
N_NB = 4
ROT_COS = 0  # Givens cosines
ROT_SIN = 1  # Givens sines
ROT_G = 2  # rotated right-hand side
ROT_Y = 3  # triangular solve
N_ROT = 4

# The statistics array ``stats`` (N_STATS entries) has the layout of
# ccmpc.ocp.status (STAT_STATUS, STAT_RESIDUAL, ...).


@njit(**_INTERNAL)
def horizon_length(elapsed, horizon, alpha):
    """T(t) = T_f (1 - exp(-alpha (t - t0))) if alpha > 0, else T_f."""
    if alpha > 0.0:
        return horizon * (1.0 - math.exp(-alpha * elapsed))
    return horizon


@njit(**_INTERNAL)
def _sumsq(a):
    """Sum of squares of a 1-D or 2-D array."""
    s = 0.0
    for v in a.flat:
        s += v * v
    return s


@njit(**_INTERNAL)
def _residuals(t, T, z, xs, lam, p, rz, rf, rl, fbuf, hxbuf, sb):
    """The multiple-shooting residuals at (z, xs, lam) into rz, rf, rl; returns ||F||.

    ``xs[0]`` must hold the measured state; ``sb`` (N, NT) receives the stages'
    shared terms.
    """
    n = z.shape[0]
    dt = T / n
    for i in range(n):
        stage_terms(t + i * dt, xs[i], p, sb[i])
        dynamics_with(t + i * dt, xs[i], z[i, 0:NU], p, sb[i], fbuf)
        for j in range(NX):
            rf[i, j] = xs[i + 1, j] - xs[i, j] - dt * fbuf[j]
    terminal_gradient(t + T, xs[n], p, fbuf)
    for j in range(NX):
        rl[n - 1, j] = lam[n - 1, j] - fbuf[j]
    for i in range(n - 1, 0, -1):
        stage_gradients_with(t + i * dt, xs[i], z[i], lam[i], p, sb[i], hxbuf, rz[i])
        for j in range(NX):
            rl[i - 1, j] = lam[i - 1, j] - lam[i, j] - dt * hxbuf[j]
    stage_gradients_with(t, xs[0], z[0], lam[0], p, sb[0], hxbuf, rz[0])
    return math.sqrt(_sumsq(rz) + _sumsq(rf) + _sumsq(rl))


@njit(**_INTERNAL)
def _current_residuals(t, T, x0, p, st, ws):
    """All residuals at the current solution with x_0 = the measured state x0
    (states copied into ws.xb[XB_XS]); returns ||F||."""
    n = st.z.shape[0]
    xs = ws.xb[XB_XS]
    for i in range(n + 1):
        for j in range(NX):
            xs[i, j] = st.x[i, j]
    for j in range(NX):
        xs[0, j] = x0[j]
    return _residuals(
        t, T, st.z, xs, st.lam, p, ws.zb[ZB_RZ], ws.lb[LB_RF], ws.lb[LB_RL], ws.nb[NB_F],
        ws.nb[NB_HX], ws.sb,
    )  # fmt: skip


@njit(**_INTERNAL)
def _sweep(t, T, x0, z, p, rf, rl, scale, xs, lam, hz, fbuf, hxbuf, sb):
    """States forward and costates backward along z, keeping the residual offsets
    ``scale * rf`` and ``scale * rl``; the stage rows H_z land in hz (the shared
    stage terms of the forward pass in sb, read by the backward pass).

    With scale = 0 this is AutoGenU's ``init_x_lmd``: the states simulated
    along the inputs and the costates swept back from the terminal gradient.
    """
    n = z.shape[0]
    dt = T / n
    for j in range(NX):
        xs[0, j] = x0[j]
    for i in range(n):
        stage_terms(t + i * dt, xs[i], p, sb[i])
        dynamics_with(t + i * dt, xs[i], z[i, 0:NU], p, sb[i], fbuf)
        for j in range(NX):
            xs[i + 1, j] = xs[i, j] + dt * fbuf[j]
        if scale != 0.0:
            for j in range(NX):
                xs[i + 1, j] += scale * rf[i, j]
    terminal_gradient(t + T, xs[n], p, fbuf)
    for j in range(NX):
        lam[n - 1, j] = fbuf[j]
        if scale != 0.0:
            lam[n - 1, j] += scale * rl[n - 1, j]
    for i in range(n - 1, 0, -1):
        stage_gradients_with(t + i * dt, xs[i], z[i], lam[i], p, sb[i], hxbuf, hz[i])
        for j in range(NX):
            lam[i - 1, j] = lam[i, j] + dt * hxbuf[j]
        if scale != 0.0:
            for j in range(NX):
                lam[i - 1, j] += scale * rl[i - 1, j]
    stage_gradients_with(t, xs[0], z[0], lam[0], p, sb[0], hxbuf, hz[0])


@njit(**_INTERNAL)
def _bound_terms(z, zeta, rz, bb, bbuf):
    """Per stage and bound: the row derivatives (dC/du, dC/dv, dHv/dv, dHv/dmu) into
    bb[BB_CU..BB_HVMU] and the constant steps (dv, dmu_b) that make H_v and C decay
    as -zeta with the inputs standing still into bb[BB_DVC], bb[BB_DMUC]."""
    for i in range(z.shape[0]):
        bound_row_derivatives(z[i], bbuf)
        for j in range(NB):
            for r in range(4):
                bb[r, i, j] = bbuf[r, j]
            dv = -zeta * rz[i, NUC + NB + j] / bbuf[1, j]
            bb[BB_DVC, i, j] = dv
            bb[BB_DMUC, i, j] = (-zeta * rz[i, NUC + j] - bbuf[2, j] * dv) / bbuf[3, j]


@njit(**_INTERNAL)
def _stage_direction(d, bidx, bb, constant, dz):
    """The full stage direction (N, NZ) for a [u, mu_c] direction d (N * NUC).

    dv = -C_u du_k / C_v and dmu = -Hv_v dv / Hv_mu keep the bound rows
    stationary to first order; with ``constant`` the constant parts
    (bb[BB_DVC], bb[BB_DMUC]) are added.
    """
    for i in range(dz.shape[0]):
        for k in range(NUC):
            dz[i, k] = d[i * NUC + k]
        for j in range(NB):
            dv = -bb[BB_CU, i, j] * d[i * NUC + bidx[j]] / bb[BB_CV, i, j]
            dmu = -bb[BB_HVV, i, j] * dv / bb[BB_HVMU, i, j]
            if constant:
                dv += bb[BB_DVC, i, j]
                dmu += bb[BB_DMUC, i, j]
            dz[i, NUC + j] = dv
            dz[i, NUC + NB + j] = dmu


@njit(**_INTERNAL)
def _shifted(z, a, dz, out):
    """out = z + a dz (2-D arrays of the same shape)."""
    for i in range(z.shape[0]):
        for k in range(z.shape[1]):
            out[i, k] = z[i, k] + a * dz[i, k]


@njit(**_INTERNAL)
def _decaying_sweep(t1, T1, p, h, zeta, z, ws):
    """The sweep at the time-shifted point along z, residual offsets decaying as
    (1 - h zeta); states, costates and rows land in XB_XT, LB_LT, ZB_HZ."""
    _sweep(
        t1,
        T1,
        ws.nb[NB_X01],
        z,
        p,
        ws.lb[LB_RF],
        ws.lb[LB_RL],
        1.0 - h * zeta,
        ws.xb[XB_XT],
        ws.lb[LB_LT],
        ws.zb[ZB_HZ],
        ws.nb[NB_F],
        ws.nb[NB_HX],
        ws.sb,
    )


@njit(**_INTERNAL)
def _shifted_sweep(t1, T1, p, h, zeta, z, dz, ws):
    """:func:`_decaying_sweep` along z + h dz (built in ZB_ZT)."""
    zt = ws.zb[ZB_ZT]
    _shifted(z, h, dz, zt)
    _decaying_sweep(t1, T1, p, h, zeta, zt, ws)


@njit(**_INTERNAL)
def _product(d, w, t1, T1, p, h, zeta, ws):
    """w = A d: forward-difference derivative of the [u, mu_c] rows along d, with
    states, costates, dummy inputs and multipliers following d (condensed)."""
    dzt = ws.zb[ZB_DZT]
    _stage_direction(d, ws.bidx, ws.bb, False, dzt)
    _shifted_sweep(t1, T1, p, h, zeta, ws.zb[ZB_ZC], dzt, ws)
    hz = ws.zb[ZB_HZ]
    g3 = ws.vb[VB_G3]
    inv_h = 1.0 / h
    for i in range(hz.shape[0]):
        for k in range(NUC):
            q = i * NUC + k
            w[q] = (hz[i, k] - g3[q]) * inv_h


@njit(**_INTERNAL)
def _min_bounds(z):
    """(min v, min mu_b) over stages and bounds; (inf, inf) if NB = 0."""
    vmin = np.inf
    mmin = np.inf
    for i in range(z.shape[0]):
        for j in range(NB):
            vmin = min(vmin, z[i, NUC + j])
            mmin = min(mmin, z[i, NUC + NB + j])
    return vmin, mmin


@njit(**_INTERNAL)
def _check_candidate(a, max_abs):
    """STATUS_NONFINITE_SOLUTION / STATUS_SOLUTION_TOO_LARGE / STATUS_OK for an array."""
    for v in a.flat:
        if not math.isfinite(v):
            return STATUS_NONFINITE_SOLUTION
        if abs(v) > max_abs:
            return STATUS_SOLUTION_TOO_LARGE
    return STATUS_OK


@njit(**_INTERNAL)
def _whole_step_fraction(z, dz, tau, sampling_time):
    """Fraction-to-boundary for the whole continuation step: the largest s in
    (0, 1] such that z + s Ts dz keeps every dummy input and bound multiplier at
    least (1 - tau) of its value. tau <= 0 turns the rule off (s = 1).

    Scaling every unknown by the same s keeps each row's linearised decay in
    proportion (the step lags the time drift by (1 - s) instead of breaking
    the bound rows of the entries it would cut).
    """
    s = 1.0
    if tau <= 0.0:
        return s
    for i in range(z.shape[0]):
        for c in range(NUC, NZ):
            value = z[i, c]
            rate = dz[i, c]
            if value > 0.0 and rate < 0.0:
                s = min(s, tau * value / (-sampling_time * rate))
    return s


@njit(**_INTERNAL)
def _limit_bound_entries(z_old, z_new, tau):
    """Fraction-to-boundary per entry (the Newton steps): each dummy input and
    bound multiplier of z_new keeps at least (1 - tau) of its value in z_old; an
    entry whose step goes further stops there, every other entry keeps its step.
    tau <= 0 turns the rule off.

    From a far start (a tiled zero-horizon solution with an input at its bound)
    the Newton direction takes some v or mu_b towards zero at a rate that would
    scale a whole step to 1e-5 or less, so Newton would not move; cut per entry,
    only those entries stop short.

    Returns:
        The smallest ratio (taken change / computed change) over the limited
        entries, 1 if none was limited.
    """
    ratio = 1.0
    if tau <= 0.0:
        return ratio
    for i in range(z_old.shape[0]):
        for c in range(NUC, NZ):
            old = z_old[i, c]
            if old > 0.0:
                floor = (1.0 - tau) * old
                if z_new[i, c] < floor:
                    ratio = min(ratio, (old - floor) / (old - z_new[i, c]))
                    z_new[i, c] = floor
    return ratio


@njit(**_INTERNAL)
def _safeguard_bounds(z, min_dummy, project, dummy_weight, project_inputs):
    """With ``project_inputs`` bring bounded inputs outside their bounds back onto
    the bound circle (``project_stage_inputs``), clip each v at ``min_dummy``
    (0 = off) and, with ``project``, set each mu_b to the solution of its own row,
    w / (2 v). Returns True if a projection or a clip acted."""
    clipped = False
    for i in range(z.shape[0]):
        if project_inputs and project_stage_inputs(z[i], 0):
            clipped = True
        for j in range(NB):
            if min_dummy > 0.0 and z[i, NUC + j] < min_dummy:
                z[i, NUC + j] = min_dummy
                clipped = True
            if project and z[i, NUC + j] > 0.0:
                z[i, NUC + NB + j] = dummy_weight / (2.0 * z[i, NUC + j])
    return clipped


@njit(**_INTERNAL)
def _gmres(t1, T1, p, h, zeta, kmax, newton, st, ws):
    """Forward-difference GMRES for dU/dt on the [u, mu_c] block into ws.vb[VB_DU],
    warm-started from st.du (from zero with ``newton``). Returns (residual estimate,
    iterations)."""
    dim = st.du.shape[0]
    du = ws.vb[VB_DU]
    rhs = ws.vb[VB_RHS]
    r0 = ws.vb[VB_R0]
    w = ws.vb[VB_W]
    warm = False
    for q in range(dim):
        du[q] = 0.0 if newton else st.du[q]
        if du[q] != 0.0:
            warm = True
    if warm:
        _product(du, w, t1, T1, p, h, zeta, ws)
        for q in range(dim):
            r0[q] = rhs[q] - w[q]
    else:
        for q in range(dim):
            r0[q] = rhs[q]
    beta = math.sqrt(dot(r0, r0, True))
    if not (beta > 0.0 and math.isfinite(beta)):
        return beta, 0
    basis = ws.basis
    g = ws.rot[ROT_G]
    inv_beta = 1.0 / beta
    for q in range(dim):
        basis[0, q] = r0[q] * inv_beta
    for k in range(g.shape[0]):
        g[k] = 0.0
    g[0] = beta
    residual = beta
    m = 0
    for k in range(kmax):
        _product(basis[k], w, t1, T1, p, h, zeta, ws)
        h_next = arnoldi_orthogonalize(basis, ws.hess, k, w, True)
        residual = givens_update(ws.hess, ws.rot[ROT_COS], ws.rot[ROT_SIN], g, k)
        m = k + 1
        if h_next <= BREAKDOWN_TOL:
            break
    gmres_solution_update(ws.hess, g, basis, m, du, ws.rot[ROT_Y])
    return residual, m


@njit(**_INTERNAL)
def continuation_step(t, elapsed, x0, p, sampling_time, zeta, newton, kmax, cfg, st, ws, stats):
    """One multiple-shooting C/GMRES step (see the module docs).

    Args:
        t, elapsed: time and time since the start (for the horizon T(t)).
        x0, p: measured state and parameters.
        sampling_time, zeta: step length and decay rate of dF/dt = -zeta F.
        newton: a Newton-GMRES step on F = 0 at fixed (t, x0) (no time drift;
            GMRES starts from zero and the warm start is cleared afterwards).
        kmax: GMRES iterations (clipped to the basis size).
        cfg: settings (CFG_* layout).
        st: solution state (z, du, x, lam); updated in place unless refused.
        ws: workspace.
        stats: (N_STATS,) filled with the STAT_* entries (ccmpc.ocp.status).

    Returns:
        The status code (also in stats[STAT_STATUS]).
    """
    # long on purpose: one compiled pass (condense, GMRES, expand, safeguards) over
    # the shared work arrays, in the order the safeguards need
    n = st.z.shape[0]
    dim = n * NUC
    horizon = cfg[CFG_HORIZON]
    alpha = cfg[CFG_ALPHA]
    h = cfg[CFG_FD_EPSILON]
    tau = cfg[CFG_TAU]
    kmax = min(kmax, ws.basis.shape[0] - 1, dim)
    for k in range(N_STATS):
        stats[k] = np.nan
    stats[STAT_ITERATIONS] = 0.0
    rz = ws.zb[ZB_RZ]
    rf = ws.lb[LB_RF]
    rl = ws.lb[LB_RL]
    fbuf = ws.nb[NB_F]
    hxbuf = ws.nb[NB_HX]
    x01 = ws.nb[NB_X01]

    # residuals at the current point, x_0 = measured state
    xs = ws.xb[XB_XS]
    T = horizon_length(elapsed, horizon, alpha)
    residual = _current_residuals(t, T, x0, p, st, ws)
    stats[STAT_RESIDUAL] = residual
    if not math.isfinite(residual):
        stats[STAT_STATUS] = STATUS_NONFINITE_RESIDUAL
        return STATUS_NONFINITE_RESIDUAL
    if residual > cfg[CFG_MAX_RESIDUAL]:
        stats[STAT_STATUS] = STATUS_DIVERGED
        return STATUS_DIVERGED

    # the time-shifted point of the products: (t + h, x0 + h f(x0, u0), T(t + h))
    if newton:
        t1 = t
        T1 = T
        for j in range(NX):
            x01[j] = x0[j]
    else:
        t1 = t + h
        T1 = horizon_length(elapsed + h, horizon, alpha)
        dynamics(t, x0, st.z[0, 0:NU], p, fbuf)
        for j in range(NX):
            x01[j] = x0[j] + h * fbuf[j]

    # base point: constant parts applied (bound rows decaying, rf/rl offsets decaying)
    _bound_terms(st.z, zeta, rz, ws.bb, ws.bbuf)
    w = ws.vb[VB_W]
    for q in range(dim):
        w[q] = 0.0
    dzt = ws.zb[ZB_DZT]
    _stage_direction(w, ws.bidx, ws.bb, True, dzt)
    _shifted(st.z, h, dzt, ws.zb[ZB_ZC])
    _decaying_sweep(t1, T1, p, h, zeta, ws.zb[ZB_ZC], ws)
    hz = ws.zb[ZB_HZ]
    g3 = ws.vb[VB_G3]
    rhs = ws.vb[VB_RHS]
    inv_h = 1.0 / h
    for i in range(n):
        for k in range(NUC):
            q = i * NUC + k
            g3[q] = hz[i, k]
            rhs[q] = -zeta * rz[i, k] - (hz[i, k] - rz[i, k]) * inv_h

    # GMRES on the [u, mu_c] block, warm-started from the last dU/dt
    gmres_residual, m = _gmres(t1, T1, p, h, zeta, kmax, newton, st, ws)
    stats[STAT_GMRES_RESIDUAL] = gmres_residual
    stats[STAT_ITERATIONS] = m
    du = ws.vb[VB_DU]

    # the whole step: z from dU (+ bound rows), x and lam by one sweep
    dz = ws.zb[ZB_DZ]
    _stage_direction(du, ws.bidx, ws.bb, True, dz)
    _shifted_sweep(t1, T1, p, h, zeta, st.z, dz, ws)

    # a continuation step is scaled as a whole; a Newton step is cut per entry
    s = 1.0 if newton else _whole_step_fraction(st.z, dz, tau, sampling_time)
    stats[STAT_STEP_FRACTION] = s
    a = s * sampling_time

    # candidate solution
    zn = ws.zb[ZB_ZN]
    xn = ws.xb[XB_XN]
    ln = ws.lb[LB_LN]
    xt = ws.xb[XB_XT]
    lt = ws.lb[LB_LT]
    _shifted(st.z, a, dz, zn)
    for j in range(NX):
        xn[0, j] = x0[j]
    for i in range(1, n + 1):
        for j in range(NX):
            xn[i, j] = xs[i, j] + a * (xt[i, j] - xs[i, j]) * inv_h
    for i in range(n):
        for j in range(NX):
            ln[i, j] = st.lam[i, j] + a * (lt[i, j] - st.lam[i, j]) * inv_h
    max_abs = cfg[CFG_MAX_ABS]
    status = _check_candidate(zn, max_abs)
    if status == STATUS_OK:
        status = _check_candidate(xn, max_abs)
    if status == STATUS_OK:
        status = _check_candidate(ln, max_abs)
    if status != STATUS_OK:
        stats[STAT_STATUS] = status
        return status
    if newton:
        s = _limit_bound_entries(st.z, zn, tau)
        stats[STAT_STEP_FRACTION] = s
    clipped = _safeguard_bounds(
        zn,
        cfg[CFG_MIN_DUMMY],
        cfg[CFG_PROJECT] != 0.0,
        cfg[CFG_DUMMY_WEIGHT],
        cfg[CFG_PROJECT_INPUTS] != 0.0,
    )
    vmin, mmin = _min_bounds(zn)
    stats[STAT_MIN_DUMMY] = vmin
    stats[STAT_MIN_MULTIPLIER] = mmin
    if not (vmin > 0.0 and mmin > 0.0):
        stats[STAT_STATUS] = STATUS_WRONG_BRANCH
        return STATUS_WRONG_BRANCH

    # commit
    for i in range(n):
        for k in range(NZ):
            st.z[i, k] = zn[i, k]
    for i in range(n + 1):
        for j in range(NX):
            st.x[i, j] = xn[i, j]
    for i in range(n):
        for j in range(NX):
            st.lam[i, j] = ln[i, j]
    for q in range(dim):
        st.du[q] = 0.0 if newton else du[q]
    status = STATUS_STEP_LIMITED if (s < 1.0 or clipped) else STATUS_OK
    stats[STAT_STATUS] = status

    if cfg[CFG_CHECK_AFTER] != 0.0:
        # ||F|| at the predicted next point: (t + Ts, x0 + Ts f(x0, u0_new), T(t + Ts))
        dynamics(t, x0, st.z[0, 0:NU], p, fbuf)
        for i in range(n + 1):
            for j in range(NX):
                xs[i, j] = st.x[i, j]
        for j in range(NX):
            xs[0, j] = x0[j] + sampling_time * fbuf[j]
        T_next = horizon_length(elapsed + sampling_time, horizon, alpha)
        stats[STAT_RESIDUAL_AFTER] = _residuals(
            t + sampling_time, T_next, st.z, xs, st.lam, p, rz, rf, rl, fbuf, hxbuf, ws.sb
        )
    return status


@njit(**_INTERNAL)
def rollout(t, elapsed, x0, p, cfg, st, ws):
    """States and costates consistent with st.z (AutoGenU's init_x_lmd), in place."""
    T = horizon_length(elapsed, cfg[CFG_HORIZON], cfg[CFG_ALPHA])
    _sweep(
        t,
        T,
        x0,
        st.z,
        p,
        ws.lb[LB_RF],
        ws.lb[LB_RL],
        0.0,
        st.x,
        st.lam,
        ws.zb[ZB_HZ],
        ws.nb[NB_F],
        ws.nb[NB_HX],
        ws.sb,
    )


@njit(**_INTERNAL)
def predict(t, elapsed, x0, p, cfg, st, ws, out):
    """States (N+1, NX) simulated from x0 along the current inputs into out; returns T."""
    n = st.z.shape[0]
    T = horizon_length(elapsed, cfg[CFG_HORIZON], cfg[CFG_ALPHA])
    dt = T / n
    fbuf = ws.nb[NB_F]
    for j in range(NX):
        out[0, j] = x0[j]
    for i in range(n):
        dynamics(t + i * dt, out[i], st.z[i, 0:NU], p, fbuf)
        for j in range(NX):
            out[i + 1, j] = out[i, j] + dt * fbuf[j]
    return T


@njit(**_INTERNAL)
def evaluate_residual(t, elapsed, x0, p, cfg, st, ws, out):
    """The full F = [rz (N*NZ), rf (N*NX), rl (N*NX)] into out; returns ||F||."""
    n = st.z.shape[0]
    rz = ws.zb[ZB_RZ]
    rf = ws.lb[LB_RF]
    rl = ws.lb[LB_RL]
    T = horizon_length(elapsed, cfg[CFG_HORIZON], cfg[CFG_ALPHA])
    residual = _current_residuals(t, T, x0, p, st, ws)
    q = 0
    for i in range(n):
        for k in range(NZ):
            out[q] = rz[i, k]
            q += 1
    for i in range(n):
        for j in range(NX):
            out[q] = rf[i, j]
            q += 1
    for i in range(n):
        for j in range(NX):
            out[q] = rl[i, j]
            q += 1
    return residual


# ----------------------------------------------------------------- entry points
#: returned by run_step (never a SolverStatus) when x0 or p holds NaN or inf
INVALID_STATE = -1
INVALID_PARAMS = -2


@njit(**_INTERNAL)
def _views(a):
    """(cfg, st, ws, stats) of the arrays a: cfg, MSState's, MSWorkspace's, stats
    (see MultipleShootingCore._arrays)."""
    st = MSState(a[1], a[2], a[3], a[4])
    ws = MSWorkspace(a[5], a[6], a[7], a[8], a[9], a[10], a[11], a[12], a[13], a[14], a[15], a[16])
    return a[0], st, ws, a[17]


@njit(cache=True, error_model="numpy")
def workspace_views(*a):
    """(cfg, st, ws, stats) as the kernels see them (for the Python side's layout check)."""
    return _views(a)


# The run_* entry points release the GIL (nogil): the controllers of one control
# step may run them on several threads (ccmpc.sim.command_pool).


@njit(cache=True, error_model="numpy", nogil=True)
def run_step(t, elapsed, x0, p, sampling_time, zeta, newton, kmax, check, *a):
    """continuation_step on the arrays a. With ``check`` x0 and p are checked first:
    INVALID_STATE / INVALID_PARAMS, nothing touched, if one holds NaN or inf."""
    if check:
        for j in range(x0.shape[0]):
            if not math.isfinite(x0[j]):
                return INVALID_STATE
        for j in range(p.shape[0]):
            if not math.isfinite(p[j]):
                return INVALID_PARAMS
    cfg, st, ws, stats = _views(borrowed(a))
    return continuation_step(
        t, elapsed, x0, p, sampling_time, zeta, newton, kmax, cfg, st, ws, stats
    )


@njit(cache=True, error_model="numpy", nogil=True)
def run_rollout(t, elapsed, x0, p, *a):
    """rollout on the arrays a."""
    cfg, st, ws, _ = _views(borrowed(a))
    rollout(t, elapsed, x0, p, cfg, st, ws)


@njit(cache=True, error_model="numpy", nogil=True)
def run_predict(t, elapsed, x0, p, out, *a):
    """predict on the arrays a."""
    cfg, st, ws, _ = _views(borrowed(a))
    return predict(t, elapsed, x0, p, cfg, st, ws, out)


@njit(cache=True, error_model="numpy", nogil=True)
def run_residual(t, elapsed, x0, p, out, *a):
    """evaluate_residual on the arrays a."""
    cfg, st, ws, _ = _views(borrowed(a))
    return evaluate_residual(t, elapsed, x0, p, cfg, st, ws, out)
