"""The avoidance-method registry: every method the CLI, the scenario schema and
the sweep accept comes from here.

A method is one module in :mod:`ccmpc.avoidance.methods` that defines
``METHOD``, an :class:`AvoidanceMethod`; the registry finds the modules by
listing that package, so adding a method is adding one file. The order of
:func:`method_names` is the registration order given by each module's
``ORDER`` (then its name), so that listings and tables are stable.

A method defined outside the package (in a script or a package of your own) is
added with :func:`register_method`; it then behaves as a built-in one in this
process (``ccmpc.simulate(..., method=...)``, ``controller.method`` in a
scenario). The command line and Dask workers are other processes: they see it
only if they import the module that registers it.
"""

from __future__ import annotations

import functools
import importlib
import pkgutil
from dataclasses import dataclass
from typing import Any

from ccmpc.errors import ConfigError

__all__ = ["AvoidanceMethod", "get_method", "method_names", "register_method"]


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
            (see :mod:`ccmpc.components`); None for the MPC methods.
        obstacle_tracker: the tracker the method brings for every obstacle
            (``"adaptive"``: :class:`~ccmpc.estimation.AdaptiveObstacleFilter`), or
            None to use each ``[[obstacle]]``'s own ``tracker``.
    """

    name: str
    summary: str
    collision: Any = None
    uses_covariance: bool = False
    covariance: str = "live"
    chance_margin: bool = False
    controller: Any = None
    obstacle_tracker: str | None = None


#: methods added by register_method: (order, method)
_REGISTERED: dict[str, tuple[int, AvoidanceMethod]] = {}


@functools.cache
def _builtin() -> tuple[tuple[int, str, AvoidanceMethod], ...]:
    import ccmpc.avoidance.methods as package

    found: list[tuple[int, str, AvoidanceMethod]] = []
    for info in pkgutil.iter_modules(package.__path__):
        module = importlib.import_module(f"{package.__name__}.{info.name}")
        method = getattr(module, "METHOD", None)
        if isinstance(method, AvoidanceMethod):
            found.append((getattr(module, "ORDER", 100), method.name, method))
    return tuple(found)


def _registry() -> dict[str, AvoidanceMethod]:
    found = list(_builtin())
    found += [(order, name, method) for name, (order, method) in _REGISTERED.items()]
    return {name: method for _, name, method in sorted(found, key=lambda e: (e[0], e[1]))}


def register_method(method: AvoidanceMethod, *, order: int = 100) -> None:
    """Add an avoidance method defined outside :mod:`ccmpc.avoidance.methods`.

    Args:
        method: the method; its ``name`` must not be a built-in method's. A method
            with its own controller gives ``controller``; one on the shared MPC gives
            ``collision`` (see :class:`AvoidanceMethod`).
        order: its place in :func:`method_names` (the built-ins use 0 to 40).

    Registering a name again replaces that registered method (so that a script or
    a notebook cell can run twice).

    Raises:
        ConfigError: ``method`` is not an :class:`AvoidanceMethod`, has no name, or
            takes a built-in method's name, or gives neither or both of
            ``collision`` and ``controller``.
    """
    if not isinstance(method, AvoidanceMethod):
        raise ConfigError("method", f"expected an AvoidanceMethod, got {type(method).__name__}")
    if not method.name or not isinstance(method.name, str):
        raise ConfigError("method", "an AvoidanceMethod needs a non-empty name")
    if any(name == method.name for _, name, _ in _builtin()):
        raise ConfigError("method", f"{method.name!r} is a built-in method; choose another name")
    if (method.collision is None) == (method.controller is None):
        raise ConfigError(
            "method", f"{method.name!r}: give either collision (an MPC method) or controller"
        )
    _REGISTERED[method.name] = (int(order), method)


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
