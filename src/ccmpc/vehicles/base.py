"""What a vehicle model declares, and what everything else reads through it.

A :class:`VehicleModel` states, in one file per vehicle:

* its state and input vectors as named blocks with units
  (:class:`~ccmpc.vehicles.layout.NamedLayout`); the formation controller,
  plants, sensors, estimators and logs find positions, velocities and inputs
  by the block names ``position`` and ``velocity`` (required), ``acceleration``
  (optional, penalised when present) and the model's input blocks;
* its symbolic dynamics f(x, u) (SymPy), from which the controller's OCP, the
  plant and the Kalman filter are all derived;
* its measurement model: which state entries a sensor reports, and whether each
  is a position- or a velocity-type reading (for the sensor's noise level);
* its input bounds, the cost weight of each input block (the name of a
  :class:`~ccmpc.avoidance.config.CostWeights` field), the input blocks the
  controller may hold at zero, and a safe command (the brake).

Models are frozen dataclasses whose fields are the physical parameters, with
units and sources in their docstrings.
"""

from __future__ import annotations

import abc
import functools

import numpy as np
import sympy as sp

from ccmpc.errors import ProblemDefinitionError
from ccmpc.validation import Interval, check_fields
from ccmpc.vehicles.layout import NamedLayout

__all__ = ["VehicleModel"]


class VehicleModel(abc.ABC):
    """Interface of a vehicle model (see the module docs)."""

    #: registry name (``[vehicle] model = ...`` in a scenario)
    name: str = ""
    #: named state blocks; must hold ``position`` and ``velocity`` (3 entries each)
    state: NamedLayout
    #: named input blocks
    input: NamedLayout
    #: (block, component, kind) of each measured entry, in the measurement's order;
    #: kind is "position" (m) or "velocity" (m/s) and selects the sensor noise level
    measured: tuple[tuple[str, int, str], ...]
    #: input block -> name of the CostWeights field weighting its squared entries
    input_weights: dict[str, str]
    #: input blocks the controller may hold at 0 (leave out of the OCP)
    holdable_inputs: tuple[str, ...] = ()
    #: state block that receives the plant's process noise
    process_noise_block: str = "acceleration"
    radius: float = 0.1  # m, the body's collision radius
    #: parameters that may be 0; every other one must be > 0 (:meth:`check_parameters`)
    zero_allowed: tuple[str, ...] = ()

    @abc.abstractmethod
    def dynamics(self, x: sp.Matrix, u: sp.Matrix) -> sp.Matrix:
        """f(x, u) as an (n_x, 1) SymPy matrix, entries ordered as ``state``."""

    @abc.abstractmethod
    def input_bounds(self) -> list[tuple[float, float]]:
        """(lo, hi) of every input entry, ordered as ``input``."""

    @abc.abstractmethod
    def safe_command(self, velocity: np.ndarray, push: np.ndarray | None = None) -> np.ndarray:
        """The brake: a command that drives the velocity (m/s) to zero while
        accelerating along ``push`` (m/s^2, away from nearby bodies)."""

    @abc.abstractmethod
    def track_velocity(
        self, velocity: np.ndarray, velocity_command: np.ndarray, gain: float
    ) -> np.ndarray:
        """A command that steers the velocity (m/s) towards ``velocity_command`` with
        the acceleration gain (v_cmd - v) (gain in 1/s), within the bounds: how a
        velocity-level (reactive) method flies this vehicle."""

    def check_parameters(self) -> None:
        """Every parameter (dataclass field) a finite number > 0, or >= 0 for those in
        ``zero_allowed``; a model calls it from its ``__post_init__``.

        Raises:
            ConfigError: naming the first parameter that is not.
        """
        check_fields(self, interval_of=self._parameter_interval)

    def _parameter_interval(self, f) -> Interval:
        return Interval(0.0, low_open=f.name not in self.zero_allowed)

    # ------------------------------------------------------------ derived
    @property
    def n_x(self) -> int:
        return self.state.size

    @property
    def n_u(self) -> int:
        return self.input.size

    def state_symbols(self) -> tuple[sp.Symbol, ...]:
        return self.state.symbols()

    def input_symbols(self) -> tuple[sp.Symbol, ...]:
        return self.input.symbols()

    def measurement_indices(self) -> list[int]:
        """State index of each measured entry, in the measurement's order."""
        return [self.state.index(block, c) for block, c, _ in self.measured]

    def measurement_std(self, position_std: float, velocity_std: float) -> np.ndarray:
        """Standard deviation of each measured entry (m, m/s)."""
        level = {"position": position_std, "velocity": velocity_std}
        return np.array([level[kind] for _, _, kind in self.measured])

    def position(self, x: np.ndarray) -> np.ndarray:
        """The position block (m) of a state vector (a view)."""
        return x[..., self.state.slice("position")]

    def velocity(self, x: np.ndarray) -> np.ndarray:
        """The velocity block (m/s) of a state vector (a view)."""
        return x[..., self.state.slice("velocity")]

    @property
    def fastest_time_constant(self) -> float | None:
        """The shortest time constant of the state dynamics (s): 1 / max |lambda| over
        the eigenvalues lambda of df/dx, or None for a model that has none (every
        eigenvalue 0, a chain of integrators such as the double integrator) or that is
        not linear in the state. The attitude multirotor's is its sensor lag tau_s."""
        try:
            rates = np.abs(np.linalg.eigvals(self.state_matrix()))
        except ProblemDefinitionError:
            return None
        fastest = float(rates.max()) if rates.size else 0.0
        return 1.0 / fastest if fastest > 0.0 else None

    def state_matrix(self) -> np.ndarray:
        """df/dx (n_x, n_x) of a model linear in the state (with input forcing that
        does not depend on the state); ProblemDefinitionError otherwise."""
        return _state_matrix(self)


@functools.lru_cache(maxsize=16)
def _state_matrix(model: VehicleModel) -> np.ndarray:
    x = model.state_symbols()
    u = model.input_symbols()
    J = model.dynamics(sp.Matrix(x), sp.Matrix(u)).jacobian(x)
    if J.free_symbols & (set(x) | set(u)):
        raise ProblemDefinitionError(
            f"vehicle model {model.name!r} is not linear in the state (df/dx depends on "
            f"{', '.join(sorted(str(s) for s in J.free_symbols))}); the exact linear "
            "Kalman filter cannot serve it"
        )
    return np.array(J.tolist(), dtype=float)
