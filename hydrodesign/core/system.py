"""Composition of components into one flat semi-explicit DAE (Drake ``DiagramBuilder`` style).

``System(name, components)`` with ``connect("valve.A", "line_1.a")`` for hydraulic ports (a node:
equal pressures, flows summing to zero) and ``connect("valve.x_m", "sensor.x")`` for signals (an
output drives an input). :meth:`System.flatten` returns a :class:`Dae`

    dx/dt = f(x, z, u, p, t),   0 = g(x, z, u, p, t),   y = h(x, z, u, p, t)

in which every port variable and every algebraic unknown that some equation gives explicitly
(``p_a = p_b``, ``q = Φ(p)``, ``p = P_state``) has been eliminated symbolically (alias
elimination). What stays in ``z`` is a genuine algebraic loop, such as the main-spool pressures of
the three-stage valve (seed Appendix B); when nothing stays the system is an ODE.

The kernel knows no hydraulics: a port is a (p, q) pair and nothing more.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from .component import Component, Variable


class ModelError(ValueError):
    """A model that cannot be composed (bad connection, structural singularity, unknown name)."""


@dataclass
class Signal:
    """Metadata of one flat variable: qualified name, unit, meaning, scaling and start value."""

    name: str
    unit: str
    meaning: str
    nominal: float = 1.0
    start: float = 0.0


@dataclass
class Dae:
    """A flat semi-explicit DAE with name maps. All quantities SI.

    ``x, z, u, p`` are SX column vectors, ``t`` the time symbol, ``f, g, h`` the ODE right-hand
    side, the algebraic residuals and the outputs. ``explicit`` maps every eliminated variable
    (port pressures and flows, ...) to its expression, so that it can still be asked for.
    """

    name: str
    x: ca.SX
    z: ca.SX
    u: ca.SX
    p: ca.SX
    t: ca.SX
    f: ca.SX
    g: ca.SX
    h: ca.SX
    states: list[Signal]
    algebraics: list[Signal]
    inputs: list[Signal]
    outputs: list[Signal]
    parameters: list[Signal]
    p_values: np.ndarray
    explicit: dict[str, ca.SX] = field(default_factory=dict)
    aliases: dict[str, str] = field(default_factory=dict)
    trim_free: list[str] = field(default_factory=list)
    components: dict[str, Component] = field(default_factory=dict)

    # ---- names --------------------------------------------------------------------------
    @property
    def state_names(self) -> list[str]:
        return [s.name for s in self.states]

    @property
    def algebraic_names(self) -> list[str]:
        return [s.name for s in self.algebraics]

    @property
    def input_names(self) -> list[str]:
        return [s.name for s in self.inputs]

    @property
    def output_names(self) -> list[str]:
        return [s.name for s in self.outputs]

    @property
    def parameter_names(self) -> list[str]:
        return [s.name for s in self.parameters]

    @property
    def is_ode(self) -> bool:
        return self.z.numel() == 0

    def canonical(self, name: str) -> str:
        """Resolve an alias (``x`` → ``actuator.x``); qualified names pass through."""
        return self.aliases.get(name, name)

    def kind_of(self, name: str) -> tuple[str, int]:
        """('state'|'algebraic'|'input'|'output'|'parameter'|'explicit', index) of a name."""
        name = self.canonical(name)
        for kind, table in (("state", self.states), ("algebraic", self.algebraics),
                            ("input", self.inputs), ("output", self.outputs),
                            ("parameter", self.parameters)):
            for i, s in enumerate(table):
                if s.name == name:
                    return kind, i
        if name in self.explicit:
            return "explicit", -1
        raise ModelError(f"'{name}' is not a state, input, output, parameter or variable of "
                         f"{self.name}; see `hydrodesign info`")

    def expr(self, name: str) -> ca.SX:
        """The expression of any named quantity in terms of (x, z, u, p, t)."""
        kind, i = self.kind_of(name)
        if kind == "state":
            return self.x[i]
        if kind == "algebraic":
            return self.z[i]
        if kind == "input":
            return self.u[i]
        if kind == "output":
            return self.h[i]
        if kind == "parameter":
            return self.p[i]
        return self.explicit[self.canonical(name)]

    def signal(self, name: str) -> Signal:
        """Metadata of a state, input, output or parameter."""
        kind, i = self.kind_of(name)
        table = {"state": self.states, "algebraic": self.algebraics, "input": self.inputs,
                 "output": self.outputs, "parameter": self.parameters}.get(kind)
        if table is None:
            return Signal(self.canonical(name), "", "eliminated variable")
        return table[i]

    def parameter_value(self, name: str) -> float:
        kind, i = self.kind_of(name)
        if kind != "parameter":
            raise ModelError(f"'{name}' is not a parameter")
        return float(self.p_values[i])

    def uses(self, name: str) -> bool:
        """Whether the equations (f, g) or outputs depend on parameter ``name``: a parameter
        of a switched-off effect does not, and a fit must not take it."""
        kind, i = self.kind_of(name)
        if kind != "parameter":
            raise ModelError(f"'{name}' is not a parameter")
        return bool(ca.depends_on(ca.vertcat(self.f, self.g, self.h), self.p[i]))

    def with_parameters(self, **values: float) -> Dae:
        """A copy with some numeric parameter values changed (qualified names, SI)."""
        new = np.array(self.p_values, dtype=float)
        for k, v in values.items():
            _, i = self.kind_of(k)
            new[i] = float(v)
        out = Dae(**{**self.__dict__, "p_values": new})
        return out

    def u_default(self) -> np.ndarray:
        return np.array([s.start for s in self.inputs], dtype=float)

    def x_start(self) -> np.ndarray:
        return np.array([s.start for s in self.states], dtype=float)

    def z_start(self) -> np.ndarray:
        return np.array([s.start for s in self.algebraics], dtype=float)

    def x_nominal(self) -> np.ndarray:
        return np.array([s.nominal for s in self.states], dtype=float)

    def z_nominal(self) -> np.ndarray:
        return np.array([s.nominal for s in self.algebraics], dtype=float)

    def u_nominal(self) -> np.ndarray:
        return np.array([s.nominal for s in self.inputs], dtype=float)

    def function(self, exprs: Iterable[ca.SX], name: str = "F") -> ca.Function:
        """A CasADi Function of (x, z, u, p, t) returning ``exprs``."""
        return ca.Function(name, [self.x, self.z, self.u, self.p, self.t], list(exprs))

    def describe(self) -> dict:
        """Plain data for `hydrodesign info`."""
        def rows(table: list[Signal]) -> list[dict]:
            return [{"name": s.name, "unit": s.unit, "meaning": s.meaning} for s in table]
        return {
            "name": self.name,
            "kind": "ODE" if self.is_ode else "index-1 DAE",
            "components": {n: c.describe() for n, c in self.components.items()},
            "states": rows(self.states),
            "algebraics": rows(self.algebraics),
            "inputs": [{**r, "default": s.start} for r, s in zip(rows(self.inputs), self.inputs,
                                                                 strict=True)],
            "outputs": rows(self.outputs),
            "parameters": [{"name": s.name, "value": float(v), "unit": s.unit,
                            "meaning": s.meaning}
                           for s, v in zip(self.parameters, self.p_values, strict=True)],
            "aliases": dict(self.aliases),
        }


class System:
    """Components connected by named ports and signals.

    ``aliases`` gives short names to qualified ones (``{"x": "actuator.x"}``); ``trim_free``
    names the inputs that :func:`~hydrodesign.core.trim.trim` adjusts by default (the valve command
    that holds the piston where it is asked to be).
    """

    def __init__(self, name: str, components: Iterable[Component] = (),
                 aliases: dict[str, str] | None = None, trim_free: Iterable[str] = ()):
        self.name = name
        self.components: dict[str, Component] = {}
        for c in components:
            self.add(c)
        self.hydraulic: list[tuple[str, str]] = []
        self.signals: list[tuple[str, str]] = []
        self.aliases = dict(aliases or {})
        self.trim_free = list(trim_free)

    def add(self, component: Component) -> Component:
        if component.name in self.components:
            raise ModelError(f"two components named '{component.name}'")
        self.components[component.name] = component
        return component

    def replace(self, component: Component) -> None:
        """Swap a component for another with the same name and ports (e.g. a flow source for a
        full flapper-nozzle valve); connections stay as they are."""
        if component.name not in self.components:
            raise ModelError(f"no component '{component.name}' to replace")
        self.components[component.name] = component

    def _split(self, ref: str) -> tuple[Component, str]:
        comp, _, local = ref.partition(".")
        if comp not in self.components or not local:
            raise ModelError(f"connection end '{ref}': no component '{comp}' "
                             f"(components: {sorted(self.components)})")
        return self.components[comp], local

    def connect(self, a: str, b: str) -> None:
        """Connect two hydraulic ports, or an output ``a`` to an input ``b``."""
        ca_, la = self._split(a)
        cb, lb = self._split(b)
        if la in ca_.ports and lb in cb.ports:
            self.hydraulic.append((a, b))
        elif la in ca_.outputs and lb in cb.inputs:
            self.signals.append((a, b))
        elif la in ca_.inputs and lb in cb.outputs:
            self.signals.append((b, a))
        else:
            raise ModelError(f"cannot connect '{a}' to '{b}': connect two hydraulic ports, or an "
                             f"output to an input (ports of {ca_.name}: {sorted(ca_.ports)}, "
                             f"outputs: {sorted(ca_.outputs)}, inputs: {sorted(ca_.inputs)})")

    # ---- flattening ---------------------------------------------------------------------
    def flatten(self) -> Dae:
        """One flat DAE with alias elimination (see module docstring)."""
        t = ca.SX.sym("t")
        states: list[Signal] = []
        xs: list[ca.SX] = []
        f: list[ca.SX] = []
        unknowns: list[ca.SX] = []
        unknown_meta: list[Signal] = []
        residuals: list[ca.SX] = []
        labels: list[str] = []
        inputs: dict[str, tuple[ca.SX, Variable]] = {}
        outputs: dict[str, tuple[ca.SX, Variable]] = {}
        params: list[Signal] = []
        psyms: list[ca.SX] = []
        pvals: list[float] = []
        time_subs: list[ca.SX] = []

        for c in self.components.values():
            time_subs.append(c.time)
            for pdef in c.PARAMETERS:
                params.append(Signal(f"{c.name}.{pdef.name}", pdef.unit, pdef.meaning))
                psyms.append(c.param_symbols[pdef.name])
                pvals.append(c.values[pdef.name])
            for v in c.states.values():
                states.append(Signal(f"{c.name}.{v.name}", v.unit, v.meaning, v.nominal, v.start))
                xs.append(v.symbol)
                f.append(c.equations.ode[v.name])
            for v in c.algebraics.values():
                unknowns.append(v.symbol)
                unknown_meta.append(Signal(f"{c.name}.{v.name}", v.unit, v.meaning, v.nominal,
                                           v.start))
            for port in c.ports.values():
                unknowns += [port.p, port.q]
                unknown_meta += [
                    Signal(f"{c.name}.{port.name}.p", "Pa", f"pressure at {port.meaning}",
                           port.p_nominal, getattr(port, "p_start", port.p_nominal)),
                    Signal(f"{c.name}.{port.name}.q", "m^3/s", f"flow into {port.meaning}",
                           port.q_nominal, 0.0)]
            for label, expr in c.equations.alg:
                residuals.append(expr)
                labels.append(f"{c.name}: {label}")
            for v in c.inputs.values():
                inputs[f"{c.name}.{v.name}"] = (v.symbol, v)
            for v in c.outputs.values():
                outputs[f"{c.name}.{v.name}"] = (v.expr, v)

        # hydraulic nodes (union of connected ports)
        parent: dict[str, str] = {}

        def find(a: str) -> str:
            while parent.setdefault(a, a) != a:
                a = parent[a]
            return a

        for a, b in self.hydraulic:
            parent[find(a)] = find(b)
        nodes: dict[str, list[str]] = {}
        for ref in parent:
            nodes.setdefault(find(ref), []).append(ref)
        connected = set(parent)
        for members in nodes.values():
            ports = [self._split(m)[0].ports[self._split(m)[1]] for m in sorted(members)]
            for other in ports[1:]:
                residuals.append(ports[0].p - other.p)
                labels.append(f"node {sorted(members)}: equal pressure")
            residuals.append(ca.sum1(ca.vertcat(*[pt.q for pt in ports])))
            labels.append(f"node {sorted(members)}: flows sum to zero")
        for c in self.components.values():
            for port in c.ports.values():
                ref = f"{c.name}.{port.name}"
                if ref not in connected:
                    raise ModelError(f"port '{ref}' ({port.meaning}) is not connected")

        # signal connections: input := output expression
        sig_sub_in: list[ca.SX] = []
        sig_sub_out: list[ca.SX] = []
        driven: set[str] = set()
        for a, b in self.signals:
            if b in driven:
                raise ModelError(f"input '{b}' is driven twice")
            driven.add(b)
            sig_sub_in.append(inputs[b][0])
            sig_sub_out.append(outputs[a][0])
        free_inputs = [(n, s, v) for n, (s, v) in inputs.items() if n not in driven]

        x = ca.vertcat(*xs) if xs else ca.SX.sym("x", 0)
        f_vec = ca.vertcat(*f) if f else ca.SX(0, 1)
        g_vec = ca.vertcat(*residuals) if residuals else ca.SX(0, 1)
        y_names = list(outputs)
        y_vec = ca.vertcat(*[outputs[n][0] for n in y_names]) if y_names else ca.SX(0, 1)

        # one time symbol; signal connections substituted (repeatedly, for chains)
        subs_from = time_subs + sig_sub_in
        subs_to = [t] * len(time_subs) + sig_sub_out
        if subs_from:
            frm = ca.vertcat(*subs_from)
            to = ca.vertcat(*subs_to)
            for _ in range(len(sig_sub_in) + 1):
                f_vec, g_vec, y_vec, to = (ca.substitute(e, frm, to) for e in
                                           (f_vec, g_vec, y_vec, to))

        z_list = list(unknowns)
        z_meta = list(unknown_meta)
        if len(residuals) != len(z_list):
            raise ModelError(
                f"{self.name}: {len(residuals)} algebraic equations for {len(z_list)} algebraic "
                f"unknowns (ports and algebraic variables); every component must write one "
                f"residual per port and per algebraic variable")
        g_list = [g_vec[i] for i in range(g_vec.numel())]
        explicit, z_keep, meta_keep, g_keep, label_keep = _eliminate(
            z_list, z_meta, g_list, labels, x)

        z = ca.vertcat(*z_keep) if z_keep else ca.SX.sym("z", 0)
        if explicit:
            frm = ca.vertcat(*[e[0] for e in explicit])
            to = ca.vertcat(*[e[1] for e in explicit])
            f_vec = ca.substitute(f_vec, frm, to)
            y_vec = ca.substitute(y_vec, frm, to)
        g_vec = ca.vertcat(*g_keep) if g_keep else ca.SX(0, 1)

        u = ca.vertcat(*[s for _, s, _ in free_inputs]) if free_inputs else ca.SX.sym("u", 0)
        p = ca.vertcat(*psyms) if psyms else ca.SX.sym("p", 0)
        dae = Dae(
            name=self.name, x=x, z=z, u=u, p=p, t=t, f=f_vec, g=g_vec, h=y_vec,
            states=states, algebraics=meta_keep,
            inputs=[Signal(n, v.unit, v.meaning, v.nominal, v.start) for n, _, v in free_inputs],
            outputs=[Signal(n, outputs[n][1].unit, outputs[n][1].meaning, outputs[n][1].nominal)
                     for n in y_names],
            parameters=params, p_values=np.array(pvals, dtype=float),
            explicit={m.name: e for (_, e), m in zip(explicit, _explicit_meta(explicit, z_meta),
                                                     strict=True)},
            aliases=dict(self.aliases), trim_free=list(self.trim_free),
            components=dict(self.components))
        _check_structure(dae, label_keep)
        for alias, target in self.aliases.items():
            try:
                dae.kind_of(target)
            except ModelError as err:
                raise ModelError(f"alias '{alias}' -> '{target}': {err}") from None
        return dae


def _explicit_meta(explicit: list[tuple[ca.SX, ca.SX]], meta: list[Signal]) -> list[Signal]:
    by_name = {m.name: m for m in meta}
    return [by_name[sym.name()] for sym, _ in explicit]


def _eliminate(z: list[ca.SX], meta: list[Signal], g: list[ca.SX], labels: list[str],
               x: ca.SX) -> tuple[list[tuple[ca.SX, ca.SX]], list[ca.SX], list[Signal],
                                  list[ca.SX], list[str]]:
    """Alias/explicit elimination: while some residual is affine in some unknown with a constant
    non-zero coefficient (``g = c·z_j + h(others)``), solve it for z_j and substitute everywhere.

    The affine test uses CasADi's exact Jacobian: ``∂g/∂z_j`` constant ⇒ ``h = g|_{z_j=0}``.
    Returns (eliminated [(symbol, expression)], remaining unknowns, their metadata, remaining
    residuals, their labels).
    """
    z = list(z)
    meta = list(meta)
    g = list(g)
    labels = list(labels)
    solved: list[tuple[ca.SX, ca.SX]] = []
    progress = True
    while progress:
        progress = False
        for i in range(len(g)):
            gi = g[i]
            candidates = [j for j, zj in enumerate(z) if ca.depends_on(gi, zj)]
            for j in candidates:
                d = ca.jacobian(gi, z[j])
                if not d.is_constant():
                    continue
                c = float(ca.DM(ca.evalf(d)))
                if c == 0.0:
                    continue
                sol = -ca.substitute(gi, z[j], ca.SX(0)) / c
                sym = z[j]
                solved = [(s, ca.substitute(e, sym, sol)) for s, e in solved]
                solved.append((sym, sol))
                del z[j], meta[j], g[i], labels[i]
                g = [ca.substitute(e, sym, sol) for e in g]
                progress = True
                break
            if progress:
                break
    return solved, z, meta, g, labels


def _check_structure(dae: Dae, labels: list[str]) -> None:
    """Refuse residuals that no longer involve any algebraic unknown (higher index)."""
    for i in range(dae.g.numel()):
        if not ca.depends_on(dae.g[i], dae.z):
            raise ModelError(
                f"{dae.name}: equation '{labels[i]}' relates states only (index > 1): two "
                f"capacitances are probably connected directly; merge them or put a "
                f"resistance or a line between them")
