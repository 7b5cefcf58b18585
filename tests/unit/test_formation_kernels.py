"""The formation OCP's generated kernels (chance term with its square roots, relaxed
barrier, softplus penalty, deterministic margin) against central finite differences
of the generated Hamiltonian, near and far from the bodies."""

from __future__ import annotations

import numpy as np
import pytest

from ccmpc.avoidance.config import ControllerConfig
from ccmpc.avoidance.formation_ocp import INACTIVE_SLOT, Slot, build_uav_ocp
from ccmpc.estimation.predictor import BodyPrediction
from ccmpc.ocp import compile_ocp
from ccmpc.world.obstacles import Ellipsoid

pytestmark = pytest.mark.unit

TILTED = Ellipsoid(np.zeros(3), np.zeros(3), (0.2, 0.8, 0.4), (np.pi / 4, 0.0, np.pi / 4))


@pytest.mark.parametrize("method", ["ccmpc", "deterministic"])
def test_formation_gradients_match_finite_differences(method, central_difference):
    cfg = ControllerConfig(method=method, steps=20)
    ocp, layout = build_uav_ocp(0.1, [0.1], [TILTED], cfg)
    comp = compile_ocp(ocp)
    rng = np.random.default_rng(11)
    cov = np.zeros((4, 6))
    cov[0, :3] = 1e-4  # m^2 now, growing linearly and quadratically over the horizon
    cov[1, :3] = 2e-3
    cov[2, :3] = 1e-3
    obstacle_c = np.array([1.0, -0.5, 0.0])
    neighbour_c = np.array([-0.8, 0.6, 0.1])
    p = layout.pack(
        0.2,
        np.array([0.5, 0.5, 0.0]),
        np.array([0.1, -0.2, 0.0]),
        cov,
        [
            BodyPrediction(obstacle_c, np.array([0.0, 0.5, 0.0]), cov),
            BodyPrediction(neighbour_c, np.zeros(3), cov),
        ],
        kappa=cfg.erfinv_term,
    )
    checked = 0
    for distance in (0.35, 0.45, 0.6, 0.9, 1.5):  # m from the bodies: relaxed region to far
        for body in (obstacle_c, neighbour_c):
            direction = rng.normal(size=3)
            direction /= np.linalg.norm(direction)
            x = np.zeros(comp.n_x)
            x[0:3] = rng.normal(scale=0.2, size=3)
            x[3:6] = rng.normal(scale=0.3, size=3)
            x[6:9] = body + distance * direction
            z = np.concatenate(
                [
                    rng.normal(scale=0.05, size=comp.n_u),
                    rng.uniform(0.05, 0.3, size=comp.n_bounds),
                    rng.uniform(0.1, 1.0, size=comp.n_bounds),
                ]
            )
            lam = rng.normal(size=comp.n_x)
            t = 0.2 + 0.3 * rng.uniform()
            hx, hz = comp.stage_gradients(t, x, z, lam, p)
            fd_x = central_difference(lambda xx: comp.hamiltonian(t, xx, z, lam, p), x)
            fd_z = central_difference(lambda zz: comp.hamiltonian(t, x, zz, lam, p), z)
            assert np.all(np.isfinite(hx)) and np.all(np.isfinite(hz))
            assert np.abs(hx - fd_x).max() <= 1e-5 * (1.0 + np.abs(fd_x).max()), (
                distance,
                hx,
                fd_x,
            )
            assert np.abs(hz - fd_z).max() <= 1e-5 * (1.0 + np.abs(fd_z).max())
            checked += 1
    assert checked == 10


def test_split_stage_kernels_equal_stage_gradients():
    """stage_parameters + stage_gradients_pre (the single-shooting sweeps of a slotted
    OCP) against stage_gradients: the same statements cut in two, so the same
    values up to the last bit, and q holds the slots' shape and covariance terms
    (NQ > 0). The full OCP does not cut (NQ = 0, the sweeps call stage_gradients)."""
    cfg = ControllerConfig(method="ccmpc", steps=20)  # the 2 x 1 problem of test_slotted_ocp
    ocp, layout = build_uav_ocp(0.1, (), (), cfg, slots=(2, 1))
    mod = compile_ocp(ocp).module
    assert ocp.precompute_parameter_terms and mod.NQ > 20
    assert not build_uav_ocp(0.1, [0.1], [TILTED], cfg)[0].precompute_parameter_terms
    rng = np.random.default_rng(5)
    largest = 0.0
    for trial in range(20):
        cov = np.zeros((4, 6))  # variances (m^2) growing over the horizon
        cov[:3, :3] = rng.uniform(1e-4, 3e-3, size=(3, 3))
        bodies = [BodyPrediction(rng.normal(size=3), rng.normal(size=3), cov) for _ in range(3)]
        slots = [
            Slot(bodies[0], axes=np.array(TILTED.axes), rotation=TILTED.rotation),
            INACTIVE_SLOT,
            Slot(bodies[2], radius=0.15),
        ]
        args = (0.3 * trial, rng.normal(size=3), rng.normal(size=3), cov)
        p = layout.pack_slots(*args, slots, cfg.erfinv_term)
        t = 0.3 * trial + rng.uniform(0.0, 1.0)
        x = np.zeros(mod.NX)
        x[:9] = rng.normal(scale=0.5, size=9)
        z = np.concatenate(
            [rng.normal(scale=0.05, size=mod.NU), rng.uniform(0.05, 0.3, size=2 * mod.NB)]
        )
        lam = rng.normal(size=mod.NX)
        whole = np.empty(mod.NX), np.empty(mod.NZ)
        split = np.empty(mod.NX), np.empty(mod.NZ)
        mod.stage_gradients(t, x, z, lam, p, *whole)
        q = np.full(mod.NQ, np.nan)
        mod.stage_parameters(t, p, q)
        mod.stage_gradients_pre(t, x, z, lam, p, q, *split)
        assert np.all(np.isfinite(q)) and np.all(np.isfinite(whole[0]))
        for a, b in zip(whole, split, strict=True):
            np.testing.assert_allclose(b, a, rtol=1e-14, atol=1e-14 * np.abs(a).max())
            largest = max(largest, float(np.abs(a - b).max() / np.abs(a).max()))
    assert largest < 1e-14
