"""Library of optional physical effects of the APVSEA, all off by default.

Each effect names where it acts and which parameters (declared in
:mod:`plant_model.parameters`) switch it on; the measured-data workflow ranks these
candidates, and a rig file that sets their parameters turns them on in the plant FMU.
"""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Effect:
    name: str
    location: str
    params: tuple[str, ...]      # parameters of the effect; all zero = off
    description: str


EFFECTS: tuple[Effect, ...] = (
    Effect("coulomb_friction", "output-link joint", ("tau_c_link",),
           "tau = tau_c_link tanh(omega_o / omega_s) opposing the link's motion [N m]"),
    Effect("coulomb_friction", "ball-screw nut", ("F_c_screw",),
           "F = F_c_screw tanh(beta omega_m / (alpha omega_s)) at the nut, beta F on the motor [N]"),
    Effect("cubic_stiffness", "series spring", ("k3",),
           "spring force k x + k3 x^3 [N] (progressive stiffening)"),
    Effect("backlash", "timing belt 02", ("backlash", "k_belt"),
           "dead zone of total width backlash [rad of link angle] between moving plant and link, "
           "contact stiffness k_belt [N/m]"),
    Effect("sensor_delay", "potentiometer", ("pot_delay",),
           "potentiometer reading delayed by pot_delay [s]"),
    Effect("torque_saturation", "motor 01", ("tau_max",),
           "applied torque clip(tau_m, -tau_max, tau_max) [N m]"),
)


def active(params) -> list[Effect]:
    """The effects whose first parameter is non-zero in ``params``."""
    return [e for e in EFFECTS if params.get(e.params[0], 0.0) != 0.0]
