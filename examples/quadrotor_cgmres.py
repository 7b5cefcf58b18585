"""C/GMRES on an OCP of your own: a quadrotor tracks a moving circle.

The tutorial ``docs/tutorials/solver-on-your-ocp.md`` walks through this file.

The model is a point-mass quadrotor commanded by its collective thrust T (N) and
its roll and pitch angles (rad), yaw held at zero, with linear drag. Its mass m
(kg), its drag coefficient k (1/s) and the radius of the reference circle (m)
are run-time parameters of the OCP: they can change at every update without
generating new code. The reference moves with time (the OCP's time symbol), so
the solver sees the future of the reference over its horizon.

The closed loop: the plant is the same model integrated by RK4 with the input
held for one sampling period; at t = 4 s the quadrotor picks up a payload (the
true mass goes from 1.0 to 1.3 kg) and the controller's mass parameter is told
so at the same instant.

Usage::

    python examples/quadrotor_cgmres.py                      # one closed loop, a figure
    python examples/quadrotor_cgmres.py --compare            # four solver variants
    python examples/quadrotor_cgmres.py --kmax 10 --zeta 50  # try other settings
    python examples/quadrotor_cgmres.py --quick              # 6 s (a smoke test)

Prints one line per run (tracking error, bounds, residual, time per update) and
writes into ``--out`` (default ``runs/quadrotor-cgmres``) ``summary.json`` (one
entry per run) and, without ``--compare``, the figure ``quadrotor_cgmres.png``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import sympy as sp

import ccmpc

GRAVITY = 9.81  # m/s^2
HEIGHT = 1.5  # m, height of the reference circle
OMEGA = 0.8  # rad/s, angular rate of the reference along the circle
THRUST_BOUNDS = (2.0, 25.0)  # N
TILT_BOUND = 0.5  # rad, roll and pitch
PAYLOAD_TIME = 4.0  # s
MASS, MASS_WITH_PAYLOAD = 1.0, 1.3  # kg
DRAG = 0.3  # 1/s
RADIUS = 1.0  # m


def problem(bound_method: str = "dummy") -> ccmpc.OCP:
    """The tracking OCP (states p, v; inputs T, roll, pitch; parameters m, k, radius).

    Args:
        bound_method: ``"dummy"`` (AutoGenU's dummy inputs) or ``"fb"``
            (Fischer-Burmeister rows) for the input bounds.
    """
    px, py, pz, vx, vy, vz = sp.symbols("px py pz vx vy vz")
    thrust, roll, pitch = sp.symbols("thrust roll pitch")
    mass, drag, radius = sp.symbols("mass drag radius")
    t = sp.Symbol("t")

    a = thrust / mass
    dynamics = [
        vx,
        vy,
        vz,
        a * sp.cos(roll) * sp.sin(pitch) - drag * vx,
        -a * sp.sin(roll) - drag * vy,
        a * sp.cos(roll) * sp.cos(pitch) - GRAVITY - drag * vz,
    ]
    # the reference: a circle of the given radius at HEIGHT, flown at OMEGA
    p_ref = [radius * sp.cos(OMEGA * t), radius * sp.sin(OMEGA * t), sp.Float(HEIGHT)]
    v_ref = [sp.diff(e, t) for e in p_ref]
    e_p = [p - r for p, r in zip((px, py, pz), p_ref, strict=True)]
    e_v = [v - r for v, r in zip((vx, vy, vz), v_ref, strict=True)]
    tracking = sum(10 * e**2 for e in e_p) + sum(1 * e**2 for e in e_v)
    effort = 0.1 * (thrust - mass * GRAVITY) ** 2 + 5 * (roll**2 + pitch**2)
    return ccmpc.OCP(
        state=[px, py, pz, vx, vy, vz],
        input=[thrust, roll, pitch],
        params=[mass, drag, radius],
        dynamics=dynamics,
        stage_cost=(tracking + effort) / 2,
        terminal_cost=tracking / 2,
        time=t,
        input_bounds=[THRUST_BOUNDS, (-TILT_BOUND, TILT_BOUND), (-TILT_BOUND, TILT_BOUND)],
        bound_method=bound_method,
        name=f"quadrotor_circle_{bound_method}",
    )


def plant(x: np.ndarray, u: np.ndarray, mass: float) -> np.ndarray:
    """dx/dt of the true quadrotor (the OCP's dynamics in NumPy)."""
    thrust, roll, pitch = u
    a = thrust / mass
    v = x[3:]
    return np.concatenate(
        [
            v,
            [
                a * np.cos(roll) * np.sin(pitch) - DRAG * v[0],
                -a * np.sin(roll) - DRAG * v[1],
                a * np.cos(roll) * np.cos(pitch) - GRAVITY - DRAG * v[2],
            ],
        ]
    )


def rk4(x: np.ndarray, u: np.ndarray, mass: float, dt: float) -> np.ndarray:
    """One RK4 step of the plant with the input held (dt in s)."""
    k1 = plant(x, u, mass)
    k2 = plant(x + 0.5 * dt * k1, u, mass)
    k3 = plant(x + 0.5 * dt * k2, u, mass)
    k4 = plant(x + dt * k3, u, mass)
    return x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def reference(t: np.ndarray, radius: float = RADIUS) -> np.ndarray:
    """(K, 3) reference positions (m) at the times t (s)."""
    t = np.asarray(t, dtype=float)
    return np.stack(
        [radius * np.cos(OMEGA * t), radius * np.sin(OMEGA * t), np.full_like(t, HEIGHT)], axis=-1
    )


@dataclass(frozen=True)
class Loop:
    """One closed loop's histories: t (K+1,) s, x (K+1, 6), u (K, 3), residual (K,),
    update_ms (K,) wall-clock time of each update, statuses: SolverStatus name -> steps."""

    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    residual: np.ndarray
    update_ms: np.ndarray
    statuses: dict


def closed_loop(solver: ccmpc.CGMRES, duration: float) -> Loop:
    """Fly the circle for ``duration`` s from hover at the origin's height."""
    ts = solver.sampling_time
    n = round(duration / ts)
    x = np.array([RADIUS, 0.0, HEIGHT - 0.5, 0.0, 0.0, 0.0])  # 0.5 m below the circle
    params = np.array([MASS, DRAG, RADIUS])
    solver.initialize(0.0, x, params, u_guess=[MASS * GRAVITY, 0.0, 0.0])
    solver.refine(0.0, x, params, iterations=20)  # converge the full horizon before t = 0
    xs, us, res, ms, statuses = [x], [], [], [], {}
    for k in range(n):
        t = k * ts
        mass = MASS_WITH_PAYLOAD if t >= PAYLOAD_TIME else MASS
        params[0] = mass  # the controller is told the new mass: a parameter, no new code
        start = time.perf_counter()
        u = solver.update(t, x, params)
        ms.append((time.perf_counter() - start) * 1e3)
        status = solver.last_step.status.name
        statuses[status] = statuses.get(status, 0) + 1
        res.append(solver.residual_norm)
        x = rk4(x, u, mass, ts)
        xs.append(x)
        us.append(u)
    t = ts * np.arange(n + 1)
    return Loop(t, np.array(xs), np.array(us), np.array(res), np.array(ms), statuses)


def make_solver(args: argparse.Namespace, shooting: str, bound_method: str) -> ccmpc.CGMRES:
    return ccmpc.CGMRES(
        problem(bound_method),
        horizon=args.horizon,
        steps=args.steps,
        sampling_time=args.sampling_time,
        zeta=args.zeta,
        kmax=args.kmax,
        alpha=0.0,  # the full horizon from the start (refine() converges it)
        shooting=shooting,
    )


def summary(loop: Loop) -> dict[str, float]:
    """Tracking error after the first 2 s (m), bound violation (N, rad), residual, timing."""
    settled = loop.t >= 2.0
    error = np.linalg.norm(loop.x[:, :3] - reference(loop.t), axis=1)[settled]
    lo = np.array([THRUST_BOUNDS[0], -TILT_BOUND, -TILT_BOUND])
    hi = np.array([THRUST_BOUNDS[1], TILT_BOUND, TILT_BOUND])
    violation = float(np.max(np.maximum(loop.u - hi, lo - loop.u).clip(min=0.0)))
    return {
        "rms_m": float(np.sqrt(np.mean(error**2))) if error.size else float("nan"),
        "max_error_m": float(error.max()) if error.size else float("nan"),
        "bound_violation": violation,
        "max_thrust_N": float(loop.u[:, 0].max()),
        "median_residual": float(np.median(loop.residual)),
        "median_update_ms": float(np.median(loop.update_ms[1:])),
        "p99_update_ms": float(np.percentile(loop.update_ms[1:], 99)),
    }


def print_row(label: str, s: dict[str, float], statuses: dict) -> None:
    print(
        f"{label:<22} RMS {s['rms_m']:.3f} m, max error {s['max_error_m']:.3f} m, "
        f"max thrust {s['max_thrust_N']:.2f} N, bound violation {s['bound_violation']:.1e}, "
        f"median ||F|| {s['median_residual']:.2e}, update median {s['median_update_ms']:.3f} ms "
        f"(p99 {s['p99_update_ms']:.3f} ms), steps {dict(sorted(statuses.items()))}"
    )


def plot(loop: Loop, out: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(11, 6.5))
    grid = fig.add_gridspec(3, 2, width_ratios=(1, 1.4))
    ax = fig.add_subplot(grid[:, 0])
    ref = reference(np.linspace(0, 2 * np.pi / OMEGA, 200))
    ax.plot(ref[:, 0], ref[:, 1], "k--", lw=0.8, label="reference circle")
    ax.plot(loop.x[:, 0], loop.x[:, 1], color="tab:blue", label="quadrotor")
    ax.plot(*loop.x[0, :2], "o", color="tab:blue", label="start")
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.legend(loc="upper right", fontsize=8)
    ax.set_title("path seen from above")

    ax = fig.add_subplot(grid[0, 1])
    ax.plot(loop.t, loop.x[:, 2], color="tab:blue", label="height")
    ax.axhline(HEIGHT, color="k", ls="--", lw=0.8, label="reference")
    ax.axvline(PAYLOAD_TIME, color="tab:gray", ls=":", lw=1, label="payload picked up")
    ax.set_ylabel("z [m]")
    ax.legend(loc="lower right", fontsize=8)

    ax = fig.add_subplot(grid[1, 1])
    t_u = loop.t[:-1]
    ax.plot(t_u, loop.u[:, 0], color="tab:red", label="thrust [N]")
    ax.plot(t_u, 10 * loop.u[:, 1], color="tab:green", label="10 x roll [rad]")
    ax.plot(t_u, 10 * loop.u[:, 2], color="tab:purple", label="10 x pitch [rad]")
    ax.axhline(10 * TILT_BOUND, color="k", ls=":", lw=0.8)
    ax.axhline(-10 * TILT_BOUND, color="k", ls=":", lw=0.8)
    ax.axvline(PAYLOAD_TIME, color="tab:gray", ls=":", lw=1)
    ax.set_ylabel("inputs")
    ax.legend(loc="lower right", fontsize=8, ncol=3)

    ax = fig.add_subplot(grid[2, 1])
    ax.semilogy(t_u, np.maximum(loop.residual, 1e-12), color="tab:orange")
    ax.axvline(PAYLOAD_TIME, color="tab:gray", ls=":", lw=1)
    ax.set_ylabel("||F||")
    ax.set_xlabel("time [s]")
    fig.suptitle(title)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=100)
    plt.close(fig)


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description="C/GMRES on a quadrotor circle-tracking OCP")
    p.add_argument("--duration", type=float, default=12.0, help="simulated time, s")
    p.add_argument("--horizon", type=float, default=1.0, help="horizon T, s")
    p.add_argument("--steps", type=int, default=50, help="stages N over the horizon")
    p.add_argument("--sampling-time", type=float, default=0.01, help="Ts, s")
    p.add_argument("--zeta", type=float, default=100.0, help="residual decay rate, 1/s")
    p.add_argument("--kmax", type=int, default=30, help="GMRES iterations per update")
    p.add_argument("--shooting", choices=("single", "multiple"), default="single")
    p.add_argument("--bounds", choices=("dummy", "fb"), default="dummy", help="bound method")
    p.add_argument("--compare", action="store_true", help="run the four solver variants")
    p.add_argument("--quick", action="store_true", help="6 s instead of 12 (past the payload)")
    p.add_argument("--out", default="runs/quadrotor-cgmres", help="output folder")
    return p


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    if args.quick:
        args.duration = min(args.duration, 6.0)
    if not args.duration > 0:
        print("error: --duration must be positive", file=sys.stderr)
        return 2
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    variants = (
        [(s, b) for s in ("single", "multiple") for b in ("dummy", "fb")]
        if args.compare
        else [(args.shooting, args.bounds)]
    )
    runs = []
    try:
        for shooting, bounds in variants:
            solver = make_solver(args, shooting, bounds)
            if not args.compare:
                print(f"solver: {solver!r}")
            loop = closed_loop(solver, args.duration)
            row = summary(loop)
            print_row(f"{shooting} / {bounds}", row, loop.statuses)
            runs.append({"shooting": shooting, "bounds": bounds, **row, "steps": loop.statuses})
        (out / "summary.json").write_text(json.dumps(runs, indent=2) + "\n")
        if not args.compare:
            title = (
                f"Quadrotor on a circle, C/GMRES ({args.shooting} shooting, {args.bounds} "
                f"bounds, T = {args.horizon:g} s, N = {args.steps}, zeta = {args.zeta:g}, "
                f"kmax = {args.kmax})"
            )
            plot(loop, out / "quadrotor_cgmres.png", title)
            print(f"figure: {out / 'quadrotor_cgmres.png'}")
        print(f"summary: {out / 'summary.json'}")
    except ccmpc.CcmpcError as exc:  # a bad setting or a refused step: one line
        print(f"error: {exc}", file=sys.stderr)
        return 2 if not isinstance(exc, ccmpc.SolverError) else 3
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
