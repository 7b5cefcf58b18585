"""Generated kernels: derivatives against central finite differences, dynamics against
NumPy transcriptions of the equations, and the on-disk cache across processes."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from ccmpc.examples import cartpole, hexacopter

pytestmark = pytest.mark.unit


def random_stage(comp, rng):
    x = rng.normal(size=comp.n_x)
    u = rng.normal(size=comp.n_u)
    v = rng.uniform(0.5, 2.0, size=comp.ocp.n_bounds)
    mu = rng.uniform(0.01, 1.0, size=comp.ocp.n_bounds)
    lam = rng.normal(size=comp.n_x)
    p = rng.normal(size=comp.n_p)
    return x, np.concatenate([u, v, mu]), lam, p


@pytest.mark.parametrize("name", ["cartpole_compiled", "hexacopter_compiled", "uav_compiled"])
def test_hamiltonian_gradients_match_finite_differences(name, request, central_difference):
    comp = request.getfixturevalue(name)
    rng = np.random.default_rng(3)
    for trial in range(5):
        x, z, lam, p = random_stage(comp, rng)
        if name == "uav_compiled":
            x[:] *= 0.1  # keep tan() away from its poles
            z[: comp.n_u] *= 0.2
        t = 0.37 * trial
        hx, hz = comp.stage_gradients(t, x, z, lam, p)
        fd_x = central_difference(lambda xx: comp.hamiltonian(t, xx, z, lam, p), x)
        fd_z = central_difference(lambda zz: comp.hamiltonian(t, x, zz, lam, p), z)
        scale = 1.0 + np.abs(fd_x).max()
        assert np.abs(hx - fd_x).max() <= 1e-6 * scale
        assert np.abs(hz - fd_z).max() <= 1e-6 * (1.0 + np.abs(fd_z).max())
        gphi = comp.terminal_gradient(t, x, p)
        fd_phi = central_difference(lambda xx: comp.terminal_cost(t, xx, p), x)
        assert np.abs(gphi - fd_phi).max() <= 1e-6 * (1.0 + np.abs(fd_phi).max())


def test_bound_rows_are_autogenu_rows(cartpole_compiled):
    comp = cartpole_compiled
    x, z, lam, p = random_stage(comp, np.random.default_rng(0))
    _, hz = comp.stage_gradients(0.0, x, z, lam, p)
    u, v, mu = z
    assert hz[1] == pytest.approx(2 * mu * v - 0.1)
    assert hz[2] == pytest.approx((u + 15) * (u - 15) + v * v)


def test_cartpole_dynamics_match_numpy_transcription(cartpole_compiled):
    rng = np.random.default_rng(1)
    for _ in range(10):
        x = rng.normal(size=4) * 2
        u = rng.normal() * 5
        got = cartpole_compiled.dynamics(0.0, x, [u], [])
        assert np.allclose(got, cartpole.reference_dynamics(x, u), rtol=1e-12, atol=1e-12)


def hexacopter_reference(x, u, hp=hexacopter.HexacopterParameters()):
    """The hexacopter equations written out by hand in NumPy (the generated code's reference)."""
    m, l, k, g = hp.mass, hp.arm_length, hp.drag_coefficient, hp.gravity
    ixx, iyy, izz, gam = hp.ixx, hp.iyy, hp.izz, hp.yaw_damping
    phi, theta, psi = x[3:6]
    dphi, dtheta, dpsi = x[9:12]
    U1 = u.sum()
    U2 = l * (-u[0] / 2 - u[1] - u[2] / 2 + u[3] / 2 + u[4] + u[5] / 2)
    U3 = l * (np.sqrt(3) / 2) * (-u[0] + u[2] + u[3] - u[5])
    U4 = k * (-u[0] + u[1] - u[2] + u[3] - u[4] + u[5]) - gam * dpsi
    c, s = np.cos, np.sin
    return np.array(
        [
            *x[6:12],
            (c(psi) * s(theta) * c(phi) + s(psi) * s(phi)) * U1 / m,
            (s(psi) * s(theta) * c(phi) - c(psi) * s(phi)) * U1 / m,
            -g + c(phi) * c(theta) * U1 / m,
            ((iyy - izz) / ixx) * dtheta * dpsi + U2 / ixx,
            ((izz - ixx) / iyy) * dphi * dpsi + U3 / iyy,
            ((ixx - iyy) / izz) * dphi * dtheta + U4 / izz,
        ]
    )


def test_hexacopter_dynamics_match_numpy_transcription(hexacopter_compiled):
    rng = np.random.default_rng(2)
    for _ in range(10):
        x = rng.normal(size=12)
        u = rng.uniform(0.2, 5.0, size=6)
        got = hexacopter_compiled.dynamics(0.0, x, u, [])
        assert np.allclose(got, hexacopter_reference(x, u), rtol=1e-12, atol=1e-12)


def test_hexacopter_time_enters_the_reference(hexacopter_compiled):
    comp = hexacopter_compiled
    x = np.zeros(12)
    g0 = comp.terminal_gradient(0.0, x, [])
    g1 = comp.terminal_gradient(1.0, x, [])
    p_ref, v_ref = hexacopter.position_reference(1.0)
    # phi = 1/2 q (x - x_ref)^2  ->  phi_x = -q x_ref at x = 0
    assert np.allclose(g1[:3], -np.array([1, 1, 1]) * p_ref)
    assert np.allclose(g1[6:9], -0.01 * v_ref)
    assert not np.allclose(g0, g1)


_CHILD = textwrap.dedent(
    """
    import json, sys, time
    start = time.perf_counter()
    import numpy as np
    from ccmpc.examples import cartpole
    from ccmpc.ocp import compile_ocp
    compiled = compile_ocp(cartpole.problem())
    # one kernel only: numba compiles (and caches) what is called, and the solver core
    # of a fresh folder would cost a full compile in every run of the suite
    x, u = np.array([0.1, 0.2, -0.3, 0.4]), np.full(compiled.n_u, 0.5)
    f = compiled.dynamics(0.0, x, u, np.zeros(compiled.n_p))
    print(json.dumps({"generated": compiled.generated,
                      "seconds": time.perf_counter() - start, "f": f.tolist()}))
    """
)


def test_second_process_loads_generated_code_from_disk(tmp_path):
    env = dict(os.environ, CCMPC_CACHE_DIR=str(tmp_path))
    runs = []
    for _ in range(2):
        out = subprocess.run(
            [sys.executable, "-c", _CHILD], env=env, capture_output=True, text=True, check=True
        )
        runs.append(json.loads(out.stdout.strip().splitlines()[-1]))
    assert runs[0]["generated"] is True
    assert runs[1]["generated"] is False
    assert runs[1]["f"] == runs[0]["f"] and any(v != 0.0 for v in runs[0]["f"])
    assert runs[1]["seconds"] < runs[0]["seconds"]
    assert list(tmp_path.glob("ccmpc_generated_cartpole_*.py"))
    assert list(tmp_path.glob("__pycache__/*.nbc")), "numba wrote no cache files"
