"""Controllers as components: a linear controller in state space whose inputs are plant outputs
and references, and whose output drives the valve command (PHYSICS.md §6).

Composed with :meth:`hydrodesign.core.System.connect` (``actuator.dp`` → ``ctrl.dp``,
``ctrl.u`` → ``valve.u``) the closed loop is one DAE, so trim, linearisation and non-linear
simulation of the closed loop come from the kernel unchanged.
"""

from __future__ import annotations

from collections.abc import Sequence

import casadi as ca
import numpy as np

from hydrodesign.core import Component, Effect, positive

from .smooth import smooth_max0, smooth_sign
from .valve.reduced import saturate


class LinearController(Component):
    """Linear time-invariant controller ẋ_c = A x_c + B w, u_c = C x_c + D w (numbers in SI),
    ``w`` the named inputs in the order given, followed by two output stages:

    - effect ``valve_compensation`` (PHYSICS.md §6, non-linear control): the command is divided
      by the valve's load-pressure factor, u = u_c / √(max(P_s − sgn(u_c)·ΔP, 0)/P_s)
      (the port-flow law Q ∝ x √(P_s − sgn(x)ΔP) of seed (2.23)–(2.25) for a critical-centre
      valve with the tank at 0), so that the flow is proportional to u_c whatever the load.
      sgn is :func:`~hydrodesign.components.smooth.smooth_sign` over 1 % of full command; the
      pressure factor is floored by :func:`~hydrodesign.components.smooth.smooth_max0` at
      ``comp_floor`` (default 5 % of P_s, width 5 %) so that the gain stays bounded when the
      load pressure nears the supply. Needs the input ``dp`` (load pressure) and uses the
      parameter ``P_s``.
    - effect ``saturation`` (on by default): the valve command is limited smoothly to ±``u_max``
      (:func:`~hydrodesign.components.valve.reduced.saturate`, corner 5 % of ``u_max``).

    The controller matrices are fixed numbers (a designed controller, not a physical
    parameter), so they are not :class:`~hydrodesign.core.component.Parameter` entries.
    ``state_nominal`` gives the typical magnitude of each controller state (scaling of the
    integrator; default 1).
    """

    KIND = "linear-controller"
    PARAMETERS = (
        positive("u_max", "1", 1.0, "valve command limit (full scale)", source="valve rating"),
        positive("P_s", "Pa", 200e5, "supply pressure above tank for the valve compensation",
                 source="PHYSICS.md §3 (P_s ≈ 200 bar)"),
        positive("comp_floor", "1", 0.05, "smallest pressure factor of the compensation",
                 source="chosen (bounded compensation gain √(1/0.05) ≈ 4.5)"),
    )
    EFFECTS = (
        Effect("saturation", True, "smooth valve-command limit ±u_max"),
        Effect("valve_compensation", False, "divide by the valve's load-pressure factor"),
    )

    def __init__(self, name: str, A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray,
                 inputs: Sequence[str], units: Sequence[str] | None = None,
                 input_nominal: Sequence[float] | None = None,
                 state_nominal: Sequence[float] | None = None,
                 effects: dict[str, bool] | None = None, **parameters: float):
        A = np.asarray(A, dtype=float)
        self.A = np.atleast_2d(A) if A.size else np.zeros((0, 0))
        n = self.A.shape[0]
        m = len(inputs)
        self.B = np.asarray(B, dtype=float).reshape(n, m)
        self.C = np.asarray(C, dtype=float).reshape(1, n)
        self.D = np.asarray(D, dtype=float).reshape(1, m)
        self.input_names = list(inputs)
        self.input_units = list(units or ["1"] * m)
        self.input_nominal = list(input_nominal or [1.0] * m)
        self.state_nominal = list(state_nominal or [1.0] * n)
        super().__init__(name, effects=effects, **parameters)

    def build(self) -> None:
        w = [self.input(nm, un, f"controller input {nm}", nominal=nom)
             for nm, un, nom in zip(self.input_names, self.input_units, self.input_nominal,
                                    strict=True)]
        n = self.A.shape[0]
        xc = [self.state(f"x_{i}", "1", f"controller state {i}", nominal=self.state_nominal[i])
              for i in range(n)]
        W = ca.vertcat(*w)
        X = ca.vertcat(*xc) if n else ca.SX(0, 1)
        if n:
            dx = ca.mtimes(ca.DM(self.A), X) + ca.mtimes(ca.DM(self.B), W)
            for i in range(n):
                self.ode(xc[i], dx[i])
            u_c = ca.mtimes(ca.DM(self.C), X) + ca.mtimes(ca.DM(self.D), W)
        else:
            u_c = ca.mtimes(ca.DM(self.D), W)
        u = u_c
        if self.on("valve_compensation"):
            dp = w[self.input_names.index("dp")]
            factor = (self.par("P_s") - smooth_sign(u_c, 0.01) * dp) / self.par("P_s")
            floor = self.par("comp_floor")
            u = u_c / ca.sqrt(floor + smooth_max0(factor - floor, 0.05))
        self.output("u_c", "1", "linear controller output", u_c)
        if self.on("saturation"):
            um = self.par("u_max")
            u = um * saturate(u / um)
        self.output("u", "1", "valve command", u)
