"""The identification procedure of a campaign (PHYSICS.md §5): :func:`identify`.

SIDF of the stepped-sine runs (:mod:`~hydrodesign.identification.sidf`), then the fit in two
stages as the thesis does: the valve parameters on the valve-alone runs
(:mod:`~hydrodesign.identification.valve_stage`: the valve on the small runs first, then with
the pilot-flow limit), then the actuator parameters (and the valve's flow gain) on the
actuator runs and the rest values of the step runs
(:func:`~hydrodesign.identification.points.static_points`), the valve fixed, on the model's
periodic orbits (:mod:`~hydrodesign.identification.orbit_fit`). Then cross-validation of the
fitted non-linear model on the runs not used for fitting
(:mod:`~hydrodesign.identification.validate`), the fitted model's describing function from
its periodic steady state against the measured SIDF, the physical reconstruction
(:mod:`~hydrodesign.identification.reconstruct`) and the valve's internal leakage.

Stage one fits the pilot sections, the main-loop gain, the pilot flow gain that fades with the
opening (``valve.r_pg``, ``valve.y_pg``, effect ``pilot_flow_gain`` of the nominal model) and
the pilot-flow limit (``valve.v_m_max``), both through their describing function at the
spool amplitude of each point; stage two the flow gain, bulk modulus, mass, friction,
bearing leakage and the spool's radial clearance (``valve.c_rm``).
"""

from __future__ import annotations

import json
import re
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from ..errors import InputError

VALVE_PARAMETERS = ("valve.f_p1", "valve.zeta_p1", "valve.f_p2", "valve.zeta_p2", "valve.K_i",
                    "valve.v_m_max", "valve.r_pg", "valve.y_pg")
ACTUATOR_PARAMETERS = ("valve.h_m", "actuator.E", "actuator.M", "actuator.b", "actuator.C_lb",
                       "valve.c_rm", "valve.G_m", "actuator.C_li")


@dataclass
class Identification:
    """The result of :func:`identify`.

    ``params`` and ``uncertainty`` (one standard deviation) map qualified names to SI values;
    ``start`` holds the model's values before the fit. ``fit`` has ``runs`` (per run: weighted
    RMS residual, largest dB / degree error, points) and ``stages`` (per stage: converged,
    status, iterations, cost, s², parameters at a bound, seconds, and ``orbit`` for a stage
    fitted on the periodic orbits). With cross-validation: ``validation`` (per held-out run and
    signal: NRMSE), ``cycles`` (per step run that limit-cycles and signal: ``frequency_hz`` and
    ``amplitude``, [rig, model], :func:`~hydrodesign.identification.validate.\
sustained_oscillation`) and ``frf_check`` (per stepped-sine run and output: the largest dB and
    degree errors up to 100 Hz of the fitted model's describing function from its periodic
    steady state, :func:`~hydrodesign.identification.validate.frf_check`).
    ``internal_leakage``: ``stated``, ``nominal``, ``identified`` (m³/s, spool centred, ports
    blocked, :func:`~hydrodesign.identification.reconstruct.valve_internal_leakage`) or None;
    ``reconstruction``: :func:`~hydrodesign.identification.reconstruct.reconstruct` or None.

    The objects behind them: ``stages`` (label, :class:`~hydrodesign.identification.fit.\
FitResult`), ``validations`` (run → validation result), ``dae`` (the fitted model),
    ``table`` (the SIDF table) and ``model_text`` (the model file that was fitted).
    """

    campaign: str
    model: str
    fit_runs: list[str]
    params: dict[str, float]
    uncertainty: dict[str, float]
    start: dict[str, float]
    fit: dict[str, Any]
    converged: bool
    internal_leakage: dict[str, float | None] | None
    model_text: str
    validation: dict[str, dict[str, float]] | None = None
    cycles: dict[str, dict] | None = None
    frf_check: dict[str, dict] | None = None
    reconstruction: dict[str, float] | None = None
    stages: list[tuple[str, Any]] = field(default_factory=list, repr=False)
    validations: dict[str, Any] = field(default_factory=dict, repr=False)
    dae: Any = field(default=None, repr=False)
    table: Any = field(default=None, repr=False)

    @property
    def at_bound(self) -> set[str]:
        """The fitted parameters that ended at a bound of their stage."""
        return {k for _, r in self.stages for k in r.at_bound}

    def as_dict(self) -> dict[str, Any]:
        """The JSON form: ``campaign``, ``model``, ``fit_runs``, ``params``, ``uncertainty``,
        ``start``, ``fit``, ``converged``; with cross-validation ``validation``, ``cycles``,
        ``frf_check``; ``internal_leakage``; ``reconstruction`` when there is one."""
        out: dict[str, Any] = {
            "campaign": self.campaign, "model": self.model, "fit_runs": self.fit_runs,
            "params": self.params, "uncertainty": self.uncertainty, "start": self.start,
            "fit": self.fit, "converged": self.converged}
        if self.validation is not None:
            out["validation"] = self.validation
            out["cycles"] = self.cycles
            out["frf_check"] = self.frf_check
        out["internal_leakage"] = self.internal_leakage
        if self.reconstruction is not None:
            out["reconstruction"] = self.reconstruction
        return out

    def fitted_model_text(self, source: str, where: str = "the fitted model") -> str:
        """The fitted model file: :attr:`model_text` with the fitted values, each with
        ``source``; refused (InputError naming ``where``) if it does not load."""
        from ..modelfile import loads_model

        units = {s.name: s.unit for s in self.dae.parameters}
        fitted = fitted_model_text(self.model_text, self.params, units, source)
        loads_model(fitted, where)
        return fitted


def default_fit_runs(campaign) -> list[str]:
    """Every valve-alone stepped-sine run (the largest amplitudes carry the pilot-flow limit)
    and the actuator stepped-sine runs at the most frequent piston position except the one
    with the largest excitation (held out with every other run)."""
    def size(r) -> float:
        return max((s.amplitude for s in r.segments), default=r.amplitude or 0.0)

    out: list[str] = []
    for setup in ("valve", "actuator"):
        runs = campaign.runs_of(setup, "stepped-sine")
        if setup == "actuator" and runs:
            pos = Counter(round(r.piston_position or 0.0, 4) for r in runs).most_common(1)[0][0]
            runs = [r for r in runs if round(r.piston_position or 0.0, 4) == pos]
        if setup == "actuator" and len(runs) > 1:
            runs.remove(max(runs, key=size))
        out += [r.file for r in runs]
    return out


def identify(campaign, model: str | None = None, *, where: str | None = None,
             fit_runs: list[str] | None = None, validation: bool = True,
             progress: Callable[[str], None] | None = None,
             orbit_passes: int | None = None) -> Identification:
    """Identify ``model`` (model-file text; default: the nominal model of the campaign's
    ``[rig]``, :func:`~hydrodesign.identification.rig_model.model_from_campaign`) from
    ``campaign``; ``where`` names the model in messages. ``fit_runs``: the run files fitted
    (default :func:`default_fit_runs`), the others held out for cross-validation (skipped with
    ``validation=False``). ``progress(message)`` is told each step (the fits, the
    cross-validation, each run's model SIDF).

    The actuator stage is fitted on the model's periodic orbits (the quasi-linear fit, then
    passes of its correction to the orbits, at most ``orbit_passes``, default
    :data:`~hydrodesign.identification.orbit_fit.ORBIT_PASSES`), with the chamber pressures
    p_1, p_2 among its outputs; ``orbit_passes=0``: the quasi-linear fit alone, without them
    (its describing function of the chambers' common mode is off where the spool swings
    through its null region)."""
    from ..modelfile import loads_model
    from . import orbit_fit as of
    from .rig_model import model_from_campaign
    from .sidf import estimate_sidf

    def say(message: str) -> None:
        if progress is not None:
            progress(message)

    if model is None:
        model = model_from_campaign(campaign)
        where = where or f"nominal model of {campaign.path or campaign.name}"
    where = where or "model"
    system, info = loads_model(model, where)
    dae = info.dae
    assert dae is not None
    known = {r.file for r in campaign.runs}
    runs = list(fit_runs) if fit_runs else default_fit_runs(campaign)
    for r in runs:
        if r not in known:
            raise InputError(f"--fit-runs: {r!r} is not a run of the campaign "
                             f"({', '.join(sorted(known))})")
    table = estimate_sidf(campaign)
    passes = of.ORBIT_PASSES if orbit_passes is None else int(orbit_passes)
    stages, orbit, current = _fit_stages(campaign, table, dae, runs, passes, say)
    if not stages:
        raise InputError(f"{where}: no SIDF points to fit in the runs {runs}")
    params = {k: v for _, r in stages for k, v in r.params.items()}
    result = Identification(
        campaign=campaign.path or campaign.name, model=where, fit_runs=runs, params=params,
        uncertainty={k: v for _, r in stages for k, v in r.uncertainty.items()},
        start={k: float(dae.parameter_value(k)) for k in params},
        fit={"runs": {k: v.as_dict() for _, r in stages for k, v in r.residuals.items()},
             "stages": {lab: {
                 "converged": r.converged, "status": r.status, "iterations": r.iterations,
                 "cost": r.cost, "sigma2": r.sigma2, "at_bound": r.at_bound,
                 "seconds": r.seconds, "uncertainty_local": r.uncertainty_local,
                 "profile": {k: list(v) for k, v in r.profile.items()},
                 **({"orbit": orbit[lab]} if lab in orbit else {})}
                 for lab, r in stages}},
        converged=all(r.converged for _, r in stages)
        and all(o["converged"] for o in orbit.values()),
        internal_leakage=internal_leakage(campaign, system, params), model_text=model,
        stages=stages, dae=current, table=table)
    if validation:
        _cross_validate(result, campaign, say)
    act = campaign.runs_of("actuator")
    if act and "actuator.E" in current.parameter_names:
        from .reconstruct import reconstruct

        pos = float(act[0].piston_position or 0.5 * current.parameter_value("actuator.stroke"))
        result.reconstruction = reconstruct(current, pos, nominal=dae)
    return result


def _fit_stages(campaign, table, dae, runs: list[str], passes: int,
                say: Callable[[str], None]) -> tuple[list[tuple[str, Any]], dict, Any]:
    """(stages, orbit logs, fitted DAE): the valve stage, then the actuator stage, each on
    its runs among ``runs`` and with the parameters of its list that the model uses."""
    from . import orbit_fit as of
    from .fit import GreyBoxFit
    from .points import fit_points, static_points
    from .valve_stage import fit_valve_stage

    by_file = {r.file: r for r in campaign.runs}
    stages: list[tuple[str, Any]] = []
    orbit: dict[str, dict] = {}
    current = dae
    for setup, names in (("valve", VALVE_PARAMETERS), ("actuator", ACTUATOR_PARAMETERS)):
        chosen = [r for r in runs if by_file[r].setup == setup]
        names = [n for n in names if n in current.parameter_names and current.uses(n)]
        if not chosen or not names:
            continue
        on_orbits = setup == "actuator" and passes > 0
        pts = (fit_points(campaign, table, runs=chosen, outputs={setup: of.ORBIT_OUTPUTS},
                          distortion_max=of.ORBIT_DISTORTION_MAX) if on_orbits
               else fit_points(campaign, table, runs=chosen))
        if not pts:
            continue
        say(f"{setup} fit: {len(pts)} SIDF points")
        if setup == "valve":
            # the valve first on the small runs, then with the pilot-flow limit over its
            # wide range (valve_stage), from the pre-fit's start only
            res, _, current = fit_valve_stage(current, pts, names, model_start=False,
                                              bounds_about="start")
        else:
            # the rest values of the step runs (chamber pressures, holding command) carry
            # the valve's null leakage and the bearing leakage (points.StaticPoint)
            fit = GreyBoxFit(current, pts, names, statics=static_points(campaign))
            # on the orbits: the quasi-linear optimum in the NLP the orbit passes correct
            res = fit.solve(correction=fit.no_correction() if on_orbits else None)
            if not on_orbits:
                res = fit.with_profile(res)
            if on_orbits and res.converged:
                say(f"{setup} fit: quasi-linear optimum; now on the periodic "
                    f"orbits of {len(chosen)} runs")
                res, log, settled = of.orbit_fit(fit, res, by_file, passes, say)
                orbit[setup] = {"passes": len(log), "converged": settled,
                                "step_sigma": [p.step_sigma for p in log],
                                "defect_np": [p.defect for p in log],
                                "no_orbit": [p.no_orbit for p in log]}
        stages.append((setup, res))
        current = current.with_parameters(**res.params)
    return stages, orbit, current


def _cross_validate(result: Identification, campaign, say: Callable[[str], None]) -> None:
    """Fill ``validation``, ``cycles`` and ``frf_check`` of ``result``: the held-out runs
    simulated, and every stepped-sine run, fitted or held out, as the model's describing
    function from its periodic steady state per segment against the measured SIDF."""
    from .validate import cross_validate, frf_check, model_frf

    held = [r.file for r in campaign.runs if r.file not in result.fit_runs]
    say(f"cross-validation: simulating {len(held)} held-out runs")
    vals = cross_validate(result.dae, campaign, held)
    result.validations = vals
    result.validation = {k: v.nrmse for k, v in vals.items()}
    result.cycles = {k: v.cycles_dict() for k, v in vals.items() if v.cycles}
    sines = [r for r in campaign.runs if r.excitation == "stepped-sine"]
    result.frf_check = {}
    for k, r in enumerate(sines, start=1):
        say(f"model SIDF [{k}/{len(sines)}] {r.file}: periodic orbits of "
            f"{len(r.segments)} segments")
        result.frf_check[r.file] = frf_check(*model_frf(result.dae, r, campaign.sample_rate))


def internal_leakage(campaign, system, params: dict[str, float]) -> dict | None:
    """The valve's internal leakage as its datasheet states it (spool centred, ports blocked,
    supply to return pressure), of the nominal and of the identified valve, beside the
    campaign's ``valve.internal_leakage`` when it states one [m³/s]; None without a valve
    component named ``valve`` or without the supply facts."""
    from .reconstruct import valve_internal_leakage

    valve = system.components.get("valve")
    p_s, p_t = (campaign.rig.get(k) for k in ("supply.pressure", "supply.return_pressure"))
    if valve is None or not {"P", "T", "A", "B"} <= set(valve.ports) or \
            not isinstance(p_s, float) or not isinstance(p_t, float):
        return None
    stated = campaign.rig.get("valve.internal_leakage")
    return {"stated": stated if isinstance(stated, float) else None,
            "nominal": valve_internal_leakage(valve, p_s, p_t),
            "identified": valve_internal_leakage(valve, p_s, p_t, params)}


def fitted_model_text(text: str, params: dict[str, float], units: dict[str, str],
                      source: str) -> str:
    """``text`` (a model file) with the parameters ``params`` (qualified names, SI) set to the
    fitted values: the line ``name = ...`` of ``[components.C.parameters]`` is replaced, or
    added under that header."""
    from ..units import format_quantity

    lines = text.splitlines()
    for qname, value in params.items():
        comp, local = qname.split(".", 1)
        entry = (f'{local} = {{ value = "{format_quantity(value, units[qname])}", '
                 f'source = {json.dumps(source)} }}')
        header = f"[components.{comp}.parameters]"
        try:
            h = next(i for i, ln in enumerate(lines) if ln.strip() == header)
        except StopIteration:
            raise InputError(f"--out: the model has no {header} table for {qname}") from None
        end = next((i for i in range(h + 1, len(lines)) if lines[i].lstrip().startswith("[")),
                   len(lines))
        pat = re.compile(rf"^\s*{re.escape(local)}\s*=")
        hit = next((i for i in range(h + 1, end) if pat.match(lines[i])), None)
        if hit is None:
            lines.insert(h + 1, entry)
        else:
            lines[hit] = entry
    return "\n".join(lines) + "\n"
