"""hydrodesign: model-based design of long-stroke electro-hydraulic servo-systems.

After G. van Schothorst, *Modelling of Long-Stroke Hydraulic Servo-Systems for Flight Simulator
Motion Control and System Design*, TU Delft 1997 ("the seed").
"""

__version__ = "0.1.0"

try:  # silence casadi's one-time notice about numpy functions on casadi values
    import casadi as _ca

    _ca.GlobalOptions.setNumpyMode(-1)
except (ImportError, AttributeError):  # pragma: no cover
    pass
