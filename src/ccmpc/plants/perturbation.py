"""Plant mismatch by perturbed parameters: the true vehicle is not the model.

Every physical parameter of the vehicle model (all float fields but gravity,
the radius and the input limits ``max_*``) is multiplied by an independent
factor ``1 + fraction * U(-1, 1)``, drawn per UAV from the run's perturbation
stream (one fixed-size draw per UAV). The controller and the filter keep the
nominal model. The perturbed dynamics are evaluated with SymPy's ``lambdify``
(NumPy), not compiled, so that a new draw per seed costs milliseconds rather
than a code generation.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np
import sympy as sp

from ccmpc.errors import InvalidArgumentError
from ccmpc.vehicles import VehicleModel

__all__ = ["lambdified_dynamics", "perturbable_fields", "perturbed_model"]

_FIXED = {"gravity", "radius"}


def perturbable_fields(model: VehicleModel) -> tuple[str, ...]:
    """The names of the model's physical parameters (see the module docs)."""
    return tuple(
        f.name
        for f in dataclasses.fields(model)
        if isinstance(getattr(model, f.name), float)
        and f.name not in _FIXED
        and not f.name.startswith("max_")
    )


def perturbed_model(
    model: VehicleModel, fraction: float, rng: np.random.Generator
) -> tuple[VehicleModel, dict[str, float]]:
    """The model with each physical parameter scaled by ``1 + fraction U(-1, 1)``
    (fraction in [0, 1)), and the factors used by name."""
    if not 0.0 <= fraction < 1.0:
        raise InvalidArgumentError(f"parameter_perturbation must be in [0, 1), got {fraction}")
    names = perturbable_fields(model)
    factors = 1.0 + fraction * rng.uniform(-1.0, 1.0, size=len(names))
    changes = {n: getattr(model, n) * float(c) for n, c in zip(names, factors, strict=True)}
    return dataclasses.replace(model, **changes), dict(zip(names, factors.tolist(), strict=True))


def lambdified_dynamics(model: VehicleModel) -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
    """x, u -> dx/dt = f(x, u) of the model through SymPy ``lambdify`` (NumPy)."""
    x, u = model.state_symbols(), model.input_symbols()
    f = sp.lambdify((x, u), list(model.dynamics(sp.Matrix(x), sp.Matrix(u))), "numpy")

    def derivative(xv: np.ndarray, uv: np.ndarray) -> np.ndarray:
        return np.array(f(xv, uv), dtype=float)

    return derivative
