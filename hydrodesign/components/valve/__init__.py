"""Servo-valve physics library (seed Section 2.2, eqs. 2.1–2.26).

- ``ports``: spool port geometry, flows, leakage and axial flow force (2.16)–(2.19),
  (2.23)–(2.25), written once for every stage;
- :class:`TwoStageValve`: flapper-nozzle valve (2.1)–(2.19);
- :class:`ThreeStageValve`: two-stage pilot driving a main spool (2.20)–(2.25);
- :class:`ReducedThreeStageValve`, :class:`FlowSourceValve`: reduced models (seed Section 2.5).
"""

from .reduced import FlowSourceValve, ReducedThreeStageValve
from .three_stage import ThreeStageValve
from .two_stage import TwoStageValve

VALVES = {cls.KIND: cls for cls in (TwoStageValve, ThreeStageValve, ReducedThreeStageValve,
                                    FlowSourceValve)}

__all__ = ["VALVES", "FlowSourceValve", "ReducedThreeStageValve", "ThreeStageValve",
           "TwoStageValve"]
