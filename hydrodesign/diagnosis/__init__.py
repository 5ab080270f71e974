"""Sim-to-real gap diagnosis (issue 5): :func:`diagnose` runs the stages split → calibrate →
gap → localise → refit → select and returns a :class:`Diagnosis` (:mod:`.pipeline`); the
candidate library is :mod:`.candidates`, the thresholds :class:`DiagnosisSettings`."""

from .candidates import LIBRARY, Candidate
from .gap import Score, gap_of
from .localisation import Region, regions
from .pipeline import diagnose, nominal_model_text
from .refits import RefitResult, RefitTask, build_extended, refit
from .result import Diagnosis
from .selection import CandidateScore, explained_by, forward_selection, significant
from .settings import DEFAULTS, DiagnosisSettings
from .split import split_runs

__all__ = ["DEFAULTS", "LIBRARY", "Candidate", "CandidateScore", "Diagnosis",
           "DiagnosisSettings", "RefitResult", "RefitTask", "Region", "Score", "build_extended",
           "diagnose", "explained_by", "forward_selection", "gap_of", "nominal_model_text",
           "refit", "regions", "significant", "split_runs"]
