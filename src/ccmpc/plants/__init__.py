"""True vehicles the closed loop integrates (the controller never borrows them)."""

from ccmpc.plants.model_plant import ModelPlant

__all__ = ["ModelPlant"]
