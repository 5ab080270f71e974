"""Every threshold of the diagnosis in one place: :class:`DiagnosisSettings`, passed down the
pipeline (:func:`hydrodesign.diagnosis.diagnose` ``settings=``) to each stage that uses it.

The candidates' own sizes (start values, ranges, multi-start factors) are physics of each
candidate and stay with it (:mod:`hydrodesign.diagnosis.candidates`).
"""

from __future__ import annotations

import dataclasses


@dataclasses.dataclass(frozen=True)
class DiagnosisSettings:
    """The thresholds of the diagnosis, each with its meaning (SI; gaps in noise units)."""

    #: floor of the relative noise ε of an SIDF point and of a time-domain record's NRMSE
    #: (the relative resolution either measure is asked for): r = log(G_model/G_meas)/ε
    eps_floor: float = 0.005
    #: noise level of the gap: a model whose held-out gap is at most this many noise units has
    #: nothing left that the data can attribute (a perfect model scores ≈ 1)
    gap_noise: float = 1.5
    #: penalty per added parameter on the validated gap (ranking and significance)
    penalty: float = 0.05
    #: weights of the frequency- and the time-domain view in gap² (equal per view, not per
    #: point: each view sees effects the other cannot)
    w_sidf: float = 0.5
    w_time: float = 0.5
    #: a candidate's parameter within this log-distance of an end of its range is at the
    #: bound: the data ask for more than the candidate's physics gives inside its range, so it
    #: is not identified and cannot be significant
    bound_tol: float = 0.01
    #: a candidate parameter whose standard deviation from the SIDF fit exceeds this fraction
    #: of its value is undetermined there and is fitted on the time-domain training window
    undetermined_sd: float = 0.5
    #: explained: no held-out unit lies more than this many spreads above the median of the
    #: other units of its view ...
    outlier_spreads: float = 3.0
    #: ... the spread counted as at least this many noise units
    outlier_min_spread: float = 1.0
    #: one-step lookahead of the forward selection: when no candidate is significant on the
    #: calibrated model although its gap is above the noise level, the best one joins
    #: tentatively and the others are refitted on top of it (two effects that mask each other)
    lookahead: bool = True
    #: fit the training runs' rest values (the holding command and pressures of a stepped-sine
    #: run's rest prelude) with the SIDF, in the calibration and every refit: they carry the
    #: leakage flows at the load pressure, which the SIDF sees only through the damping of
    #: the hydraulic mode, where they trade with the viscous friction
    static_rest: bool = True
    #: defect-correction passes of every training fit (the quasi-linear model's describing-
    #: function error taken out of the training points by a simulation of their runs)
    defect_iterations: int = 1
    #: nominal parameters fitted on the time-domain training window instead of the SIDF, in
    #: the calibration and after every refit: the viscous friction, which the SIDF sees only
    #: through the damping of the hydraulic mode (where it trades with the leakages) while a
    #: large motion sees it directly as the force b·v
    time_calibrated: tuple[str, ...] = ("actuator.b",)
    #: alternatives that share parameters: selecting one removes the others from the pool
    exclusive: tuple[frozenset[str], ...] = (frozenset({"spool-overlap", "spool-underlap"}),)
    #: Ipopt iterations of the calibration's stage fits and of a candidate's training fit
    calibration_max_iter: int = 200
    refit_max_iter: int = 150
    #: the large-amplitude run: the actuator stepped-sine run whose largest segment amplitude
    #: exceeds every other run's by this factor
    large_run_ratio: float = 1.2
    #: held-out horizon of the large run after its training window [s]
    held_horizon: float = 8.0
    #: sampling rate the large run is simulated and compared at [Hz]: its segments are at
    #: 0.5–4 Hz, so 250 Hz keeps ≥ 60 samples per period
    sim_rate: float = 250.0
    #: signals of the time-domain windows in the score: the kinematic ones. The pressures and
    #: the acceleration of a large motion carry the damping that the small-signal calibration
    #: sets, so they would charge a clean model for that compromise
    time_signals: tuple[str, ...] = ("x_m", "x_p")
    #: signals of the step runs, simulated on the calibrated and the final model and reported,
    #: not scored (a proportional loop's steps can end in a limit cycle whose phase is not
    #: reproducible sample by sample)
    step_signals: tuple[str, ...] = ("x_p", "x_m", "dp")
    #: points of the coarse log grid of a time-domain parameter search: a parameter that sets
    #: a large-signal limit (a pump flow) has a narrow valley that a bracketing search from
    #: the range's ends misses
    grid_points: int = 17
    #: bounded-Brent evaluations of a one-parameter time-domain search after its grid
    scalar_max_evals: int = 10
    #: Nelder–Mead evaluations of a several-parameter time-domain search after its grid
    joint_max_evals: int = 80
    #: weight of the prior of an anchored parameter of a joint time-domain search [noise units
    #: per ln² of the factor from its start]: moving it by a factor e must buy one noise unit
    anchor_weight: float = 1.0
    #: a listed line is a candidate while its first resonance lies below this multiple of the
    #: highest frequency of the SIDF points (above it the data see the line as a volume)
    line_visible_factor: float = 2.0


#: the default settings (``diagnose()`` without ``settings``)
DEFAULTS = DiagnosisSettings()
