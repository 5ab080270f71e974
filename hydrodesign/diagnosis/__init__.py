"""Sim-to-real gap diagnosis (issue 5): :func:`diagnose`, the candidate library."""

from .candidates import LIBRARY, Candidate
from .core import Diagnosis, Region, build_extended, diagnose, gap_of, regions, split_runs

__all__ = ["LIBRARY", "Candidate", "Diagnosis", "Region", "build_extended", "diagnose",
           "gap_of", "regions", "split_runs"]
