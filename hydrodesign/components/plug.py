"""Small hydraulic helpers: a blocked port (plug) and a fixed turbulent orifice."""

from __future__ import annotations

from hydrodesign.core import Component, positive

from .fluid import ISO_VG32
from .smooth import orifice_flow


class Plug(Component):
    """A blocked port: no flow, a.q = 0 (its pressure is whatever the node holds)."""

    KIND = "plug"
    PARAMETERS = ()

    def build(self) -> None:
        a = self.port("a", "blocked port", p_nominal=1e7, q_nominal=1e-4)
        self.residual("no flow", a.q)


class Orifice(Component):
    """Fixed sharp-edged orifice between ports a and b, flow a → b.

    Q = C_d A √(2(p_a − p_b)/ρ), signed, via
    :func:`~hydrodesign.components.smooth.orifice_flow` (laminar below the transition pressure
    ``dp_t``; seed eq. (2.10) form). Assumptions: no volume, no inertia, constant C_d.
    """

    KIND = "orifice"
    PARAMETERS = (
        positive("Cd", "1", 0.61, "discharge coefficient", source="assumed (sharp edge)"),
        positive("area", "m^2", 1e-6, "opening area", source="assumed"),
        positive("rho", "kg/m^3", ISO_VG32.density, "oil density", source="PHYSICS.md §1"),
        positive("dp_t", "Pa", 1e4, "laminar/turbulent transition pressure of the smoothing",
                 source="assumed (numerical)"),
    )

    def build(self) -> None:
        a = self.port("a", "inlet", p_nominal=1e7, q_nominal=1e-4)
        b = self.port("b", "outlet", p_nominal=1e7, q_nominal=1e-4)
        q = orifice_flow(self.par("Cd"), self.par("area"), a.p - b.p, self.par("rho"),
                         self.par("dp_t"))
        self.residual("orifice flow a -> b", a.q - q)
        self.residual("flow continuity", a.q + b.q)
        self.output("q", "m^3/s", "flow from a to b", q, nominal=1e-4)
