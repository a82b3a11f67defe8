"""The paper's fault scenarios (section 5 and appendix A) as data: what fails, when, how.

A scenario is a list of timed events on the plant's fault inputs (applied by the master's
scenario manipulator, outside the stepping loop) plus, for the figure-14 runs, the decision
policy the supervisor uses and a bounded human interaction torque.
"""
from __future__ import annotations

from dataclasses import dataclass, field

from common.names import COMPONENTS, NONE, STOP_TIME
from plant_model.parameters import defaults
from rfdi_fmu.settings import POLICIES


@dataclass(frozen=True)
class FaultScenario:
    """``component`` fails at ``fault_time`` [s] by setting the plant input ``input`` to ``value``."""

    name: str
    description: str
    component: str = NONE
    fault_time: float | None = None
    input: str = ""
    value: float = 1
    stop_time: float = STOP_TIME
    supervisor: dict = field(default_factory=dict)      # supervisor parameters (e.g. the policy)
    truth: dict = field(default_factory=dict)           # true plant parameters, off the model
    human: tuple = ()                                   # (amplitude [N m], frequency [Hz]) of tau_h, or a profile
    reference: tuple = ()                               # theta_ref profile (apvsea.run.profile), if manipulated
    algorithm: str = "gauss-seidel"                     # master: "gauss-seidel" (apvsea.system.ORDER) or "jacobi"
    paper: str = ""
    commands: tuple = ()            # (time [s], supervisor command): 0 task, 1 motor off, 2 hand guiding
    user: tuple = ()                # (start [s], end [s], amplitude [N m], frequency [Hz]; 0 Hz = constant)
    released_at: float | None = None    # [s] the user lets go of the link (fig15)

    def events(self) -> list[tuple[float, str, float]]:
        """``(time [s], "comp.<input>", value)`` events for :class:`cosim.manipulator.Scenario`:
        the fault and the operator's commands."""
        out = [(t, "supervisor.command", int(c)) for t, c in self.commands]
        if self.component != NONE:
            out.append((self.fault_time, f"plant.{self.input}", self.value))
        return sorted(out, key=lambda e: e[0])


EXTERNAL_TORQUE = 1.5
"""Unexpected external torque [N m]: well beyond the human interaction bound the supervisor
is told of (``tau_h_max``)."""

PAPER_SCENARIOS = (
    FaultScenario("nominal", "sine tracking, no fault", paper="section 5.3"),
    FaultScenario("motor_encoder", "motor-01 encoder unplugged (count frozen) at 2.3 s", "motor_encoder",
                  2.3, "fault_motor_encoder", 1, paper="figures 16-17"),
    FaultScenario("link_encoder", "output-link encoder unplugged (count frozen) at 3.2 s", "link_encoder",
                  3.2, "fault_link_encoder", 1, paper="figure A.1"),
    FaultScenario("potentiometer", "potentiometer wiper open (reads the rail) at 2.2 s", "potentiometer",
                  2.2, "fault_potentiometer", 1, paper="figure A.2"),
    FaultScenario("external_force", f"unexpected external torque of {EXTERNAL_TORQUE} N m from 4.1 s",
                  "external_force", 4.1, "tau_ext", EXTERNAL_TORQUE, paper="figure A.3"),
    FaultScenario("cable", "motor power cable broken at 3.2 s", "cable", 3.2, "fault_cable", 1,
                  paper="figure A.4"),
    FaultScenario("timing_belt", "timing belt 02 broken at 2.8 s", "timing_belt", 2.8,
                  "fault_timing_belt", 1, paper="table II (no figure in the paper)"),
)

assert {s.component for s in PAPER_SCENARIOS} == set(COMPONENTS) | {NONE}


FIG14_OFFSETS = {"k": 0.92, "I_o": 1.08, "b": 1.2, "W": 1.03}
"""Factors of the true plant parameters of the figure-14 runs on the supervisor's nominal ones."""
FIG14_MISMATCH = {name: defaults()[name] * factor for name, factor in FIG14_OFFSETS.items()}
"""True plant parameters of the figure-14 runs, off the supervisor's nominal model (k -8 %,
I_o +8 %, b +20 %, W +3 %) as on a real rig."""


FIG14_FRICTION = 0.1
"""[N m] Coulomb friction of the rig's link joint (``tau_c_link``) in the figure-14 runs: the
disturbance a real rig has and the supervisor's model (viscous ``b_o`` only) lacks -- two
deep-groove bearings and a lip seal on the joint shaft; the supervisor is told its bound
(``tau_f_max``), as it is told the human's."""


def figure14(policies: dict) -> tuple[FaultScenario, ...]:
    """The unexpected-force run of figure 14 under each decision policy: a bounded human
    interaction torque, a plant whose parameters are off the model and a link joint with
    Coulomb friction the model lacks (:data:`FIG14_FRICTION`): what makes constant thresholds
    raise false alarms before the fault."""
    ext = next(s for s in PAPER_SCENARIOS if s.name == "external_force")
    return tuple(FaultScenario(f"fig14_{name}", f"figure 14: {ext.description}, human torque, mismatch, "
                               f"policy {name}", ext.component, ext.fault_time, ext.input, ext.value,
                               supervisor={"policy": code, "tau_f_max": FIG14_FRICTION},
                               truth=dict(FIG14_MISMATCH, tau_c_link=FIG14_FRICTION), human=(0.25, 0.7),
                               paper="figure 14")
                 for name, code in policies.items())


FIG15_ZGC_AT = 3.0
"""[s] figure 15: stage 1 (motor off, brake released) until then, stage 2 (ZGC) after."""
FIG15_RELEASED_AT = 3.9
"""[s] figure 15: the user lets go of the link (its torque is 0 from then on)."""
FIG15 = FaultScenario(
    "fig15", "figure 15: stage 1 motor off, brake released, the user swings the link (0.25 N m at 0.7 Hz, "
    f"the pendulum's own frequency); stage 2 from {FIG15_ZGC_AT} s ZGC, the user lifts the link "
    f"(0.2 N m) and lets go at {FIG15_RELEASED_AT} s", commands=((0.0, 1), (FIG15_ZGC_AT, 2)),
    user=((0.0, FIG15_ZGC_AT, 0.25, 0.7), (FIG15_ZGC_AT + 0.3, FIG15_RELEASED_AT, 0.2, 0.0)),
    released_at=FIG15_RELEASED_AT, supervisor={"ref_internal": 0}, paper="figure 15")
"""The zero-gravity-control experiment of section 5.2: the user's torques stay within the
human bound the supervisor is told of (``tau_h_max``), so fault detection runs on.  Let go
at 1.0 rad/s and 0.45 rad, the link coasts under ZGC's virtual damping to 0.72 rad and is
held there against gravity."""


def all_scenarios() -> tuple[FaultScenario, ...]:
    """The six faults, the nominal run, the figure-14 run under each decision policy, and the
    figure-15 zero-gravity run."""
    return PAPER_SCENARIOS + figure14({name: code for code, name in enumerate(POLICIES)}) + (FIG15,)
