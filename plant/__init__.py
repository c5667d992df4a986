"""The plant: semi-discrete beam models (finite differences, Hermite finite elements) and their reference simulation."""

from .fd import FiniteDifferenceBeam
from .fe import HermiteBeam
from .model import OUTPUT_NAMES, BeamModel, LinearOutput, natural_frequencies
from .simulate import CartSamples, SimulationResult, simulate

__all__ = ["BeamModel", "CartSamples", "FiniteDifferenceBeam", "HermiteBeam", "LinearOutput", "OUTPUT_NAMES",
           "SimulationResult", "natural_frequencies", "simulate"]
