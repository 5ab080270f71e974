"""Sim-to-real gap diagnosis (issue 5): :func:`diagnose`, the candidate library."""

from .candidates import LIBRARY, Candidate
from .core import (
    Diagnosis,
    Region,
    Score,
    build_extended,
    diagnose,
    explained_by,
    gap_of,
    regions,
    significant,
    split_runs,
)

__all__ = ["LIBRARY", "Candidate", "Diagnosis", "Region", "Score", "build_extended",
           "diagnose", "explained_by", "gap_of", "regions", "significant", "split_runs"]
