"""Cart-pole swing-up demo: a short table and a figure (``ccmpc demo cartpole``).

Usage::

    ccmpc demo cartpole [--out cartpole.png] [--duration 10]
    python examples/cartpole.py [--out cartpole.png] [--duration 10]

Prints the solver settings, the swing-up result and the time per update, and
saves a figure of the angle, the cart position, the force and the optimality
residual.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np


def main(argv: list[str] | None = None, prog: str | None = None) -> int:
    """Run the demo; returns the exit status (2 for bad arguments)."""
    parser = argparse.ArgumentParser(prog=prog, description="Cart-pole swing-up with C/GMRES")
    parser.add_argument("--out", default="cartpole.png", help="figure file (PNG)")
    parser.add_argument("--duration", type=float, default=None, help="simulated time, s")
    args = parser.parse_args(argv)
    if args.duration is not None and not args.duration > 0:
        print("error: --duration must be positive", file=sys.stderr)
        return 2

    from ccmpc.examples import cartpole, solver_for
    from ccmpc.ocp.closed_loop import simulate

    s = cartpole.SETTINGS
    duration = args.duration if args.duration is not None else s.duration
    solver = solver_for(cartpole.problem(), s)
    print(f"solver: {solver!r}")
    result = simulate(solver, np.zeros(4), duration, u_guess=[s.u_guess])
    rows = _summary(result, duration)
    width = max(len(k) for k, _ in rows)
    for key, value in rows:
        print(f"  {key:<{width}}  {value}")
    out = Path(args.out)
    _save_figure(result, s, out)
    print(f"figure: {out}")
    return 0


def _summary(result, duration: float) -> list[tuple[str, str]]:
    """The demo's printed rows: the swing-up's outcome and the time per update."""
    ms = result.update_time[1:] * 1e3  # the first call may still load machine code
    late = result.t >= min(5.0, 0.5 * duration)
    err = np.abs(result.x[late, 1] - np.pi).max()
    return [
        ("simulated time", f"{duration:.1f} s ({ms.size + 1} updates)"),
        ("max |theta - pi| after 5 s", f"{err:.4f} rad"),
        ("final cart position", f"{result.x[-1, 0]:+.4f} m"),
        ("max |u|", f"{np.abs(result.u).max():.3f} N (bound 15 N)"),
        ("final ||F||", f"{result.residual[-1]:.2e}"),
        ("time per update", f"median {np.median(ms):.3f} ms, p99 {np.percentile(ms, 99):.3f} ms"),
    ]


def _save_figure(result, s, out: Path) -> None:
    """Angle, cart position, force and residual over time, written atomically (drawn on
    a Figure of its own: the caller's matplotlib backend is left alone)."""
    from matplotlib.figure import Figure

    from ccmpc.files import atomic_path

    fig = Figure(figsize=(8, 9))
    axes = fig.subplots(4, 1, sharex=True)
    t = result.t
    axes[0].plot(t, result.x[:, 1], color="tab:blue")
    axes[0].axhline(np.pi, color="k", lw=0.8, ls="--", label="upright (pi)")
    axes[0].set_ylabel("theta [rad]")
    axes[0].legend(loc="lower right")
    axes[1].plot(t, result.x[:, 0], color="tab:green")
    axes[1].set_ylabel("cart y [m]")
    axes[2].plot(t[:-1], result.u[:, 0], color="tab:red")
    axes[2].axhline(15, color="k", lw=0.8, ls=":")
    axes[2].axhline(-15, color="k", lw=0.8, ls=":")
    axes[2].set_ylabel("force u [N]")
    axes[3].semilogy(t[:-1], np.maximum(result.residual, 1e-16), color="tab:purple")
    axes[3].set_ylabel("||F||")
    axes[3].set_xlabel("time [s]")
    fig.suptitle(
        f"Cart-pole swing-up, C/GMRES (N={s.steps}, kmax={s.kmax}, Ts={s.sampling_time * 1e3:g} ms)"
    )
    fig.tight_layout()
    with atomic_path(out) as tmp:
        fig.savefig(tmp, dpi=110)
