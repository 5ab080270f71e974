"""Base compliance: the actuator's cylinder mounted on a spring–damper base, not on the ground.

A long-stroke actuator is bolted to a frame or a floor that gives under the actuator force. The
cylinder body (with what moves with it, reduced to one mass M_b) sits on a spring k_b and a
damper c_b to the ground (a single-degree-of-freedom foundation, e.g. Den Hartog, *Mechanical
Vibrations*, §2.1; seed Chapter 1 names the mounting stiffness as a limit of the bandwidth):

    M_b ẍ_b = −F_int − k_b x_b − c_b ẋ_b,

with x_b the base displacement (+ along the actuator's +x) and F_int the internal force the
piston exerts on the load, whose reaction acts on the cylinder: hydraulic force, the friction
between piston and cylinder and the end-stop force (F_int = F_hyd − F_fric + F_stop). The load
is on the piston: its absolute acceleration is a_abs = (F_int − F_g + F_ext)/M, and the piston
position measured in the cylinder, x, moves with ẍ = a_abs − ẍ_b. An accelerometer on the load
reads a_abs, the position encoder in the cylinder reads x.

Used by :class:`~hydrodesign.components.actuator.Actuator` (effect ``base_compliance``). The
parameters are declared here once (:data:`BASE_PARAMETERS`) and added to its table.
"""

from __future__ import annotations

import casadi as ca

from hydrodesign.core import Component, Effect, nonnegative, positive

BASE_PARAMETERS = (
    positive("M_base", "kg", 500.0, "mass of the cylinder body and the base part moving with "
             "it", source="assumed (SIMONA-scale frame)"),
    positive("k_base", "N/m", 2.0e7, "stiffness of the cylinder mounting to ground",
             source="assumed (base mode ≈ 30 Hz with M_base)"),
    nonnegative("c_base", "N*s/m", 1.0e4, "damping of the cylinder mounting to ground",
                source="assumed (≈ 5 % of critical with M_base, k_base)"),
)

BASE_EFFECT = Effect("base_compliance", False, "cylinder on a spring-damper base: the "
                     "reaction of the actuator force moves the cylinder")


def base_acceleration(c: Component, f_int: ca.SX) -> ca.SX:
    """States ``x_base``, ``v_base`` of component ``c`` (module docstring) driven by the
    reaction −``f_int``; returns the base acceleration ẍ_b."""
    x_b = c.state("x_base", "m", "base (cylinder) displacement, + along +x", nominal=1e-4)
    v_b = c.state("v_base", "m/s", "base (cylinder) velocity", nominal=1e-2)
    a_b = (-f_int - c.par("k_base") * x_b - c.par("c_base") * v_b) / c.par("M_base")
    c.ode(x_b, v_b)
    c.ode(v_b, a_b)
    c.output("x_base", "m", "base (cylinder) displacement", x_b, nominal=1e-4)
    return a_b
