"""The fitted parameters as the grey-box NLP's scaled variables θ (:mod:`.fit`).

Each fitted parameter p_k is one NLP variable θ_k, 1 at the start:

- multiplicative, p = p₀·θ, bounded by factors on the start (default ¼ … 4): a parameter of
  fixed sign whose size is known to a factor (a modulus, a mass, a pilot frequency);
- additive, p = p₀ + s·(θ − 1) with a scale s, bounded in SI: a parameter that may be zero or
  change sign (a land's underlap, negative for an overlap; a clearance).

A tied parameter takes the value of the fitted one it follows (four lands of one width). The
starts of the restartable parameters (and their additive scales) can be symbols of the NLP
(:meth:`ParameterScaling.start_symbols`), so that one NLP serves fits from several starts
(:meth:`~hydrodesign.identification.fit.GreyBoxFit.restart`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import casadi as ca
import numpy as np

from hydrodesign.core.system import Dae


class ParameterScaling:
    """θ ↔ SI of the fitted parameters ``params`` of ``dae`` (qualified names), their bounds
    in θ (``lo``, ``hi``) and the parameter vector of the model in θ (:meth:`p_of`).

    ``bounds``: (lower, upper) factors on the start values of the multiplicative ones;
    ``additive``: name → (scale, lower, upper) in SI; ``tied``: parameter → fitted parameter
    whose value it takes; ``restart``: fitted parameters whose start may change after the NLP
    is built."""

    def __init__(self, dae: Dae, params: Sequence[str], start: Mapping[str, float] | None,
                 bounds: tuple[float, float],
                 additive: Mapping[str, tuple[float, float, float]] | None,
                 tied: Mapping[str, str] | None, restart: Sequence[str]):
        self.dae = dae
        self.names = [dae.canonical(n) for n in params]
        for n in self.names:
            if dae.kind_of(n)[0] != "parameter":
                raise ValueError(f"'{n}' is not a parameter of {dae.name}")
        self.start = {n: float(dae.parameter_value(n)) for n in self.names}
        self.start.update({dae.canonical(k): float(v) for k, v in (start or {}).items()})
        self.bounds = bounds
        self.additive = {dae.canonical(k): tuple(map(float, v))
                         for k, v in (additive or {}).items()}
        self.tied = {dae.canonical(k): dae.canonical(v) for k, v in (tied or {}).items()}
        for k, v in self.tied.items():
            if v not in self.names or dae.kind_of(k)[0] != "parameter":
                raise ValueError(f"tied: '{k}' must be a parameter and '{v}' a fitted one")
        self.restartable = [dae.canonical(k) for k in restart]
        for k in self.restartable:
            if k not in self.names:
                raise ValueError(f"restart: '{k}' is not a fitted parameter of this fit")
        #: the NLP's symbols of the restartable starts: name → (start, additive scale or None)
        self.start_sym: dict[str, tuple[ca.SX, ca.SX | None]] = {}
        self.set_bounds()

    def set_bounds(self) -> None:
        """The θ bounds ``lo``, ``hi`` of the current start: the factors ``bounds``, or for an
        additive parameter its SI range (value = start + scale·(θ − 1))."""
        lo, hi = self.bounds
        self.lo = np.full(len(self.names), lo, dtype=float)
        self.hi = np.full(len(self.names), hi, dtype=float)
        for k, n in enumerate(self.names):
            if n in self.additive:
                sc, a, b = self.additive[n]
                # a negative scale (the start of an overlap, d < 0) turns the bounds round
                self.lo[k], self.hi[k] = sorted((1.0 + (a - self.start[n]) / sc,
                                                 1.0 + (b - self.start[n]) / sc))

    def start_symbols(self) -> ca.SX:
        """The restartable starts (and additive scales) as NLP symbols, in one vector (empty
        without restartable parameters); :meth:`value` ``symbolic`` uses them."""
        syms: list[ca.SX] = []
        for k in self.restartable:
            s = ca.SX.sym(f"start_{len(syms)}", 2 if k in self.additive else 1)
            self.start_sym[k] = (s[0], s[1] if k in self.additive else None)
            syms.append(s)
        return ca.vertcat(*syms) if syms else ca.SX(0, 1)

    def start_vector(self) -> np.ndarray:
        """The numbers of :meth:`start_symbols` at the current start."""
        return np.concatenate([
            [self.start[k], *([self.additive[k][0]] if k in self.additive else [])]
            for k in self.restartable]) if self.restartable else np.zeros(0)

    def value(self, k: int, th, symbolic: bool = False):
        """Parameter ``k``'s value (SI) at the scaled variable ``th``; ``symbolic``: with the
        start (and scale) of a restartable parameter as the NLP's symbols."""
        n = self.names[k]
        sym = self.start_sym.get(n) if symbolic else None
        start = self.start[n] if sym is None else sym[0]
        if n in self.additive:
            scale = self.additive[n][0] if sym is None else sym[1]
            return start + scale * (th - 1.0)
        return start * th

    def scale(self, k: int) -> float:
        """∂p/∂θ of parameter ``k`` (SI per unit of θ: its start, or its additive scale)."""
        n = self.names[k]
        return self.additive[n][0] if n in self.additive else self.start[n]

    def theta_of(self, k: int, value: float) -> float:
        """The scaled variable of parameter ``k`` at the SI ``value`` (inverse of value)."""
        n = self.names[k]
        if n in self.additive:
            return 1.0 + (value - self.start[n]) / self.additive[n][0]
        # a parameter that starts at zero (a clearance of 0 µm) keeps zero at every θ
        return value / self.start[n] if self.start[n] != 0.0 else 1.0

    def scaled(self, params: Mapping[str, float]) -> np.ndarray:
        """θ of the fitted parameters ``params`` (SI; those not given at their start)."""
        return np.array([self.theta_of(k, float(params[n])) if n in params else 1.0
                         for k, n in enumerate(self.names)])

    def unscaled(self, theta: np.ndarray) -> dict[str, float]:
        """The SI values of the fitted parameters at θ."""
        return {n: float(self.value(k, float(t)))
                for k, (n, t) in enumerate(zip(self.names, theta, strict=True))}

    def p_of(self, theta: ca.SX) -> ca.SX:
        """The model's parameter vector in θ: the fitted ones scaled (their restartable
        starts symbolic), the tied ones following theirs, the others at their values."""
        idx = {n: self.dae.kind_of(n)[1] for n in self.names}
        entries = [ca.SX(float(v)) for v in self.dae.p_values]
        for k, n in enumerate(self.names):
            entries[idx[n]] = self.value(k, theta[k], symbolic=True)
        for t, n in self.tied.items():
            entries[self.dae.kind_of(t)[1]] = entries[idx[n]]
        return ca.vertcat(*entries)
