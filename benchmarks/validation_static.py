"""Static validation of the linearised chance constraint (cf. Zhu & Alonso-Mora 2019, Table I).

Usage::

    python benchmarks/validation_static.py [--samples 2000000]
                                           [--out benchmarks/results/validation_static.json]

For a Gaussian UAV position and a rotated ellipsoid (enlarged by the UAV
radius), the mean is placed where the linearised constraint of eq. 10 is
exactly tight (g = 0, found by bisection along a direction). There the
half-space bound of the collision probability equals delta by construction;
the true collision probability, Pr(p inside the enlarged ellipsoid), is
estimated by Monte Carlo sampling with its 95 % Wilson interval. The ratio
true / delta shows how conservative the linearisation is. The report records
the commit, the CPU model, the cores and the command line (:mod:`provenance`).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from scipy.stats import norm

from ccmpc.avoidance.chance import chance_constraint_obstacle
from ccmpc.files import atomic_write_json
from ccmpc.sweep.summary import wilson_interval
from ccmpc.world.obstacles import Ellipsoid
from provenance import default_out, describe, provenance, shown

CONFIGS = [
    (
        "sphere r=0.4, isotropic sigma=0.05",
        [0.4, 0.4, 0.4],
        [0, 0, 0],
        [0.05, 0.05, 0.05],
        [1, 0, 0],
    ),
    (
        "sphere r=0.4, isotropic sigma=0.15",
        [0.4, 0.4, 0.4],
        [0, 0, 0],
        [0.15, 0.15, 0.15],
        [1, 0, 0],
    ),
    (
        "ellipsoid (0.2,0.8,0.4) side-on, sigma=0.05",
        [0.2, 0.8, 0.4],
        [0, 0, 0],
        [0.05, 0.05, 0.05],
        [1, 0, 0],
    ),
    (
        "ellipsoid (0.2,0.8,0.4) end-on, sigma=0.05",
        [0.2, 0.8, 0.4],
        [0, 0, 0],
        [0.05, 0.05, 0.05],
        [0, 1, 0],
    ),
    (
        "ellipsoid tilted (pi/4,0,pi/4), sigma=0.05",
        [0.2, 0.8, 0.4],
        [np.pi / 4, 0, np.pi / 4],
        [0.05, 0.05, 0.05],
        [1, 1, 0],
    ),
    (
        "ellipsoid tilted, anisotropic sigma (0.15,0.03,0.03)",
        [0.2, 0.8, 0.4],
        [np.pi / 4, 0, np.pi / 4],
        [0.15, 0.03, 0.03],
        [1, 1, 0],
    ),
]
DELTAS = [1e-3, 3e-3, 1e-2, 3e-2, 1e-1]
RADIUS = 0.1


def tight_mean(ell, sigma, direction, delta):
    direction = np.asarray(direction, float) / np.linalg.norm(direction)
    lo, hi = 0.0, 20.0
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        g = chance_constraint_obstacle(
            ell.position(0) + mid * direction, sigma, ell, np.zeros((3, 3)), 0.0, RADIUS, delta
        )
        lo, hi = (mid, hi) if g < 0 else (lo, mid)
    return ell.position(0) + hi * direction


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=2_000_000)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--out", type=Path, default=default_out("validation_static"))
    args = parser.parse_args()
    origin = provenance()
    print(describe(origin), flush=True)
    rng = np.random.default_rng(args.seed)
    rows = []
    print(
        f"{'configuration':<52}{'delta':>8}{'half-space':>11}{'MC true':>10}"
        f"{'95 % interval':>22}{'true/delta':>11}"
    )
    for name, axes, euler, std, direction in CONFIGS:
        ell = Ellipsoid(np.zeros(3), np.zeros(3), axes, euler)
        sigma = np.diag(np.square(std))
        omega = ell.transform(RADIUS)
        for delta in DELTAS:
            mean = tight_mean(ell, sigma, direction, delta)
            pt = omega @ mean
            a = pt / np.linalg.norm(pt)
            s = np.sqrt(a @ omega @ sigma @ omega.T @ a)
            half_space = float(norm.cdf((1.0 - a @ pt) / s))  # analytic, equals delta
            inside = 0
            chunk = 500_000
            for start in range(0, args.samples, chunk):
                n = min(chunk, args.samples - start)
                x = rng.multivariate_normal(mean, sigma, size=n)
                inside += int(np.sum(np.linalg.norm(x @ omega.T, axis=1) <= 1.0))
            p = inside / args.samples
            lo, hi = wilson_interval(inside, args.samples)
            rows.append(
                {
                    "configuration": name,
                    "delta": delta,
                    "half_space": half_space,
                    "mc_probability": p,
                    "wilson95": [lo, hi],
                    "samples": args.samples,
                    "ratio": p / delta,
                }
            )
            print(
                f"{name:<52}{delta:>8.0e}{half_space:>11.2e}{p:>10.2e}"
                f"{f'[{lo:.1e}, {hi:.1e}]':>22}{p / delta:>11.3f}"
            )
    atomic_write_json(
        args.out,
        {"benchmark": "validation_static", "provenance": origin, "radius": RADIUS, "rows": rows},
    )
    print(f"wrote {shown(args.out)}")


if __name__ == "__main__":
    main()
