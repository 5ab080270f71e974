"""Transmission lines in a system: representations, insertion between valve and actuator, and the
exact frequency response of the coupled system (PHYSICS.md §4).

A line runs from a valve port (``valve.A``) to an actuator chamber port (``actuator.A``). How it
enters the model is its *representation*, written as text (model files, ``--lines``):

- ``volume`` — no waves: the valve port is joined to the chamber and the line volume A_l·L is added
  to the chamber's dead volume (``V_10`` for port A, ``V_20`` for port B; PHYSICS.md §3, "dead
  volumes incl. lines if lines are not modelled");
- ``lumped:N`` — :class:`~hydrodesign.components.line.LumpedLine` with N segments, port ``b``
  joined to the chamber (PHYSICS.md §4, lumped alternative);
- ``modal:N`` — :class:`~hydrodesign.components.line.ModalLine` with N modes: line and end
  chamber in one element (seed Appendix D, after PHYSICS.md §4), fed with the chamber volume
  ``V_1``/``V_2`` of the actuator, whose effect ``chamber_compliance`` is then switched off;
- ``exact`` (``exact:dissipative``, ``exact:linear``, ``exact:lossless``) — frequency domain
  only: :func:`exact_frequency_response` cuts the system at the lines, linearises the cut system
  and closes it at each frequency with the exact four-pole of
  :mod:`hydrodesign.components.line_exact`. ``exact`` is the dissipative (Bessel) model.

The exact composition. Each line is replaced by a :class:`LineCut`: on the valve side it imposes
the port pressure (input ``P_i``) and reports the port flow (output ``Q_i``); on the chamber side
it imposes the flow into the chamber (input ``Q_o``) and reports the chamber pressure (output
``P_o``). The valve then computes a flow from pressures and the chamber a pressure from flows,
which is their natural causality, so the cut system has no index problem. Its linear model
``[y; Q_i; P_o] = G(s)·[u; P_i; Q_o]`` is closed at s = jω with the four-pole
``[P_i; Q_i] = [[a11, a12], [a21, a22]]·[P_o; Q_o]`` by one joint linear solve for
(P_i, Q_o, Q_i, P_o) of every line. This is the hybrid form P_o = (P_i − a12 Q_o)/a11,
Q_i = a21 P_o + a22 Q_o solved simultaneously, without dividing by a11 = cosh Γ (which vanishes
on the jω axis for a lossless line at ω = (k − ½)πc/L).

The operating point of the cut system comes from the same system with each cut in its static
form (effect ``static`` of :class:`LineCut`: P_i − P_o = R·Q, Q_i = Q_o with R = 8μL/(πr⁴) the
laminar resistance, the static limit of the linear and dissipative four-poles, 0 if lossless);
the states, inputs and the cut pressures/flows of that trim are the linearisation point.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .components.line_exact import MODELS as EXACT_MODELS
from .components.line_exact import LineGeometry, four_pole
from .core import Component, Effect, ModelError, System, nonnegative
from .core.frequency import FrequencyResponse, freqresp
from .errors import InputError

TIME_DOMAIN = ("volume", "lumped", "modal")
KINDS = (*TIME_DOMAIN, "exact")
SPEC_HELP = "exact | exact:lossless|linear|dissipative | modal:N | lumped:N | volume"

#: Actuator chamber port -> (dead-volume parameter, chamber-volume output) of
#: :class:`~hydrodesign.components.actuator.Actuator` (PHYSICS.md §3: V₁ = V₁₀ + A₁x, ...).
CHAMBERS: dict[str, tuple[str, str]] = {"A": ("V_10", "V_1"), "B": ("V_20", "V_2")}
ACTUATOR_KIND = "actuator"


# ---- representations ------------------------------------------------------------------------
@dataclass(frozen=True)
class Representation:
    """How a line enters a model: ``kind`` in :data:`KINDS`, ``n`` segments/modes (lumped,
    modal), ``friction`` the four-pole model of ``exact`` (one of ``line_exact.MODELS``)."""

    kind: str
    n: int = 0
    friction: str = "dissipative"

    def __str__(self) -> str:
        if self.kind in ("lumped", "modal"):
            return f"{self.kind}:{self.n}"
        if self.kind == "exact":
            return "exact" if self.friction == "dissipative" else f"exact:{self.friction}"
        return self.kind

    @property
    def time_domain(self) -> bool:
        return self.kind in TIME_DOMAIN


#: The most segments of ``lumped:N`` and modes of ``modal:N`` per line: each adds two states per
#: line, and past 32 modes the modal line's highest modes make the linearisation overflow
#: (NaN at 64 on the default model).
MAX_N = {"lumped": 256, "modal": 32}

_SPEC = re.compile(r"^\s*([a-z]+)\s*(?::\s*([A-Za-z0-9]+)\s*)?$")


def parse_representation(text: str | Representation, where: str = "--lines") -> Representation:
    """``"modal:4"`` -> Representation; InputError naming ``where`` for anything else."""
    if isinstance(text, Representation):
        return text
    m = _SPEC.match(str(text)) if isinstance(text, str) else None
    kind, arg = (m.group(1), m.group(2)) if m else ("", None)
    if kind in ("lumped", "modal"):
        if (arg is not None and arg.isascii() and arg.isdigit() and len(arg) < 7
                and 1 <= int(arg) <= MAX_N[kind]):
            return Representation(kind, int(arg))
        raise InputError(f"{where}: {text!r}: {kind} needs a whole number from 1 to "
                         f"{MAX_N[kind]}, e.g. {kind}:{8 if kind == 'lumped' else 4}")
    if kind == "volume" and arg is None:
        return Representation("volume")
    if kind == "exact":
        if arg is None:
            return Representation("exact")
        if arg in EXACT_MODELS:
            return Representation("exact", friction=arg)
        raise InputError(f"{where}: {text!r}: unknown friction model '{arg}' of the exact line "
                         f"(known: {', '.join(EXACT_MODELS)})")
    raise InputError(f"{where}: {text!r}: unknown line representation; use {SPEC_HELP}")


# ---- line specifications --------------------------------------------------------------------
@dataclass(frozen=True)
class LineSpec:
    """One line between a valve port and an actuator chamber port (SI).

    ``from_``: the valve-side port (``"valve.A"``); ``to``: the chamber port (``"actuator.A"``);
    ``length``, ``inner_diameter`` [m]; fluid ``rho`` [kg/m³], ``E`` [Pa] (effective bulk
    modulus of the line), ``nu`` [m²/s]; ``representation``; ``sources`` per quantity.
    """

    name: str
    from_: str
    to: str
    length: float
    inner_diameter: float
    representation: Representation = Representation("volume")
    rho: float = 870.0
    E: float = 1.4e9
    nu: float = 3.0e-5
    sources: Mapping[str, str] = field(default_factory=dict)

    @property
    def geometry(self) -> LineGeometry:
        return LineGeometry(self.length, self.inner_diameter, self.rho, self.E, self.nu)

    @property
    def volume(self) -> float:
        """Line volume A_l·L [m³]."""
        return self.geometry.volume

    @property
    def chamber(self) -> tuple[str, str]:
        """(actuator component name, chamber port ``A``/``B``) of the ``to`` end."""
        cname, _, port = self.to.partition(".")
        return cname, port

    def params(self) -> dict[str, float]:
        """Parameters of the line components (``components/line.py``)."""
        return {"length": self.length, "inner_diameter": self.inner_diameter,
                "rho": self.rho, "E": self.E, "nu": self.nu}


# ---- the cut used by the exact composition --------------------------------------------------
class LineCut(Component):
    """A line cut open for the exact frequency-domain composition (module docstring).

    Cut (default): port ``a`` (valve side) at the input pressure ``P_i`` (residual
    a.p − P_i), output ``Q_i`` = a.q, the flow into the line; port ``b`` (chamber side) delivers
    the input flow ``Q_o`` into the chamber (residual b.q + Q_o), output ``P_o`` = b.p. Effect
    ``static``: the line at steady state instead, a.p − b.p = R·a.q and a.q + b.q = 0, with R
    the laminar resistance (PHYSICS.md §4, static limit of the four-pole: 8μL/(πr⁴)).
    """

    KIND = "line-cut"
    PARAMETERS = (nonnegative("R", "Pa*s/m^3", 0.0, "static (laminar) resistance of the line, "
                              "8μL/(πr⁴)", source="PHYSICS.md §4"),)
    EFFECTS = (Effect("static", False, "steady-state line (for the operating point)"),)

    def build(self) -> None:
        a = self.port("a", "valve end of the line", p_nominal=1e7, q_nominal=1e-3, p_start=1e7)
        b = self.port("b", "chamber end of the line", p_nominal=1e7, q_nominal=1e-3,
                      p_start=1e7)
        if self.on("static"):
            self.residual("laminar pressure drop", a.p - b.p - self.par("R") * a.q)
            self.residual("flow through", a.q + b.q)
        else:
            p_i = self.input("P_i", "Pa", "pressure imposed at the valve end", nominal=1e7,
                             default=1e7)
            q_o = self.input("Q_o", "m^3/s", "flow imposed into the chamber", nominal=1e-3)
            self.residual("valve-end pressure", a.p - p_i)
            self.residual("chamber-end flow", b.q + q_o)
            self.output("Q_i", "m^3/s", "flow into the line at the valve end", a.q, nominal=1e-3)
            self.output("P_o", "Pa", "pressure at the chamber end", b.p, nominal=1e7)


# ---- insertion ------------------------------------------------------------------------------
def _copy(c: Component, effects: Mapping[str, bool] | None = None,
          **values: float) -> Component:
    """A new instance of ``c`` with some effects or parameter values changed, sources kept."""
    new = type(c)(c.name, effects={**c.effects, **(effects or {})}, **{**c.values, **values})
    new.sources.update(c.sources)
    return new


def _check_line(system: System, line: LineSpec) -> None:
    for end, ref in (("from", line.from_), ("to", line.to)):
        cname, _, port = ref.partition(".")
        comp = system.components.get(cname)
        if comp is None or port not in comp.ports:
            raise ModelError(f"line {line.name}: {end} = '{ref}' is not a hydraulic port "
                             f"'component.port' of the system")
    cname, port = line.chamber
    if system.components[cname].KIND != ACTUATOR_KIND or port not in CHAMBERS:
        raise ModelError(f"line {line.name}: to = '{line.to}' must be a chamber port "
                         f"(A or B) of an actuator")
    if line.name in system.components:
        raise ModelError(f"line {line.name}: a component of that name exists already")


def insert_lines(system: System, lines: Sequence[LineSpec],
                 override: str | Representation | None = None,
                 name: str | None = None) -> System:
    """A new System: ``system`` (which must not yet join the lines' ends) with every line in its
    representation (``override``, if given, for all). For ``exact`` the lines become
    :class:`LineCut` components (use :func:`exact_frequency_response`, not a time analysis).
    Components of ``system`` are not changed (an actuator whose dead volume or effects change is
    copied)."""
    rep_all = None if override is None else parse_representation(override)
    comps = dict(system.components)
    new_hyd: list[tuple[str, str]] = []
    new_sig: list[tuple[str, str]] = []
    added: list[Component] = []
    extra_volume: dict[tuple[str, str], float] = {}
    modal_chambers: dict[str, set[str]] = {}
    for line in lines:
        _check_line(system, line)
        rep = rep_all or line.representation
        cname, port = line.chamber
        if rep.kind == "volume":
            new_hyd.append((line.from_, line.to))
            key = (cname, CHAMBERS[port][0])
            extra_volume[key] = extra_volume.get(key, 0.0) + line.volume
            continue
        if rep.kind == "exact":
            comp: Component = LineCut(line.name)
        elif rep.kind == "lumped":
            from .components.line import LumpedLine

            comp = LumpedLine(line.name, segments=rep.n, **line.params())
        else:
            from .components.line import ModalLine

            comp = ModalLine(line.name, modes=rep.n, **line.params())
            new_sig.append((f"{cname}.{CHAMBERS[port][1]}", f"{line.name}.V_c"))
            modal_chambers.setdefault(cname, set()).add(port)
        comp.sources.update(line.sources)
        added.append(comp)
        new_hyd += [(line.from_, f"{line.name}.a"), (f"{line.name}.b", line.to)]
    for cname, ports in modal_chambers.items():
        if ports != set(CHAMBERS):
            raise ModelError(f"actuator {cname}: a modal line holds its chamber, so both "
                             f"chambers ({', '.join(CHAMBERS)}) need modal lines (got "
                             f"{', '.join(sorted(ports))})")
    for cname in {c for c, _ in extra_volume} | set(modal_chambers):
        old = comps[cname]
        values = {p: old.values[p] + dv for (c, p), dv in extra_volume.items() if c == cname}
        effects = {"chamber_compliance": False} if cname in modal_chambers else None
        comps[cname] = _copy(old, effects, **values)
        for (c, p), dv in extra_volume.items():
            if c == cname:
                comps[cname].sources[p] = (f"{old.sources.get(p, '')}; + line volume "
                                           f"{dv * 1e3:.4g} L (lines as volume)")
    out = System(name or system.name, [*comps.values(), *added], aliases=dict(system.aliases),
                 trim_free=list(system.trim_free))
    out.hydraulic = list(system.hydraulic)
    out.signals = list(system.signals)
    for a, b in new_hyd:
        out.connect(a, b)
    for a, b in new_sig:
        out.connect(a, b)
    return out


# ---- the exact composition ------------------------------------------------------------------
@dataclass
class ExactResult:
    """The exact-line FRF plus what it was computed from: ``response``; ``cut_dae`` and
    ``operating_point`` of the cut system; ``friction`` of the four-poles."""

    response: FrequencyResponse
    cut_dae: Any
    operating_point: Any
    friction: str


def _cut_operating_point(static_dae, static_op, cut_dae, lines: Sequence[LineSpec]):
    """The operating point of the cut system from the trim of the static one (same states)."""
    from .core.trim import OperatingPoint, consistent_algebraics

    sx = dict(zip(static_dae.state_names, static_op.x, strict=True))
    x = np.array([sx[n] for n in cut_dae.state_names])
    su = dict(zip(static_dae.input_names, static_op.u, strict=True))
    for line in lines:
        su[f"{line.name}.P_i"] = static_op.value(f"{line.name}.a.p")
        su[f"{line.name}.Q_o"] = -static_op.value(f"{line.name}.b.q")
    u = np.array([su[n] for n in cut_dae.input_names])
    sz = dict(zip(static_dae.algebraic_names, static_op.z, strict=True))
    z_guess = np.array([sz.get(s.name, s.start) for s in cut_dae.algebraics])
    p = np.asarray(cut_dae.p_values, dtype=float)
    z = consistent_algebraics(cut_dae, x, u, p, z_guess=z_guess)
    return OperatingPoint(cut_dae, x, z, u, p, fixed=dict(static_op.fixed))


def exact_frequency_response(system: System, lines: Sequence[LineSpec], input: str,
                             output: str, f_hz: Iterable[float],
                             at: Mapping[str, float] | None = None,
                             free: Iterable[str] | None = None,
                             friction: str = "dissipative", label: str = "") -> ExactResult:
    """FRF ``output``/``input`` of ``system`` with ``lines`` as exact four-poles (module
    docstring). ``system`` must not yet join the lines' ends (a model file's base system,
    ``ModelInfo.base``); ``at``/``free`` as for :func:`~hydrodesign.core.trim.trim`;
    ``friction`` one of ``line_exact.MODELS``. ``output`` may be any named variable of the cut
    system except the lines' own."""
    from .core.linearise import linearise
    from .core.trim import trim

    if friction not in EXACT_MODELS:
        raise InputError(f"exact line model: unknown friction '{friction}' (known: "
                         f"{', '.join(EXACT_MODELS)})")
    f_hz = np.asarray(list(f_hz), dtype=float)
    if np.any(f_hz <= 0):
        raise ValueError("exact line FRF: frequencies must be positive")
    static = insert_lines(system, lines, "exact")
    for line in lines:
        R = line.geometry.laminar_resistance if friction != "lossless" else 0.0
        static.replace(LineCut(line.name, effects={"static": True}, R=R))
    static_dae = static.flatten()
    static_op = trim(static_dae, at=at, free=free)

    cut_dae = insert_lines(system, lines, "exact").flatten()
    op = _cut_operating_point(static_dae, static_op, cut_dae, lines)
    u_name = cut_dae.canonical(input)
    y_name = cut_dae.canonical(output)
    w_names = [n for line in lines for n in (f"{line.name}.P_i", f"{line.name}.Q_o")]
    v_names = [n for line in lines for n in (f"{line.name}.Q_i", f"{line.name}.P_o")]
    ss = linearise(cut_dae, op, inputs=[u_name, *w_names], outputs=[y_name, *v_names])
    A, B, C, D = (np.asarray(m, dtype=float) for m in (ss.A, ss.B, ss.C, ss.D))
    G = freqresp(A, B, C, D, f_hz)  # (1 + 2m, 1 + 2m, n_f)

    m = len(lines)
    s = 2j * np.pi * f_hz
    poles = [four_pole(line.geometry, s, friction) for line in lines]
    z0 = np.array([line.geometry.Z0 for line in lines])
    h = np.empty(f_hz.size, dtype=complex)
    for k in range(f_hz.size):
        # unknowns xi = [w; v], w = (P_i, Q_o)_l, v = (Q_i, P_o)_l; flows scaled by Z0
        scale_w = np.ravel([[1.0, 1.0 / z] for z in z0])
        scale_v = np.ravel([[1.0 / z, 1.0] for z in z0])
        Gvw = G[1:, 1:, k] * scale_w[None, :] / scale_v[:, None]
        Gvu = G[1:, 0, k] / scale_v
        M = np.zeros((4 * m, 4 * m), dtype=complex)
        rhs = np.zeros(4 * m, dtype=complex)
        M[:2 * m, :2 * m] = -Gvw
        M[:2 * m, 2 * m:] = np.eye(2 * m)
        rhs[:2 * m] = Gvu
        for j in range(m):
            a11, a12, a21, a22 = (e[k] for e in poles[j])
            Pi, Qo, Qi, Po = 2 * j, 2 * j + 1, 2 * m + 2 * j, 2 * m + 2 * j + 1
            r1, r2 = 2 * m + 2 * j, 2 * m + 2 * j + 1
            # P_i − a11 P_o − a12 Q_o = 0 and Q_i − a21 P_o − a22 Q_o = 0 (Q scaled by Z0)
            M[r1, Pi], M[r1, Po], M[r1, Qo] = 1.0, -a11, -a12 / z0[j]
            M[r2, Qi], M[r2, Po], M[r2, Qo] = 1.0, -a21 * z0[j], -a22
        xi = np.linalg.solve(M, rhs)
        w = xi[:2 * m] * scale_w
        h[k] = G[0, 0, k] + G[0, 1:, k] @ w
    fr = FrequencyResponse(f_hz, h, input, output, label or f"exact lines ({friction})")
    return ExactResult(fr, cut_dae, op, friction)


def frequency_response(model, input: str, output: str, f_hz: Iterable[float],
                       at: Mapping[str, float] | None = None,
                       free: Iterable[str] | None = None,
                       exact: Representation | None = None) -> FrequencyResponse:
    """FRF ``output``/``input`` of a loaded model (a :class:`~hydrodesign.modelfile.ModelInfo`)
    at its trim (``at``, ``free`` as for :func:`~hydrodesign.core.trim.trim`).

    ``exact=None``: the state-space response of ``model.dae`` (its lines in their time-domain
    representations) linearised at the trim; ``exact`` a frequency-domain representation
    (``exact:...``): :func:`exact_frequency_response` of ``model.base`` with ``model.lines``
    as four-poles."""
    if exact is not None:
        return exact_frequency_response(model.base, model.lines, input, output, f_hz, at=at,
                                        free=free, friction=exact.friction,
                                        label=f"{model.name}, lines {exact}").response
    from .core.frequency import bode
    from .core.linearise import linearise
    from .core.trim import trim

    op = trim(model.dae, at=at, free=free)
    ss = linearise(model.dae, op, inputs=[input], outputs=[output])
    return bode(ss, input, output, f_hz=np.asarray(list(f_hz), dtype=float), label=model.name)


__all__ = ["CHAMBERS", "KINDS", "ExactResult", "LineCut", "LineSpec", "Representation",
           "exact_frequency_response", "frequency_response", "insert_lines",
           "parse_representation"]
