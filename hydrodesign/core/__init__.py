"""The modelling kernel: components, systems, trim, linearise, frequency, reduce, simulate.

It knows no hydraulics.
"""

from .component import Component, Effect, Parameter, nonnegative, positive
from .system import Dae, ModelError, Signal, System

__all__ = ["Component", "Dae", "Effect", "ModelError", "Parameter", "Signal", "System",
           "nonnegative", "positive"]
