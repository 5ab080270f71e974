"""hydrodesign: model-based design of long-stroke electro-hydraulic servo-systems.

After G. van Schothorst, *Modelling of Long-Stroke Hydraulic Servo-Systems for Flight Simulator
Motion Control and System Design*, TU Delft 1997 ("the seed").

Front door (:mod:`hydrodesign.api`)::

    import hydrodesign as hd
    m = hd.load_model()
    op = hd.trim(m, x="575 mm")
    lin = hd.linearise(m, op, inputs="u", outputs="dp")

``load_model``, ``trim``, ``linearise``, ``bode``, ``simulate``, ``identify`` and ``diagnose``
are imported on first use, so that ``import hydrodesign`` stays light.
"""

__version__ = "0.1.0"

try:  # silence casadi's one-time notice about numpy functions on casadi values
    import casadi as _ca

    _ca.GlobalOptions.setNumpyMode(-1)
except (ImportError, AttributeError):  # pragma: no cover
    pass

#: The front door's names, all from :mod:`hydrodesign.api`.
__all__ = ["bode", "diagnose", "identify", "linearise", "load_model", "simulate", "trim"]


def __getattr__(name: str):
    if name in __all__:
        from . import api

        return getattr(api, name)
    raise AttributeError(f"module 'hydrodesign' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted([*globals(), *__all__])
