"""Fault modes of the six components of concern (paper section 4.1), as plant inputs.

Each component has one Integer input ``fault_<component>``: 0 = healthy, other values are
the modes below.  A value set before a communication step acts for that whole step ("from
the next step"), so a master, a scenario or another tool can inject a fault at any time.
The unexpected external force is the Real input ``tau_ext`` [N m] on the output link.
"""
from __future__ import annotations

from dataclasses import dataclass

from common.names import COMPONENTS

__all__ = ["COMPONENTS", "FAULT_INPUTS", "BY_COMPONENT", "FaultInput", "HEALTHY"]


@dataclass(frozen=True)
class FaultInput:
    component: str
    modes: dict          # value -> what happens physically and what the sensors then read

    @property
    def name(self) -> str:
        return f"fault_{self.component}"

    def check(self, value) -> int:
        """The mode as int, or ValueError naming the input and the allowed modes."""
        try:
            v = int(value)
        except (TypeError, ValueError):
            v = None
        if v is None or v != value or v not in self.modes:
            raise ValueError(f"input {self.name}: {value!r} is not a fault mode; modes: "
                             + "; ".join(f"{k} = {m}" for k, m in self.modes.items()))
        return v


HEALTHY = "healthy"
FAULT_INPUTS: tuple[FaultInput, ...] = (
    FaultInput("motor_encoder", {
        0: HEALTHY,
        1: "unplugged: no more A/B edges reach the counter, theta_m stays at its last count",
        2: "decoder reset (power loss): theta_m reads 0 rad from then on"}),
    FaultInput("link_encoder", {
        0: HEALTHY,
        1: "unplugged: theta_o stays at its last count",
        2: "decoder reset (power loss): theta_o reads 0 rad from then on"}),
    FaultInput("potentiometer", {
        0: HEALTHY,
        1: "wiper open: the ADC reads its lower rail, x = -pot_range",
        2: "seized: x stays at its last reading"}),
    FaultInput("timing_belt", {
        0: HEALTHY,
        1: "timing belt 02 broken: no force between moving plant and output link; the link "
           "swings freely under gravity, the spring relaxes (x -> 0 with time constant b/k), "
           "motor and nut run on unloaded",
        2: "timing belt 01 (motor to screw) broken: motor 01 spins free of the screw; the screw "
           "side (screw, nut, moving plant: about 3 % of J_m, kept in J_m) is massless and "
           "back-drivable, so the spring sheds its force as with belt 02 and the link swings "
           "freely; the motor encoder reads the free motor"}),
    FaultInput("cable", {
        0: HEALTHY,
        1: "motor power cable broken: the motor produces no torque whatever the command; "
           "the sensors keep reading the (now unpowered) mechanism"}),
)
BY_COMPONENT = {f.component: f for f in FAULT_INPUTS}
