"""Stage 1 of the diagnosis, the split: which runs train the model and which hold it out.

The stepped-sine runs of each setup (valve alone; actuator) except the large-amplitude run
(:func:`~hydrodesign.diagnosis.timedomain.large_run`), per piston position sorted by
amplitude and dealt alternately to a *training* and a *held-out* set, smallest amplitude to
training; the large-amplitude run and the step runs give the time-domain windows
(:mod:`.timedomain`). :func:`split` gathers what the later stages need: the SIDF points of
both sets, the windows, the training runs' rest values and the runs to simulate.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence

import numpy as np

from hydrodesign.errors import InputError
from hydrodesign.identification.data import Campaign, Run
from hydrodesign.identification.points import FitPoint, StaticPoint, fit_points, static_points
from hydrodesign.identification.sidf import estimate_sidf

from . import timedomain as td
from .settings import DEFAULTS, DiagnosisSettings


def median_amplitude(run: Run) -> float:
    """The median segment amplitude of ``run`` (its amplitude without segments): the level
    by which the split sorts the runs of one position and the regions group them."""
    amps = [s.amplitude for s in run.segments]
    return float(np.median(amps)) if amps else float(run.amplitude or 0.0)


def split_runs(campaign: Campaign,
               settings: DiagnosisSettings = DEFAULTS) -> tuple[list[str], list[str]]:
    """(training, held-out) run files of the SIDF: per setup, the stepped-sine runs (without
    the large-amplitude run) grouped by piston position; within a group sorted by amplitude
    level and dealt alternately, the first (smallest amplitude) to training, so that the
    training runs span the smallest and the largest amplitude and the held-out runs lie in
    between (validation by interpolation, not extrapolation: an effect of small amplitudes,
    e.g. an overlap, is then in the training data); runs alone at their position are dealt
    alternately among themselves in the order of position, the first to training."""
    big = td.large_run(campaign, settings)
    train: list[str] = []
    held: list[str] = []
    for setup in ("valve", "actuator"):
        groups: dict[float, list[Run]] = {}
        for r in campaign.runs_of(setup, "stepped-sine"):
            if big is None or r.file != big.file:
                groups.setdefault(round(r.piston_position or 0.0, 4), []).append(r)
        single: list[Run] = []
        for _, runs in sorted(groups.items()):
            if len(runs) == 1:
                single += runs
                continue
            for i, r in enumerate(sorted(runs, key=median_amplitude)):
                (train if i % 2 == 0 else held).append(r.file)
        for i, r in enumerate(single):
            (train if i % 2 == 0 else held).append(r.file)
    return train, held


@dataclasses.dataclass(frozen=True)
class Split:
    """The data of the diagnosis, split: run files, SIDF points, time-domain windows
    (roles train | held | report), the training runs' rest values and the runs the scores
    simulate (training and held-out), and the highest frequency of the SIDF points."""

    train: list[str]
    held: list[str]
    points_train: list[FitPoint]
    points_held: list[FitPoint]
    windows: list[td.Window]
    statics: list[StaticPoint]
    runs: dict[str, Run]
    sample_rate: float
    f_measured: float

    def windows_of(self, role: str) -> list[td.Window]:
        return [w for w in self.windows if w.role == role]

    @property
    def held_runs(self) -> dict[str, Run]:
        return {f: r for f, r in self.runs.items() if f in set(self.held)}


def split(campaign: Campaign, train: Sequence[str] | None = None,
          held: Sequence[str] | None = None, f_max: float | None = None,
          time_domain: bool = True, settings: DiagnosisSettings = DEFAULTS,
          say: Callable[[str], None] = lambda s: None) -> Split:
    """The :class:`Split` of ``campaign``: ``train``/``held`` run files (default
    :func:`split_runs`), their SIDF points up to ``f_max``, the time-domain windows (none
    without ``time_domain``) and, with ``settings.static_rest``, the training runs' rest
    values. The SIDF is the plain Fourier estimate (no free-response removal: a dead band in
    a position loop is no linear free response, and the removal would take an overlap's
    hunting out of the describing functions) and a point is admitted by its own distortion;
    the measured and the simulated runs go through the same estimator."""
    tr, ho = split_runs(campaign, settings)
    train = list(train) if train is not None else tr
    held = list(held) if held is not None else ho
    wins = td.windows(campaign, settings) if time_domain else []
    say(f"SIDF of {len(train) + len(held)} runs; time-domain windows: "
        f"{', '.join(w.name + ' (' + w.role + ')' for w in wins) or 'none'}")
    table = estimate_sidf(campaign, [*train, *held], transients="none")
    pts_train = fit_points(campaign, table, train, f_max=f_max, motion_distortion=False)
    pts_held = fit_points(campaign, table, held, f_max=f_max, motion_distortion=False)
    if not pts_train or not pts_held:
        raise InputError(f"{campaign.path or campaign.name}: no usable SIDF points in the "
                         f"training or held-out runs")
    statics = (static_points(campaign, train, excitations=("stepped-sine",))
               if settings.static_rest else [])
    if statics:
        say(f"rest values of {len(statics)} training runs fitted with the SIDF")
    runs = {r.file: r for r in campaign.runs if r.file in set(held) | set(train)}
    return Split(train, held, pts_train, pts_held, wins, statics, runs, campaign.sample_rate,
                 max(p.frequency_hz for p in [*pts_train, *pts_held]))
