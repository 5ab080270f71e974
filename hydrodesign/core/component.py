"""Components: named variables, parameters and equations written once as CasADi expressions.

A component is its physics and nothing else (Modelica style). It declares

- **parameters** (class attribute ``PARAMETERS``): name, SI unit, default, meaning, source;
  they stay *symbolic* in the equations so that identification and design can treat them as
  decision variables, while analyses substitute the numeric values;
- **effects** (class attribute ``EFFECTS``): structural switches (Python booleans) that turn a
  physical effect of the thesis on or off where it is written, and nowhere else;
- **states**, **algebraic variables**, **inputs**, **outputs** and **hydraulic ports**
  (pressure/flow pairs, flow positive *into* the component);

and writes, in :meth:`Component.build`, one ODE per state and one residual per algebraic
variable and per port. The kernel knows no hydraulics: a port is just a pair of algebraic
unknowns (``p`` in Pa, ``q`` in m³/s) that the system connects.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import ClassVar

import casadi as ca

Symbol = ca.SX


@dataclass(frozen=True)
class Parameter:
    """A physical parameter: SI ``unit`` (pint syntax), ``default`` in SI, ``meaning``, ``source``.

    ``lower``/``upper`` are the physically possible range (inclusive); a model file with a value
    outside it is refused.
    """

    name: str
    unit: str
    default: float
    meaning: str
    source: str = "assumed"
    lower: float | None = None
    upper: float | None = None

    def check(self, value: float) -> str | None:
        """Return why ``value`` is impossible for this parameter, or None if it is fine."""
        if not math.isfinite(value):
            return f"{self.name} must be a finite number, got {value}"
        if self.lower == POSITIVE and value <= 0:
            return f"{self.name} = {value:g} {self.unit} must be positive"
        if self.lower is not None and value < self.lower:
            return (f"{self.name} = {value:g} {self.unit} is below its physical minimum "
                    f"{self.lower:g}")
        if self.upper is not None and value > self.upper:
            return (f"{self.name} = {value:g} {self.unit} is above its physical maximum "
                    f"{self.upper:g}")
        return None


def positive(name: str, unit: str, default: float, meaning: str, source: str = "assumed",
             upper: float | None = None) -> Parameter:
    """A parameter that must be strictly positive (a volume, a mass, a length, ...)."""
    return Parameter(name, unit, default, meaning, source, lower=POSITIVE, upper=upper)


POSITIVE = math.ulp(0.0)  # the lower bound that marks a strictly positive parameter


def nonnegative(name: str, unit: str, default: float, meaning: str, source: str = "assumed",
                upper: float | None = None) -> Parameter:
    """A parameter that must be zero or positive (a clearance, a leakage coefficient, ...)."""
    return Parameter(name, unit, default, meaning, source, lower=0.0, upper=upper)


@dataclass(frozen=True)
class Effect:
    """A structural switch: a physical effect that can be left out of the equations."""

    name: str
    default: bool
    meaning: str


@dataclass
class Variable:
    """A named state, algebraic variable, input or output of a component (local name)."""

    name: str
    unit: str
    meaning: str
    nominal: float = 1.0
    start: float = 0.0
    symbol: Symbol | None = None
    expr: Symbol | None = None  # outputs only


@dataclass
class Port:
    """A hydraulic port: pressure ``p`` [Pa] and flow ``q`` [m³/s] positive into the component."""

    name: str
    meaning: str
    p: Symbol
    q: Symbol
    p_nominal: float
    q_nominal: float


@dataclass
class Equations:
    """What a component contributes to the flat DAE (all local, unflattened)."""

    ode: dict[str, Symbol] = field(default_factory=dict)
    alg: list[tuple[str, Symbol]] = field(default_factory=list)


class Component:
    """Base class of every physical component.

    Subclasses set ``PARAMETERS`` and ``EFFECTS`` and implement :meth:`build`, in which they
    declare variables with :meth:`state`, :meth:`algebraic`, :meth:`input`, :meth:`port`, read
    parameters with :meth:`par`, and write equations with :meth:`ode`, :meth:`residual` and
    :meth:`output`.

    ``Component(name, effects={...}, **parameters)``: parameters in SI override the defaults.
    """

    PARAMETERS: ClassVar[tuple[Parameter, ...]] = ()
    EFFECTS: ClassVar[tuple[Effect, ...]] = ()
    KIND: ClassVar[str] = "component"

    def __init__(self, name: str, effects: dict[str, bool] | None = None, **parameters: float):
        if not name.isidentifier():
            raise ValueError(f"component name {name!r} must be an identifier")
        self.name = name
        known = {p.name: p for p in self.PARAMETERS}
        unknown = set(parameters) - set(known)
        if unknown:
            raise KeyError(f"{self.KIND} '{name}': unknown parameter(s) {sorted(unknown)}; "
                           f"known: {sorted(known)}")
        self.values: dict[str, float] = {}
        for p in self.PARAMETERS:
            value = float(parameters.get(p.name, p.default))
            why = p.check(value)
            if why:
                raise ValueError(f"{self.KIND} '{name}': {why}")
            self.values[p.name] = value
        self.sources: dict[str, str] = {p.name: p.source for p in self.PARAMETERS}
        known_fx = {e.name: e for e in self.EFFECTS}
        effects = dict(effects or {})
        unknown = set(effects) - set(known_fx)
        if unknown:
            raise KeyError(f"{self.KIND} '{name}': unknown effect(s) {sorted(unknown)}; "
                           f"known: {sorted(known_fx)}")
        self.effects: dict[str, bool] = {e.name: bool(effects.get(e.name, e.default))
                                         for e in self.EFFECTS}
        self.param_symbols: dict[str, Symbol] = {
            p.name: ca.SX.sym(f"{name}.{p.name}") for p in self.PARAMETERS}
        self.time: Symbol = ca.SX.sym(f"{name}.t")
        self.states: dict[str, Variable] = {}
        self.algebraics: dict[str, Variable] = {}
        self.inputs: dict[str, Variable] = {}
        self.outputs: dict[str, Variable] = {}
        self.ports: dict[str, Port] = {}
        self.equations = Equations()
        self.build()
        missing = [s for s in self.states if s not in self.equations.ode]
        if missing:
            raise RuntimeError(f"{self.KIND} '{name}': no ODE for state(s) {missing}")

    # ---- declarations --------------------------------------------------------------------
    def par(self, name: str) -> Symbol:
        """The symbolic parameter ``name`` (its value is substituted by the analyses)."""
        return self.param_symbols[name]

    def numeric(self, expr: Symbol) -> Symbol:
        """``expr`` with this component's symbolic parameters replaced by their values."""
        names = [p.name for p in self.PARAMETERS]
        if not names:
            return ca.SX(expr)
        return ca.substitute(ca.SX(expr), ca.vertcat(*[self.par(n) for n in names]),
                             ca.DM([self.values[n] for n in names]))

    def on(self, effect: str) -> bool:
        """Whether the structural effect ``effect`` is switched on."""
        return self.effects[effect]

    def _declare(self, table: dict[str, Variable], name: str, unit: str, meaning: str,
                 nominal: float, start: float) -> Symbol:
        if name in table or name in self.ports:
            raise ValueError(f"{self.KIND} '{self.name}': '{name}' declared twice")
        if not nominal > 0:
            raise ValueError(f"{self.KIND} '{self.name}': nominal of '{name}' must be > 0")
        sym = ca.SX.sym(f"{self.name}.{name}")
        table[name] = Variable(name, unit, meaning, float(nominal), float(start), sym)
        return sym

    def state(self, name: str, unit: str, meaning: str, nominal: float = 1.0,
              start: float = 0.0) -> Symbol:
        """Declare a differential state; ``nominal`` is its typical magnitude (scaling)."""
        return self._declare(self.states, name, unit, meaning, nominal, start)

    def algebraic(self, name: str, unit: str, meaning: str, nominal: float = 1.0,
                  start: float = 0.0) -> Symbol:
        """Declare an algebraic unknown; write one :meth:`residual` for it."""
        return self._declare(self.algebraics, name, unit, meaning, nominal, start)

    def input(self, name: str, unit: str, meaning: str, nominal: float = 1.0,
              default: float = 0.0) -> Symbol:
        """Declare a signal input (a command, an external force)."""
        return self._declare(self.inputs, name, unit, meaning, nominal, default)

    def port(self, name: str, meaning: str, p_nominal: float = 1e7,
             q_nominal: float = 1e-4, p_start: float = 1e7) -> Port:
        """Declare a hydraulic port; the component must write one residual relating p and q."""
        if name in self.ports or name in self.states or name in self.inputs:
            raise ValueError(f"{self.KIND} '{self.name}': '{name}' declared twice")
        port = Port(name, meaning, ca.SX.sym(f"{self.name}.{name}.p"),
                    ca.SX.sym(f"{self.name}.{name}.q"), p_nominal, q_nominal)
        port.p_start = p_start  # type: ignore[attr-defined]
        self.ports[name] = port
        return port

    # ---- equations -----------------------------------------------------------------------
    def ode(self, state: Symbol, rhs: Symbol) -> None:
        """dx/dt = rhs for the declared state ``state``."""
        name = state.name().split(".", 1)[1]
        if name not in self.states:
            raise KeyError(f"{self.KIND} '{self.name}': '{name}' is not a state")
        if name in self.equations.ode:
            raise ValueError(f"{self.KIND} '{self.name}': two ODEs for '{name}'")
        self.equations.ode[name] = ca.SX(rhs)

    def residual(self, label: str, expr: Symbol) -> None:
        """An algebraic equation 0 = expr (``label`` names it in error messages)."""
        self.equations.alg.append((label, ca.SX(expr)))

    def output(self, name: str, unit: str, meaning: str, expr: Symbol,
               nominal: float = 1.0) -> None:
        """A named output signal, an expression of the component's variables."""
        if name in self.outputs:
            raise ValueError(f"{self.KIND} '{self.name}': output '{name}' declared twice")
        self.outputs[name] = Variable(name, unit, meaning, float(nominal), 0.0, None,
                                      ca.SX(expr))

    def build(self) -> None:  # pragma: no cover - abstract
        """Declare variables and write the equations (subclasses)."""
        raise NotImplementedError

    # ---- description ---------------------------------------------------------------------
    def describe(self) -> dict:
        """A plain-data description: kind, effects, parameters with units and sources."""
        return {
            "kind": self.KIND,
            "doc": (self.__doc__ or "").strip().splitlines()[0] if self.__doc__ else "",
            "effects": dict(self.effects),
            "parameters": {p.name: {"value": self.values[p.name], "unit": p.unit,
                                    "meaning": p.meaning, "source": self.sources[p.name]}
                           for p in self.PARAMETERS},
        }

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.name!r})"
