"""Stage 4 of the diagnosis, the localisation: where the held-out gap lies. The residuals
are grouped by output signal, frequency band (octaves), excitation amplitude and piston
position (time-domain windows: the window's band, amplitude and position) and ranked by
their share of gap²; the heat maps of :mod:`.figures` show the same residuals per run.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np

from hydrodesign.identification.data import Campaign
from hydrodesign.identification.fit import FitResult

from . import timedomain as td
from .gap import HeldSidf, weighted_residuals
from .settings import DEFAULTS, DiagnosisSettings
from .split import median_amplitude


@dataclasses.dataclass(frozen=True)
class Region:
    """A region of the held-out data: signal, frequency band, amplitude level, piston position
    (None for the valve-alone runs), mean gain and phase error, share of the squared gap.
    Time-domain windows: the band is the window's segment frequency (steps: 0 … Nyquist),
    the amplitude the command amplitude (steps: the step height in m), the errors those of
    the first harmonic (steps: RMS ratio, phase 0); ``kind`` says which."""

    signal: str
    f_lo_hz: float
    f_hi_hz: float
    amplitude: float
    position_m: float | None
    gain_error_db: float
    phase_error_deg: float
    share: float
    points: int
    kind: str = "sidf"

    def as_json(self) -> dict:
        return {"signal": self.signal, "f_lo_hz": self.f_lo_hz, "f_hi_hz": self.f_hi_hz,
                "amplitude": self.amplitude, "position_m": self.position_m,
                "gain_error_db": self.gain_error_db, "phase_error_deg": self.phase_error_deg}


def _sidf_regions(res: FitResult | HeldSidf, campaign: Campaign, contrib: np.ndarray,
                  total: float) -> list[Region]:
    """The SIDF points of ``res`` grouped by (signal, octave band, amplitude, position)."""
    levels = {r.file: median_amplitude(r) for r in campaign.runs}
    db, deg = res.errors()
    groups: dict[tuple, list[int]] = {}
    for i, p in enumerate(res.points):
        band = math.floor(math.log2(p.frequency_hz))
        pos = None if p.position is None else round(p.position, 3)
        groups.setdefault((p.output, band, round(levels.get(p.run, 0.0), 6), pos),
                          []).append(i)
    return [Region(sig, 2.0 ** band, 2.0 ** (band + 1), amp, pos, float(np.mean(db[idx])),
                   float(np.mean(deg[idx])), float(np.sum(contrib[idx]) / total), len(idx))
            for (sig, band, amp, pos), idx in groups.items()]


def _time_region(s: td.SignalResidual, w: td.Window | None, share: float,
                 campaign: Campaign) -> Region:
    """One time-domain window × signal as a region."""
    if w is not None and w.frequency_hz is not None:
        band = math.floor(math.log2(w.frequency_hz))
        f_lo, f_hi, kind = 2.0 ** band, 2.0 ** (band + 1), "time: stepped sine"
    else:
        f_lo, f_hi, kind = 0.0, 0.5 * campaign.sample_rate, "time: step"
    return Region(s.signal, f_lo, f_hi, float(w.amplitude) if w else 0.0,
                  None if (w is None or w.position is None) else round(w.position, 3),
                  float(s.gain_error_db) if np.isfinite(s.gain_error_db) else 0.0,
                  float(s.phase_error_deg) if np.isfinite(s.phase_error_deg) else 0.0,
                  share, 1, kind)


def regions(res: FitResult | HeldSidf | None, campaign: Campaign,
            time: Sequence[td.SignalResidual] = (), wins: Sequence[td.Window] = (),
            settings: DiagnosisSettings = DEFAULTS) -> list[Region]:
    """Held-out residuals grouped by (signal, octave band, amplitude, position), ranked by their
    share of gap² (largest first); time-domain windows × signals as regions of their own."""
    n_f = len(res.points) if res is not None else 0
    w_f, w_t = (settings.w_sidf, settings.w_time) if (n_f and time) else (1.0, 1.0)
    contrib_f = np.zeros(0)
    if res is not None and n_f:
        r = weighted_residuals(res, settings.eps_floor)
        contrib_f = w_f * np.sum(r ** 2, axis=1) / (2 * n_f)
    contrib_t = np.array([w_t * s.normalised ** 2 / len(time) for s in time])
    total = float(np.sum(contrib_f) + np.sum(contrib_t)) or 1.0
    out: list[Region] = []
    if res is not None and n_f:
        out += _sidf_regions(res, campaign, contrib_f, total)
    by_name = {w.name: w for w in wins}
    out += [_time_region(s, by_name.get(s.window), float(c / total), campaign)
            for s, c in zip(time, contrib_t, strict=True)]
    return sorted(out, key=lambda g: -g.share)
