"""The avoidance-method registry: every method the CLI, the scenario schema and
the sweep accept comes from here.

A method is one module in :mod:`ccmpc.avoidance.methods` that defines
``METHOD``, an :class:`AvoidanceMethod`; the registry finds the modules by
listing that package, so adding a method is adding one file. The order of
:func:`method_names` is the registration order given by each module's
``ORDER`` (then its name), so that listings and tables are stable.
"""

from __future__ import annotations

import functools
import importlib
import pkgutil
from dataclasses import dataclass
from typing import Any

from ccmpc.errors import ConfigError

__all__ = ["AvoidanceMethod", "get_method", "method_names"]


@dataclass(frozen=True)
class AvoidanceMethod:
    """One avoidance method.

    Attributes:
        name: what ``--method``, ``--methods`` and ``controller.method`` accept.
        summary: one line for listings.
        collision: for a method that runs on the shared MPC (the C/GMRES
            formation OCP), its collision terms (an object with the
            :class:`ccmpc.avoidance.terms.CollisionTerms` methods); None for a
            method with its own controller.
        uses_covariance: whether the method reads the live predicted covariances.
        covariance: what an MPC method's OCP receives as covariances: ``"live"``
            (the estimates') or ``"steady-isotropic"`` (fixed: each body's steady
            state, made isotropic).
        chance_margin: whether the method applies a chance margin (logged as
            ``chance_margin_m``; 0 otherwise).
        controller: for a method with its own controller, a factory
            ``(config, vehicle, radius, neighbour_radii, obstacles) -> Controller``
            (see :mod:`ccmpc.sim.components`); None for the MPC methods.
    """

    name: str
    summary: str
    collision: Any = None
    uses_covariance: bool = False
    covariance: str = "live"
    chance_margin: bool = False
    controller: Any = None


@functools.cache
def _registry() -> dict[str, AvoidanceMethod]:
    import ccmpc.avoidance.methods as package

    found: list[tuple[int, str, AvoidanceMethod]] = []
    for info in pkgutil.iter_modules(package.__path__):
        module = importlib.import_module(f"{package.__name__}.{info.name}")
        method = getattr(module, "METHOD", None)
        if isinstance(method, AvoidanceMethod):
            found.append((getattr(module, "ORDER", 100), method.name, method))
    return {name: method for _, name, method in sorted(found, key=lambda e: (e[0], e[1]))}


def method_names() -> tuple[str, ...]:
    """Names of the registered methods, in registration order."""
    return tuple(_registry())


def get_method(name: str) -> AvoidanceMethod:
    """The registered method ``name``; ConfigError("method", ...) if there is none."""
    try:
        return _registry()[name]
    except KeyError:
        raise ConfigError(
            "method", f"unknown method {name!r}; choose one of {', '.join(method_names())}"
        ) from None
