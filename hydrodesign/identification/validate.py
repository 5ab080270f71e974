"""Cross-validation: the identified non-linear model against runs not used for fitting.

PHYSICS.md §5 (the thesis' procedure, last step): simulate the identified non-linear model
with the measured excitation and the run's own position controller (virtual rig,
:func:`~hydrodesign.identification.rig.simulate_run` with the recorded ``r``), and compare
with the measured time responses:

    NRMSE = ‖y_sim − y_meas‖₂ / ‖y_meas − mean(y_meas)‖₂   per run and signal,

i.e. the RMS error relative to the signal's own variation (0: perfect; 1: no better than the
measured mean; the complement of MATLAB's ``compare`` fit). For stepped-sine runs the same
simulation also gives the model's SIDF, compared point by point with the measured one
(:func:`model_sidf`), which keeps the run's transients, amplitudes and non-linearity in both.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Sequence

import numpy as np

from hydrodesign.core.system import Dae

from .data import Campaign, Run
from .rig import simulate_run
from .sidf import SidfTable, sidf_of_run


def nrmse(y_sim: np.ndarray, y_meas: np.ndarray) -> float:
    """‖y_sim − y_meas‖ / ‖y_meas − mean(y_meas)‖ (see the module docstring)."""
    y_meas = np.asarray(y_meas, dtype=float)
    den = float(np.linalg.norm(y_meas - np.mean(y_meas)))
    num = float(np.linalg.norm(np.asarray(y_sim, dtype=float) - y_meas))
    return num / den if den > 0 else float("inf")


@dataclasses.dataclass
class RunValidation:
    """One run simulated on the model: NRMSE per signal, and the simulated run."""

    run: str
    nrmse: dict[str, float]
    simulated: Run
    measured: Run

    def plot(self, path: str | None = None, signals: Sequence[str] | None = None):
        """Overlay of measured and simulated signals (one axis per signal)."""
        import matplotlib

        if path:
            matplotlib.use("Agg", force=False)
        import matplotlib.pyplot as plt

        from hydrodesign.io import atomic_path

        names = list(signals or self.nrmse)
        fig, axes = plt.subplots(len(names), 1, sharex=True, squeeze=False,
                                 figsize=(8.0, 1.9 * len(names) + 0.8))
        for ax, n in zip(axes[:, 0], names, strict=True):
            ax.plot(self.measured.t, self.measured.data[n], lw=0.8, label="measured")
            ax.plot(self.simulated.t, self.simulated.data[n], lw=0.8, label="model")
            ax.set_ylabel(n)
            ax.set_title(f"{n}: NRMSE {100 * self.nrmse[n]:.1f} %", fontsize=8)
            ax.grid(True, alpha=0.3)
        axes[0, 0].legend(fontsize=7)
        axes[-1, 0].set_xlabel("t [s]")
        fig.suptitle(self.run, fontsize=9)
        fig.tight_layout()
        if path:
            with atomic_path(path) as tmp:
                fig.savefig(tmp, dpi=130, bbox_inches="tight")
        return fig


def validate_run(dae: Dae, run: Run, sample_rate: float,
                 signals: Iterable[str] | None = None) -> RunValidation:
    """Simulate ``run`` on ``dae`` with its measured ``r`` and controller; NRMSE of
    ``signals`` (default the run's outputs that the run has)."""
    sim = simulate_run(dae, run, sample_rate, sensors=None, use_recorded_r=True)
    names = [s for s in (signals or run.outputs) if s in run.data and s in sim.data]
    return RunValidation(run.file, {s: nrmse(sim.data[s], run.data[s]) for s in names},
                         sim, run)


def cross_validate(dae: Dae, campaign: Campaign, runs: Iterable[str] | None = None,
                   signals: Iterable[str] | None = None) -> dict[str, RunValidation]:
    """:func:`validate_run` for the runs ``runs`` (files; default: every run)."""
    chosen = [r for r in campaign.runs if runs is None or r.file in set(runs)]
    return {r.file: validate_run(dae, r, campaign.sample_rate, signals) for r in chosen}


def model_sidf(validation: RunValidation, sample_rate: float,
               outputs: Iterable[str] | None = None) -> tuple[SidfTable, SidfTable]:
    """(measured, model) SIDF of a validated stepped-sine run, same windows and input."""
    outs = list(outputs) if outputs is not None else list(validation.nrmse)
    meas = SidfTable(sidf_of_run(validation.measured, sample_rate, outs))
    sim = SidfTable(sidf_of_run(validation.simulated, sample_rate, outs))
    return meas, sim


def sidf_errors(meas: SidfTable, sim: SidfTable, f_max: float | None = None
                ) -> list[tuple[str, float, float, float]]:
    """(output, frequency, dB error, degree error) of the model SIDF against the measured."""
    out = []
    for a, b in zip(meas.rows, sim.rows, strict=True):
        if f_max is not None and a.frequency_hz > f_max:
            continue
        ratio = b.gain / a.gain
        out.append((a.output, a.frequency_hz, float(20 * np.log10(abs(ratio))),
                    float(np.degrees(np.angle(ratio)))))
    return out
