"""True vehicles the closed loop integrates (the controller never borrows them).

:class:`ModelPlant` (the vehicle model itself, RK4), :class:`RotorPyPlant`
(RotorPy's rigid body, optional dependency: importing this package does not
import rotorpy), and the mismatch pieces: :mod:`ccmpc.plants.perturbation`
(perturbed parameters) and :mod:`ccmpc.plants.wind` (Ornstein-Uhlenbeck wind).
"""

from ccmpc.plants.model_plant import ModelPlant
from ccmpc.plants.perturbation import perturbed_model
from ccmpc.plants.rotorpy_plant import RotorPyPlant
from ccmpc.plants.wind import OrnsteinUhlenbeckWind, WindDriven

__all__ = ["ModelPlant", "OrnsteinUhlenbeckWind", "RotorPyPlant", "WindDriven", "perturbed_model"]
