"""Wind as an Ornstein-Uhlenbeck gust process, and how it acts on the model plant.

The air velocity (m/s, world frame) is ``w(t) = mean + g(t)`` with each axis of
the gust g an independent Ornstein-Uhlenbeck process of correlation time T (s)
and stationary standard deviation sigma (m/s):

    dg = -g / T dt + sigma sqrt(2 / T) dW,

sampled exactly at the control instants (``g+ = e^(-dt/T) g + sigma sqrt(1 -
e^(-2 dt/T)) n``), starting from its stationary law. One process is drawn per
run and shared by all UAVs (a formation spans a metre or two, much less than a
gust's length).

On the model plant the wind acts as drag towards the air velocity: the paper's
multirotor has the drag ``-k_D v`` on its horizontal acceleration, which
becomes ``-k_D (v - w)``; the added term ``k_D w`` (with k_D,z the mean of
k_D,x and k_D,y on the vertical) enters the acceleration states through the
attitude lag exactly as the drag does. A model without an acceleration state
or without drag coefficients (the double integrator) receives ``k_wind w`` on
its velocity derivative, k_wind = :data:`DEFAULT_WIND_DRAG`. The RotorPy plant
uses its own aerodynamics with the air velocity (rotor and frame drag).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ccmpc.errors import InvalidArgumentError
from ccmpc.vehicles import VehicleModel

__all__ = ["DEFAULT_WIND_DRAG", "OrnsteinUhlenbeckWind", "WindDriven", "wind_forcing"]

#: drag coefficient (1/s) of the wind on models that declare none
DEFAULT_WIND_DRAG = 0.3


@dataclass(frozen=True)
class OrnsteinUhlenbeckWind:
    """Mean wind plus Ornstein-Uhlenbeck gusts.

    Attributes:
        mean: mean air velocity (m/s, 3, world frame).
        std: stationary gust standard deviation per axis (m/s, 3, >= 0).
        time_constant: gust correlation time T (s, > 0).
    """

    mean: np.ndarray
    std: np.ndarray
    time_constant: float

    def __post_init__(self) -> None:
        mean = np.asarray(self.mean, dtype=float).reshape(-1)
        std = np.broadcast_to(np.asarray(self.std, dtype=float), (3,)).copy()
        if mean.shape != (3,) or not np.all(np.isfinite(mean)):
            raise InvalidArgumentError(f"wind mean must be 3 finite numbers, got {mean!r}")
        if not np.all(np.isfinite(std)) or np.any(std < 0):
            raise InvalidArgumentError(f"wind std must be >= 0, got {std!r}")
        if not (np.isfinite(self.time_constant) and self.time_constant > 0):
            raise InvalidArgumentError(f"wind time_constant must be > 0, got {self.time_constant}")
        object.__setattr__(self, "mean", mean)
        object.__setattr__(self, "std", std)
        object.__setattr__(self, "time_constant", float(self.time_constant))

    def velocities(self, times: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Air velocity (K, 3) (m/s) at the instants ``times`` (K,) (s, non-decreasing),
        3 standard normal draws per instant."""
        times = np.asarray(times, dtype=float).reshape(-1)
        draws = rng.normal(size=(times.size, 3))
        out = np.empty((times.size, 3))
        gust = np.zeros(3)
        for k in range(times.size):
            if k == 0:
                gust = self.std * draws[0]
            else:
                decay = np.exp(-(times[k] - times[k - 1]) / self.time_constant)
                gust = decay * gust + self.std * np.sqrt(1.0 - decay**2) * draws[k]
            out[k] = self.mean + gust
        return out


def wind_forcing(model: VehicleModel, wind: np.ndarray) -> np.ndarray:
    """The (n_x,) term the air velocity ``wind`` (m/s, 3) adds to dx/dt of the model
    plant (see the module docs)."""
    wind = np.asarray(wind, dtype=float)
    out = np.zeros(model.n_x)
    drag_x, drag_y = getattr(model, "drag_x", None), getattr(model, "drag_y", None)
    tau = getattr(model, "attitude_time_constant", None)
    has_acceleration = "acceleration" in model.state
    if drag_x is not None and drag_y is not None and tau is not None and has_acceleration:
        k = np.array([drag_x, drag_y, 0.5 * (drag_x + drag_y)])
        out[model.state.slice("acceleration")] = k * wind / tau
    else:
        out[model.state.slice("velocity")] = DEFAULT_WIND_DRAG * wind
    return out


class WindDriven:
    """A plant in a given wind history: before its k-th :meth:`step` it sets the
    plant's ``wind`` to ``velocities[k]`` (m/s), the air velocity at the k-th
    control instant, held over the period."""

    def __init__(self, plant, velocities: np.ndarray) -> None:
        self.plant = plant
        self.velocities = np.asarray(velocities, dtype=float).reshape(-1, 3)
        self._k = 0

    @property
    def state(self) -> np.ndarray:
        return self.plant.state

    @state.setter
    def state(self, value: np.ndarray) -> None:
        self.plant.state = value

    def step(self, u: np.ndarray, duration: float) -> None:
        self.plant.wind = self.velocities[min(self._k, len(self.velocities) - 1)]
        self.plant.step(u, duration)
        self._k += 1
