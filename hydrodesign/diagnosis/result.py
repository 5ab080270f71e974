"""The result of the diagnosis, :class:`Diagnosis`: what the pipeline ends with
(:func:`hydrodesign.diagnosis.diagnose`), what ``hydrodesign diagnose --json`` writes
(:meth:`Diagnosis.as_json`, the fixed schema) and what the report's diagnosis chapter and
the heat maps (:mod:`.figures`) render.
"""

from __future__ import annotations

import dataclasses

from . import timedomain as td
from .gap import Score
from .localisation import Region
from .selection import CandidateScore


@dataclasses.dataclass
class Diagnosis:
    """The result; :meth:`as_json` is the fixed schema of the issue. Besides the schema's
    fields: the runs and windows used, the calibration, the final parameters, the regions of
    the remaining gap, training gaps, the gap's two parts (``*_sidf``, ``*_time``) and the
    held-out scores of the calibrated and the final model (``nominal_score``,
    ``final_score``, for heat maps and the report)."""

    campaign: str
    nominal_gap: float
    regions: list[Region]
    candidates: list[CandidateScore]
    selected: list[str]
    remaining_gap: float
    explained: bool
    train_runs: list[str]
    held_runs: list[str]
    calibration: dict[str, float]
    final_params: dict[str, float]
    remaining_regions: list[Region] = dataclasses.field(default_factory=list)
    nominal_train_gap: float = float("nan")
    final_train_gap: float = float("nan")
    nominal_gap_sidf: float = float("nan")
    nominal_gap_time: float = float("nan")
    remaining_gap_sidf: float = float("nan")
    remaining_gap_time: float = float("nan")
    windows: list[str] = dataclasses.field(default_factory=list)
    nominal_score: Score | None = dataclasses.field(default=None, repr=False)
    final_score: Score | None = dataclasses.field(default=None, repr=False)
    levels: dict[str, float] = dataclasses.field(default_factory=dict, repr=False)
    seconds: float = float("nan")
    #: the step runs simulated on the calibrated and on the final model (reported, not in
    #: the score: ``DiagnosisSettings.step_signals``)
    steps_nominal: list[td.SignalResidual] = dataclasses.field(default_factory=list)
    steps_final: list[td.SignalResidual] = dataclasses.field(default_factory=list)

    def as_json(self) -> dict:
        return {"campaign": self.campaign, "nominal_gap": float(self.nominal_gap),
                "regions": [g.as_json() for g in self.regions],
                "candidates": [c.as_json() for c in self.candidates],
                "selected": list(self.selected), "remaining_gap": float(self.remaining_gap),
                "explained": bool(self.explained)}
