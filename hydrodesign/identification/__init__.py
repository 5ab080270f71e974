"""Identification and validation from measurement campaigns (seed Chapter 3, PHYSICS.md §5).

:func:`identify` (:mod:`~hydrodesign.identification.pipeline`) is the whole procedure.
"""

from .pipeline import (
    ACTUATOR_PARAMETERS,
    VALVE_PARAMETERS,
    Identification,
    default_fit_runs,
    identify,
)

__all__ = ["ACTUATOR_PARAMETERS", "VALVE_PARAMETERS", "Identification", "default_fit_runs",
           "identify"]
