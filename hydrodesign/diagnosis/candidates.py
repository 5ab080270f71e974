"""The library of candidate unmodelled effects: model extensions with few parameters.

Each :class:`Candidate` switches on physics that already exists in the component library
(never a second copy of an equation) and names the few parameters a refit frees, with their
start values; the grey-box fit (:class:`hydrodesign.identification.fit.GreyBoxFit`) bounds
every fitted parameter to [start/4, 4·start], so the start is the geometric middle of the
plausible range stated per candidate.

- ``spool-overlap`` / ``spool-underlap``: the main-stage lands' under/overlap d_m1..d_m4 of the
  reduced three-stage valve (seed (2.23)–(2.25), ``components/valve/ports.py``), tied to one
  value d for all four lands (a symmetric spool); overlap is d < 0. Seen by the SIDF through
  the equivalent (describing-function) linearisation over the measured spool amplitude
  (``identification.fit._equivalent``): an overlap lowers the flow gain at small amplitudes.
- ``leakage``: laminar internal leakage across the piston Q = C_li (p₁ − p₂)
  (``Actuator`` effect ``internal_leakage``, PHYSICS.md §3).
- ``entrained-air``: free air in the oil, pressure-dependent bulk modulus
  (``Actuator`` effect ``entrained_air``, ``components/fluid.effective_bulk_modulus``).
- ``supply-sag``: the constant supply replaced by an accumulator charged by a
  pressure-compensated pump of limited flow (``components/supply.Accumulator``, PHYSICS.md §8).

The names are the vocabulary of the diagnosis JSON. Effects of the issue's list that are not
here (``line-dynamics``, ``coulomb-friction``, ``valve-saturation``, ``sensor-dynamics``,
``base-compliance``, ``flow-forces``) are not implemented: the SIDF fit linearises at zero mean
velocity, where a smoothed Coulomb sign is a steep damper rather than its describing function,
and the others need new components or line insertion not done here.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping

import casadi as ca

from hydrodesign.components.supply import Accumulator
from hydrodesign.core.system import Dae, System

#: factor range of every fitted parameter about its start (GreyBoxFit's default bounds)
BOUNDS = (0.25, 4.0)


@dataclasses.dataclass(frozen=True)
class Candidate:
    """An unmodelled effect as a model extension.

    ``extend(system)`` changes the System in place (components replaced with an effect switched
    on, or swapped for another component type); ``tie(dae)`` optionally ties parameters in the
    flattened Dae; ``params`` maps the qualified parameters the refit frees to a start-value
    function of the nominal Dae (SI); ``meaning`` is the one-line physical meaning."""

    name: str
    meaning: str
    params: Mapping[str, Callable[[Dae], float]]
    extend: Callable[[System], None]
    tie: Callable[[Dae], Dae] | None = None

    def build(self, system_factory: Callable[[], System]) -> tuple[Dae, dict[str, float]]:
        """The extended Dae and the start values of the candidate's parameters."""
        system = system_factory()
        self.extend(system)
        dae = system.flatten()
        if self.tie is not None:
            dae = self.tie(dae)
        start = {k: float(f(dae)) for k, f in self.params.items()}
        return dae.with_parameters(**start), start


def with_effect(component: str, effect: str, **values: float) -> Callable[[System], None]:
    """``extend`` that rebuilds ``component`` with ``effect`` switched on (other effects and
    parameter values kept, ``values`` overriding)."""

    def extend(system: System) -> None:
        c = system.components[component]
        effects = {**c.effects, effect: True}
        system.replace(type(c)(c.name, effects=effects, **{**c.values, **values}))
    return extend


def tie_lands(valve: str = "valve", stage: str = "m") -> Callable[[Dae], Dae]:
    """``tie`` that makes the four lands' under/overlaps of ``valve`` one parameter
    (``d_{stage}1`` used for all four: a symmetric spool)."""

    def tie(dae: Dae) -> Dae:
        idx = [dae.kind_of(f"{valve}.d_{stage}{i}")[1] for i in range(1, 5)]
        old = ca.vertcat(*[dae.p[i] for i in idx[1:]])
        new = ca.vertcat(*[dae.p[idx[0]]] * 3)

        def sub(e: ca.SX) -> ca.SX:
            return ca.substitute(e, old, new)
        return dataclasses.replace(dae, f=sub(dae.f), g=sub(dae.g), h=sub(dae.h),
                                   explicit={k: sub(v) for k, v in dae.explicit.items()})
    return tie


def _lands(sign: float) -> Callable[[Dae], float]:
    # 1 % of the main-spool stroke: range 0.25 … 4 % of the stroke
    return lambda dae: sign * 0.01 * dae.parameter_value("valve.x_m_max")


def _supply_sag(system: System) -> None:
    """Swap the pressure source for an accumulator of the same setting: p_set = p_s with the
    compensator band of 5 bar above the nominal supply (so that the zero-draw pressure is the
    listed one), a 10 L accumulator precharged to 0.6 p_s (Accumulator defaults, assumed)."""
    old = system.components["supply"]
    p_s = old.values["p_s"]
    dp_comp = 5e5
    system.replace(Accumulator("supply", p_set=p_s + 0.5 * dp_comp, dp_comp=dp_comp,
                               p_0=0.6 * p_s, Q_max=60.0 / 60000.0))


LIBRARY: dict[str, Candidate] = {c.name: c for c in (
    Candidate("spool-overlap", "the main-spool lands overlap the ports by d (dead band of "
              "the flow gain around centre); d in 0.25 … 4 % of the spool stroke",
              {"valve.d_m1": _lands(-1.0)}, lambda s: None, tie_lands()),
    Candidate("spool-underlap", "the main-spool lands underlap the ports by d (flow gain and "
              "pressure-flow coefficient raised around centre); d in 0.25 … 4 % of the stroke",
              {"valve.d_m1": _lands(1.0)}, lambda s: None, tie_lands()),
    Candidate("leakage", "laminar leakage across the piston, Q = C_li (p1 - p2), C_li in "
              "5e-13 … 8e-12 m^3/(s Pa)",
              {"actuator.C_li": lambda d: 2e-12},
              with_effect("actuator", "internal_leakage")),
    Candidate("entrained-air", "free air in the oil lowers the bulk modulus at low pressure; "
              "air fraction at 1 bar in 0.1 … 1.6 %",
              {"actuator.alpha_air": lambda d: 0.004},
              with_effect("actuator", "entrained_air")),
    Candidate("supply-sag", "the supply is an accumulator fed by a pump of limited flow "
              "Q_max (15 … 240 L/min): the supply pressure sags at large flows",
              {"supply.Q_max": lambda d: 60.0 / 60000.0}, _supply_sag),
)}
