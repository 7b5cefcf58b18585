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
and the optimality residual ``F[i] = H_z(x[i], z[i], lam[i+1])`` with
``z = [u, v, mu]`` per stage. F is (1/dt times) the exact gradient of the
discretised cost, so F = 0 is the exact optimality condition of the discrete
problem.
"""

import math

import numpy as np
from numba import njit

from ccmpc.ocp.gmres import (
    BREAKDOWN_TOL,
    arnoldi_orthogonalize,
    givens_update,
    gmres_solution_update,
)

# ccmpc:kernels-begin
NX = 1  # number of states
NU = 1  # number of inputs
NZ = 1  # size of one stage's decision vector [u, v, mu]
NB = 0  # number of bounded inputs


@njit(cache=True)
def dynamics(t, x, u, p, out):
    raise NotImplementedError


@njit(cache=True)
def stage_gradients(t, x, z, lam, p, hx, hz):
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


# ccmpc:kernels-end

STATUS_OK = 0
STATUS_NONFINITE_RESIDUAL = 1
STATUS_RESIDUAL_TOO_LARGE = 2
STATUS_NONFINITE_SOLUTION = 3
STATUS_SOLUTION_TOO_LARGE = 4


@njit(cache=True, error_model="numpy")
def horizon_length(elapsed, horizon, alpha):
    """T(t) = T_f (1 - exp(-alpha (t - t0))) if alpha > 0, else T_f."""
    if alpha > 0.0:
        return horizon * (1.0 - math.exp(-alpha * elapsed))
    return horizon


@njit(cache=True, error_model="numpy")
def forward_states(t, T, x0, z, p, n_steps, states, fbuf):
    """Explicit-Euler prediction of the states over the horizon into states."""
    dt = T / n_steps
    for j in range(NX):
        states[0, j] = x0[j]
    for i in range(n_steps):
        dynamics(t + i * dt, states[i], z[i * NZ : i * NZ + NU], p, fbuf)
        for j in range(NX):
            states[i + 1, j] = states[i, j] + dt * fbuf[j]


@njit(cache=True, error_model="numpy")
def optimality_residual(t, T, x0, z, p, n_steps, states, lam, fbuf, hxbuf, F):
    """F(z, x0, t): forward states, backward costates, stage-wise H_z."""
    forward_states(t, T, x0, z, p, n_steps, states, fbuf)
    dt = T / n_steps
    terminal_gradient(t + T, states[n_steps], p, lam)
    for i in range(n_steps - 1, -1, -1):
        stage_gradients(
            t + i * dt, states[i], z[i * NZ : (i + 1) * NZ], lam, p, hxbuf, F[i * NZ : (i + 1) * NZ]
        )
        for j in range(NX):
            lam[j] += dt * hxbuf[j]


@njit(cache=True, error_model="numpy")
def _norm(v):
    s = 0.0
    for i in range(v.shape[0]):
        s += v[i] * v[i]
    return math.sqrt(s)


@njit(cache=True, error_model="numpy")
def _clip_dummies(z, n_steps, min_dummy):
    """Keep every dummy input v >= min_dummy (AutoGenU's ``min_dummy``).

    v = 0 is the singular point of the dummy-input construction (mu = w / 2v);
    a continuation step that carries v through zero lands on the negative root
    with a negative multiplier and an indefinite Hessian, from which the
    continuation does not recover. Clipping keeps it on the interior branch.
    """
    if min_dummy <= 0.0:
        return
    for i in range(n_steps):
        for j in range(NB):
            q = i * NZ + NU + j
            if z[q] < min_dummy:
                z[q] = min_dummy


@njit(cache=True, error_model="numpy")
def _residual_and_rhs(
    t,
    elapsed,
    x,
    p,
    z,
    n_steps,
    horizon,
    alpha,
    zeta,
    h,
    newton,
    max_residual,
    work,
    states,
    lam,
    fbuf,
    hxbuf,
    xdot,
    xh,
):
    """F0 = F(z, x, t) into work[0], the base point of the products into work[1] and the
    right-hand side -zeta F0 - (F(z, x + h f, t + h) - F0) / h into work[4].

    With ``newton`` the step is a Newton-GMRES step on F(U, x, t) = 0 at fixed
    (t, x): no drift term and the products are taken at (x, t).

    Returns:
        (status, ||F0||, time of the products, horizon at that time).
    """
    dim = n_steps * NZ
    F0 = work[0]
    Fxt = work[1]
    rhs = work[4]
    T = horizon_length(elapsed, horizon, alpha)
    dt_shift = 0.0 if newton else h
    Th = horizon_length(elapsed + dt_shift, horizon, alpha)
    dynamics(t, x, z[0:NU], p, xdot)
    for j in range(NX):
        xh[j] = x[j] + dt_shift * xdot[j]
    optimality_residual(t, T, x, z, p, n_steps, states, lam, fbuf, hxbuf, F0)
    residual = _norm(F0)
    if not math.isfinite(residual):
        return STATUS_NONFINITE_RESIDUAL, residual, t, Th
    if residual > max_residual:
        return STATUS_RESIDUAL_TOO_LARGE, residual, t, Th
    if newton:
        for i in range(dim):
            Fxt[i] = F0[i]
    else:
        optimality_residual(t + h, Th, xh, z, p, n_steps, states, lam, fbuf, hxbuf, Fxt)
    inv_h = 1.0 / h
    for i in range(dim):
        rhs[i] = -zeta * F0[i] - (Fxt[i] - F0[i]) * inv_h
    return STATUS_OK, residual, t + dt_shift, Th


@njit(cache=True, error_model="numpy")
def _commit(z, dz, dz_new, ztmp, n_steps, sampling_time, max_abs, min_dummy):
    """z += Ts dz_new and dz = dz_new, unless the result is not finite or too large."""
    dim = n_steps * NZ
    for i in range(dim):
        zi = z[i] + sampling_time * dz_new[i]
        if not math.isfinite(zi):
            return STATUS_NONFINITE_SOLUTION
        if abs(zi) > max_abs:
            return STATUS_SOLUTION_TOO_LARGE
        ztmp[i] = zi
    for i in range(dim):
        z[i] = ztmp[i]
        dz[i] = dz_new[i]
    _clip_dummies(z, n_steps, min_dummy)
    return STATUS_OK


@njit(cache=True, error_model="numpy")
def continuation_step(
    t,
    elapsed,
    x,
    p,
    z,
    dz,
    n_steps,
    horizon,
    alpha,
    sampling_time,
    zeta,
    h,
    kmax,
    max_residual,
    max_abs,
    min_dummy,
    newton,
    work,
    states,
    lam,
    fbuf,
    hxbuf,
    xdot,
    xh,
    basis,
    hess,
    cos_,
    sin_,
    g,
    y,
):
    """One C/GMRES step: dz from dF/dt = -zeta F by forward-difference GMRES.

    ``work`` is a (6, N*NZ) scratch array. On success z <- z + Ts dz and dz is
    kept as the next warm start; on failure z and dz are left unchanged.

    Returns:
        (status, ||F(z, x, t)|| before the step, GMRES residual estimate).
    """
    dim = n_steps * NZ
    Fxt = work[1]
    Fw = work[2]
    ztmp = work[3]
    rhs = work[4]
    dz_new = work[5]
    status, residual, t, Th = _residual_and_rhs(
        t,
        elapsed,
        x,
        p,
        z,
        n_steps,
        horizon,
        alpha,
        zeta,
        h,
        newton,
        max_residual,
        work,
        states,
        lam,
        fbuf,
        hxbuf,
        xdot,
        xh,
    )
    if status != STATUS_OK:
        return status, residual, 0.0
    inv_h = 1.0 / h
    for i in range(dim):
        dz_new[i] = dz[i]
        ztmp[i] = z[i] + h * dz[i]
    optimality_residual(t, Th, xh, ztmp, p, n_steps, states, lam, fbuf, hxbuf, Fw)
    for i in range(dim):
        Fw[i] = rhs[i] - (Fw[i] - Fxt[i]) * inv_h
    beta = _norm(Fw)
    gmres_residual = beta
    if beta > 0.0 and math.isfinite(beta):
        inv_beta = 1.0 / beta
        for i in range(dim):
            basis[0, i] = Fw[i] * inv_beta
        for k in range(g.shape[0]):
            g[k] = 0.0
        g[0] = beta
        m = 0
        for k in range(kmax):
            for i in range(dim):
                ztmp[i] = z[i] + h * basis[k, i]
            optimality_residual(t, Th, xh, ztmp, p, n_steps, states, lam, fbuf, hxbuf, Fw)
            for i in range(dim):
                Fw[i] = (Fw[i] - Fxt[i]) * inv_h
            h_next = arnoldi_orthogonalize(basis, hess, k, Fw)
            gmres_residual = givens_update(hess, cos_, sin_, g, k)
            m = k + 1
            if h_next <= BREAKDOWN_TOL:
                break
        gmres_solution_update(hess, g, basis, m, dz_new, y)
    status = _commit(z, dz, dz_new, ztmp, n_steps, sampling_time, max_abs, min_dummy)
    return status, residual, gmres_residual


@njit(cache=True, error_model="numpy")
def _bound_terms(z, n_steps, bder, bbuf):
    """Per stage and bound: (dC/du, dC/dv, dHv/dv, dHv/dmu) into bder[0:4, i*NB + j]."""
    for i in range(n_steps):
        bound_row_derivatives(z[i * NZ : (i + 1) * NZ], bbuf)
        for r in range(4):
            for j in range(NB):
                bder[r, i * NB + j] = bbuf[r, j]


@njit(cache=True, error_model="numpy")
def continuation_step_condensed(
    t,
    elapsed,
    x,
    p,
    z,
    dz,
    bidx,
    n_steps,
    horizon,
    alpha,
    sampling_time,
    zeta,
    h,
    kmax,
    max_residual,
    max_abs,
    min_dummy,
    newton,
    work,
    rwork,
    bder,
    bbuf,
    states,
    lam,
    fbuf,
    hxbuf,
    xdot,
    xh,
    basis,
    hess,
    cos_,
    sin_,
    g,
    y,
):
    """One C/GMRES step with the dummy inputs and multipliers condensed out.

    The rows of F for v and mu are local to a stage, so (dv, dmu) follow from du:
    ``dv = (b_C - C_u du) / C_v`` and ``dmu = (b_v - Hv_v dv) / Hv_mu``.
    Substituting them leaves a GMRES system in du alone (N * NU unknowns),

        [J_uu + diag(C_u^2 Hv_v / (C_v Hv_mu))] du = b_u - C_u b_v / Hv_mu
                                                  + C_u Hv_v b_C / (C_v Hv_mu),

    whose extra diagonal is positive (2 mu / (4 v^2) C_u^2 for AutoGenU's rows):
    the saddle-point structure of [u, v, mu] that makes plain GMRES stall is gone.
    J_uu du is formed by forward differences as usual. Same return values as
    :func:`continuation_step`.
    """
    dim = n_steps * NZ
    rdim = n_steps * NU
    Fxt = work[1]
    Fw = work[2]
    ztmp = work[3]
    rhs = work[4]
    dz_new = work[5]
    rrhs = rwork[0]
    du = rwork[1]
    diag = rwork[2]
    status, residual, t, Th = _residual_and_rhs(
        t,
        elapsed,
        x,
        p,
        z,
        n_steps,
        horizon,
        alpha,
        zeta,
        h,
        newton,
        max_residual,
        work,
        states,
        lam,
        fbuf,
        hxbuf,
        xdot,
        xh,
    )
    if status != STATUS_OK:
        return status, residual, 0.0
    inv_h = 1.0 / h
    _bound_terms(z, n_steps, bder, bbuf)
    # reduced right-hand side, diagonal correction, warm start
    for i in range(n_steps):
        for k in range(NU):
            rrhs[i * NU + k] = rhs[i * NZ + k]
            diag[i * NU + k] = 0.0
            du[i * NU + k] = dz[i * NZ + k]
        for j in range(NB):
            k = bidx[j]
            cu = bder[0, i * NB + j]
            cv = bder[1, i * NB + j]
            hvv = bder[2, i * NB + j]
            hvmu = bder[3, i * NB + j]
            b_v = rhs[i * NZ + NU + j]
            b_c = rhs[i * NZ + NU + NB + j]
            rrhs[i * NU + k] += -cu * b_v / hvmu + cu * hvv * b_c / (cv * hvmu)
            diag[i * NU + k] += cu * cu * hvv / (cv * hvmu)
    # r0 = rrhs - A du
    for i in range(dim):
        ztmp[i] = z[i]
    for i in range(n_steps):
        for k in range(NU):
            ztmp[i * NZ + k] += h * du[i * NU + k]
    optimality_residual(t, Th, xh, ztmp, p, n_steps, states, lam, fbuf, hxbuf, Fw)
    r0 = rwork[3]
    for i in range(n_steps):
        for k in range(NU):
            q = i * NU + k
            r0[q] = rrhs[q] - ((Fw[i * NZ + k] - Fxt[i * NZ + k]) * inv_h + diag[q] * du[q])
    beta = _norm(r0)
    gmres_residual = beta
    if beta > 0.0 and math.isfinite(beta):
        inv_beta = 1.0 / beta
        for q in range(rdim):
            basis[0, q] = r0[q] * inv_beta
        for k in range(g.shape[0]):
            g[k] = 0.0
        g[0] = beta
        m = 0
        w = rwork[4]
        for it in range(kmax):
            for i in range(dim):
                ztmp[i] = z[i]
            for i in range(n_steps):
                for k in range(NU):
                    ztmp[i * NZ + k] += h * basis[it, i * NU + k]
            optimality_residual(t, Th, xh, ztmp, p, n_steps, states, lam, fbuf, hxbuf, Fw)
            for i in range(n_steps):
                for k in range(NU):
                    q = i * NU + k
                    w[q] = (Fw[i * NZ + k] - Fxt[i * NZ + k]) * inv_h + diag[q] * basis[it, q]
            h_next = arnoldi_orthogonalize(basis[:, :rdim], hess, it, w)
            gmres_residual = givens_update(hess, cos_, sin_, g, it)
            m = it + 1
            if h_next <= BREAKDOWN_TOL:
                break
        gmres_solution_update(hess, g, basis[:, :rdim], m, du, y)
    # recover the full update
    for i in range(n_steps):
        for k in range(NU):
            dz_new[i * NZ + k] = du[i * NU + k]
        for j in range(NB):
            k = bidx[j]
            cu = bder[0, i * NB + j]
            cv = bder[1, i * NB + j]
            hvv = bder[2, i * NB + j]
            hvmu = bder[3, i * NB + j]
            b_v = rhs[i * NZ + NU + j]
            b_c = rhs[i * NZ + NU + NB + j]
            dv = (b_c - cu * du[i * NU + k]) / cv
            dz_new[i * NZ + NU + j] = dv
            dz_new[i * NZ + NU + NB + j] = (b_v - hvv * dv) / hvmu
    status = _commit(z, dz, dz_new, ztmp, n_steps, sampling_time, max_abs, min_dummy)
    return status, residual, gmres_residual


@njit(cache=True, error_model="numpy")
def zero_horizon_residual(t, x, zs, p, lam, hxbuf, out):
    """Residual of the zero-horizon problem: H_z(x, z, phi_x(x)) at one stage."""
    terminal_gradient(t, x, p, lam)
    stage_gradients(t, x, zs, lam, p, hxbuf, out)


@njit(cache=True, error_model="numpy")
def zero_horizon_newton(t, x, zs, p, h, tol, max_iter, lam, hxbuf, basis, hess, cos_, sin_, g, y):
    """Newton-GMRES (forward-difference products) on the zero-horizon problem.

    Solves H_z(x, z, phi_x(x)) = 0 for one stage's z in place.

    Returns:
        (final residual norm, Newton iterations used).
    """
    F = np.zeros(NZ)
    Fp = np.zeros(NZ)
    zt = np.zeros(NZ)
    step = np.zeros(NZ)
    zero_horizon_residual(t, x, zs, p, lam, hxbuf, F)
    residual = _norm(F)
    it = 0
    while it < max_iter and residual > tol and math.isfinite(residual):
        it += 1
        beta = residual
        for i in range(NZ):
            basis[0, i] = -F[i] / beta
            step[i] = 0.0
        for k in range(g.shape[0]):
            g[k] = 0.0
        g[0] = beta
        m = 0
        for k in range(NZ):
            for i in range(NZ):
                zt[i] = zs[i] + h * basis[k, i]
            zero_horizon_residual(t, x, zt, p, lam, hxbuf, Fp)
            for i in range(NZ):
                Fp[i] = (Fp[i] - F[i]) / h
            h_next = arnoldi_orthogonalize(basis, hess, k, Fp)
            givens_update(hess, cos_, sin_, g, k)
            m = k + 1
            if h_next <= BREAKDOWN_TOL:
                break
        gmres_solution_update(hess, g, basis, m, step, y)
        for i in range(NZ):
            zs[i] += step[i]
        zero_horizon_residual(t, x, zs, p, lam, hxbuf, F)
        residual = _norm(F)
    return residual, it


@njit(cache=True, error_model="numpy")
def evaluate_residual(t, elapsed, x, p, z, n_steps, horizon, alpha, states, lam, fbuf, hxbuf, F):
    """||F(z, x, t)|| for the current horizon; F is written into F."""
    T = horizon_length(elapsed, horizon, alpha)
    optimality_residual(t, T, x, z, p, n_steps, states, lam, fbuf, hxbuf, F)
    return _norm(F)


@njit(cache=True, error_model="numpy")
def predict(t, elapsed, x, p, z, n_steps, horizon, alpha, states, fbuf):
    """Predicted states (N+1, NX) along the current input sequence; returns T."""
    T = horizon_length(elapsed, horizon, alpha)
    forward_states(t, T, x, z, p, n_steps, states, fbuf)
    return T
