"""The kernel against analytic results: a mass-spring-damper, turbulent orifices in series, modal
and balanced reduction, describing-function harmonics. No hydraulics library involved."""

import casadi as ca
import control
import numpy as np
import pytest

from hydrodesign.components.smooth import orifice_flow
from hydrodesign.core import Component, ModelError, System, positive
from hydrodesign.core.frequency import bode, fourier_coefficient, modal_table, zeros
from hydrodesign.core.linearise import linearise
from hydrodesign.core.reduce import balanced_truncation, modal_truncation
from hydrodesign.core.simulate import sampled, simulate, sine, spline, step
from hydrodesign.core.trim import OperatingPoint, TrimError, consistent_algebraics, trim

M, K, C = 2.0, 800.0, 8.0  # kg, N/m, N s/m


class MassSpring(Component):
    """m ẍ = F − c ẋ − k x."""

    KIND = "mass-spring"
    PARAMETERS = (positive("m", "kg", M, "mass"), positive("k", "N/m", K, "stiffness"),
                  positive("c", "N s/m", C, "damping"))

    def build(self):
        x = self.state("x", "m", "position", nominal=0.01)
        v = self.state("v", "m/s", "velocity", nominal=0.1)
        F = self.input("F", "N", "force", nominal=10.0)
        self.ode(x, v)
        self.ode(v, (F - self.par("c") * v - self.par("k") * x) / self.par("m"))
        self.output("x", "m", "position", x)


class Source(Component):
    KIND = "source"

    def build(self):
        ps = self.input("ps", "Pa", "supply pressure", nominal=1e7, default=1e7)
        a = self.port("P", "outlet")
        self.residual("pressure", a.p - ps)


class Orifice(Component):
    KIND = "orifice"
    PARAMETERS = (positive("A", "m^2", 1e-6, "area"),)

    def build(self):
        a, b = self.port("a", "inlet"), self.port("b", "outlet")
        q = orifice_flow(0.6, self.par("A"), a.p - b.p, 870.0, 1.0)
        self.residual("flow in", a.q - q)
        self.residual("flow out", b.q + q)


class Volume(Component):
    KIND = "volume"
    PARAMETERS = (positive("V", "m^3", 1e-4, "volume"),)

    def build(self):
        p = self.state("p", "Pa", "pressure", nominal=1e7, start=1e6)
        a = self.port("a", "inlet")
        self.ode(p, 1.4e9 / self.par("V") * a.q)
        self.residual("pressure", a.p - p)
        self.output("p", "Pa", "pressure", p)


def msd():
    return System("msd", [MassSpring("body")], aliases={"x": "body.x", "F": "body.F"}).flatten()


def test_linearise_and_bode_match_second_order():
    dae = msd()
    op = trim(dae, at={"F": 4.0})
    assert op.value("body.x") == pytest.approx(4.0 / K, rel=1e-9)
    ss = linearise(dae, op, outputs=["x"])
    np.testing.assert_allclose(ss.A, [[0, 1], [-K / M, -C / M]], rtol=1e-12)
    f = np.logspace(-1, 2, 200)
    fr = bode(ss, "F", "x", f)
    s = 2j * np.pi * f
    np.testing.assert_allclose(fr.h, 1 / (M * s**2 + C * s + K), rtol=1e-10)
    mt = modal_table(ss)
    wn = np.sqrt(K / M)
    assert mt.modes[0].freq_hz == pytest.approx(wn / (2 * np.pi), rel=1e-10)
    assert mt.modes[0].damping == pytest.approx(C / (2 * np.sqrt(K * M)), rel=1e-10)
    assert {s for s, _ in mt.modes[0].states} == {"body.x", "body.v"}
    assert zeros(ss, "F", "x").size == 0


def test_simulate_step_response_is_analytic():
    dae = msd()
    t = np.linspace(0, 1, 501)
    res = simulate(dae, t, inputs={"F": step(0.1, 4.0)}, rtol=1e-10, atol=1e-10)
    wn, z = np.sqrt(K / M), C / (2 * np.sqrt(K * M))
    wd = wn * np.sqrt(1 - z**2)
    tau = np.clip(t - 0.1, 0, None)
    exact = 4.0 / K * (1 - np.exp(-z * wn * tau) * (np.cos(wd * tau)
                                                   + z / np.sqrt(1 - z**2) * np.sin(wd * tau)))
    np.testing.assert_allclose(res["x"], exact, atol=1e-8 * 4 / K * 1e3)


class StoredEnergy(MassSpring):
    """The mass-spring with its stored energy E = ½ k x² + ½ m v² as a second output."""

    KIND = "mass-spring-energy"

    def build(self):
        x = self.state("x", "m", "position", nominal=0.01)
        v = self.state("v", "m/s", "velocity", nominal=0.1)
        F = self.input("F", "N", "force", nominal=10.0)
        m, k = self.par("m"), self.par("k")
        self.ode(x, v)
        self.ode(v, (F - self.par("c") * v - k * x) / m)
        self.output("x_out", "m", "position", x)
        self.output("E", "J", "stored energy", 0.5 * k * x ** 2 + 0.5 * m * v ** 2)


def test_simulate_evaluates_only_the_wanted_outputs():
    """``outputs=``: the wanted output along the result is the stored energy computed from
    the result's states (½ k x² + ½ m v²), the unwanted one is left out, and a name that is no
    signal (a parameter) is refused by name."""
    dae = System("mse", [StoredEnergy("body")]).flatten()
    t = np.linspace(0, 0.5, 201)
    res = simulate(dae, t, inputs={"body.F": step(0.05, 4.0)}, rtol=1e-10, atol=1e-10,
                   outputs=["body.E"])
    x, v = res["body.x"], res["body.v"]
    np.testing.assert_allclose(res["body.E"], 0.5 * K * x ** 2 + 0.5 * M * v ** 2,
                               rtol=1e-12, atol=1e-18)
    assert set(res.signals) == {"body.x", "body.v", "body.F", "body.E"}
    with pytest.raises(ValueError, match="body.m"):
        simulate(dae, t, outputs=["body.m"])


def test_sampled_input_equals_time_function():
    dae = msd()
    t = np.linspace(0, 0.5, 2001)
    a = simulate(dae, t, inputs={"F": sine(5.0, 3.0)}, rtol=1e-9, atol=1e-10)
    b = simulate(dae, t, inputs={"F": sampled(t, 3.0 * np.sin(2 * np.pi * 5 * t))},
                 rtol=1e-9, atol=1e-10)
    # linear interpolation of a 5 Hz sine at 4 kHz: error ≈ (ωh)²/8 of the amplitude
    assert np.max(np.abs(a["x"] - b["x"])) < 1e-4 * np.max(np.abs(a["x"]))


def test_spline_input_equals_time_function():
    """The cubic spline through the samples of a 5 Hz sine, taken 80 times per period
    (ωh = 0.079): its interpolation error is O((ωh)⁴) (≈ 5/384 (ωh)⁴ = 5e-7 of the
    amplitude), far below the linear interpolation's (ωh)²/8 = 7.7e-4; the response equals
    the analytic sine's to 1e-6, with no restart at the samples."""
    dae = msd()
    t = np.linspace(0, 0.5, 201)
    a = simulate(dae, t, inputs={"F": sine(5.0, 3.0)}, rtol=1e-9, atol=1e-10)
    b = simulate(dae, t, inputs={"F": spline(t, 3.0 * np.sin(2 * np.pi * 5 * t))},
                 rtol=1e-9, atol=1e-10)
    c = simulate(dae, t, inputs={"F": sampled(t, 3.0 * np.sin(2 * np.pi * 5 * t))},
                 rtol=1e-9, atol=1e-10)
    scale = np.max(np.abs(a["x"]))
    assert np.max(np.abs(a["x"] - b["x"])) < 1e-6 * scale
    # the linear interpolation at the same samples: (ωh)²/8 = 7.7e-4 of the amplitude
    assert np.max(np.abs(a["x"] - c["x"])) > 10 * np.max(np.abs(a["x"] - b["x"]))
    # outside the record the end values hold: a record of a constant over [0, 0.25 s] drives
    # a 0.6 s simulation as the constant does
    grid = np.linspace(0, 0.6, 61)
    late = simulate(dae, grid, inputs={"F": spline(t[:51], np.full(51, 2.0))},
                    rtol=1e-9, atol=1e-10)
    const = simulate(dae, grid, inputs={"F": 2.0}, rtol=1e-9, atol=1e-10)
    np.testing.assert_allclose(late["x"], const["x"], atol=1e-6 * np.max(np.abs(const["x"])))


def series_orifices():
    s = System("series", [Source("s"), Orifice("o1", A=1e-6), Orifice("o2", A=2e-6),
                          Volume("v")])
    s.connect("s.P", "o1.a")
    s.connect("o1.b", "o2.a")
    s.connect("o2.b", "v.a")
    return s.flatten()


def test_algebraic_loop_stays_and_matches_equivalent_orifice():
    """Two turbulent orifices in series act as one of area A₁A₂/√(A₁² + A₂²)."""
    dae = series_orifices()
    assert dae.z.numel() == 1 and not dae.is_ode  # the node pressure between the orifices
    a_eq = 1e-6 * 2e-6 / np.hypot(1e-6, 2e-6)
    p0 = 2e6
    t = np.linspace(0, 2e-3, 21)
    res = simulate(dae, t, x0={"v.p": p0}, rtol=1e-10, atol=1e-10)
    # exact: dp/dt = (E/V) Cd A_eq sqrt(2 (ps - p)/rho)  =>  sqrt(ps - p) falls linearly
    k = 1.4e9 / 1e-4 * 0.6 * a_eq * np.sqrt(2 / 870.0)
    exact = 1e7 - (np.sqrt(1e7 - p0) - 0.5 * k * t) ** 2
    np.testing.assert_allclose(res["v.p"], exact, rtol=1e-6)
    # linearisation with the algebraic part eliminated: dṗ/dp = −k / (2√(ps − p))
    u = dae.u_default()
    z = consistent_algebraics(dae, np.array([p0]), u, dae.p_values)
    op = OperatingPoint(dae, np.array([p0]), z, u, dae.p_values)
    ss = linearise(dae, op, outputs=["v.p"])
    assert ss.A[0, 0] == pytest.approx(-k / (2 * np.sqrt(1e7 - p0)), rel=1e-9)


def test_trim_reports_unreachable_point():
    dae = series_orifices()
    with pytest.raises(TrimError, match="v.p"):
        trim(dae, at={"v.p": 2e7}, free=[])  # supply at 100 bar cannot hold 200 bar
    op = trim(dae, at={"v.p": 2e7}, free=["s.ps"])  # ... unless the supply is free
    assert op.value("s.ps") == pytest.approx(2e7, rel=1e-9)


def test_structural_errors_are_named():
    s = System("bad", [Source("s"), Volume("v1"), Volume("v2")])
    s.connect("s.P", "v1.a")
    with pytest.raises(ModelError, match="v2.a"):
        s.flatten()
    s2 = System("idx2", [Volume("v1"), Volume("v2")])
    s2.connect("v1.a", "v2.a")
    with pytest.raises(ModelError, match="index > 1"):
        s2.flatten()


def test_modal_truncation_keeps_dc_gain_and_slow_mode():
    slow = control.tf([1.0], [1 / 10.0**2, 2 * 0.1 / 10.0, 1])
    fast = control.tf([3.0], [1 / 2000.0, 1])
    g = control.ss(control.parallel(slow, fast))
    g = control.StateSpace(g.A, g.B, g.C, g.D, inputs=["u"], outputs=["y"])
    r = modal_truncation(g, f_max_hz=100.0)
    assert r.nstates == 2
    assert float(control.dcgain(r)) == pytest.approx(4.0, rel=1e-10)
    f = np.logspace(-1, 1.5, 50)
    s = 2j * np.pi * f
    # the reduced model differs from the full one by exactly the dropped mode minus its DC gain
    err = bode(g, "u", "y", f).h - bode(r, "u", "y", f).h
    np.testing.assert_allclose(err, 3.0 / (s / 2000.0 + 1) - 3.0, rtol=1e-8, atol=1e-12)


def test_balanced_truncation_keeps_integrator():
    plant = control.tf([1.0], [1, 0]) * control.tf([1.0], [1 / 50.0**2, 2 * 0.3 / 50, 1]) \
        * control.tf([1.0], [1 / 5000.0, 1])
    g = control.ss(plant)
    g = control.StateSpace(g.A, g.B, g.C, g.D, inputs=["u"], outputs=["y"])
    r = balanced_truncation(g, 3)
    lam = np.linalg.eigvals(r.A)
    assert np.min(np.abs(lam)) < 1e-6  # the integrator survives
    f = np.logspace(-1, 1, 30)
    np.testing.assert_allclose(np.abs(bode(r, "u", "y", f).h), np.abs(bode(g, "u", "y", f).h),
                               rtol=1e-2)


def test_fourier_coefficient_of_a_sine():
    t = np.linspace(0, 1, 20001)
    y = 0.3 * np.sin(2 * np.pi * 7 * t + 0.4) + 0.05 * np.sin(2 * np.pi * 21 * t)
    c1 = fourier_coefficient(t, y, 7.0)
    assert abs(c1) == pytest.approx(0.3, rel=1e-6)
    assert np.angle(c1) == pytest.approx(0.4 - np.pi / 2, abs=1e-6)
    assert abs(fourier_coefficient(t, y, 7.0, harmonic=3)) == pytest.approx(0.05, rel=1e-5)


def test_parameters_stay_symbolic():
    dae = msd()
    assert ca.depends_on(dae.f, dae.p)
    stiff = dae.with_parameters(**{"body.k": 4 * K})
    op = trim(stiff, at={"F": 4.0})
    assert op.value("x") == pytest.approx(1.0 / K)
