"""The names every layer shares, each defined once: components, isolated codes and their
labels, supervisor modes and the paper's table II, sensor channels and their SI units.

This is the bottom of the package stack (``common`` imports nothing of ours); the plant, the
supervisor, the FMU builds, the measured-data workflow and the application import these
names instead of retyping them.
"""
from __future__ import annotations

COMPONENTS = ("motor_encoder", "link_encoder", "potentiometer", "timing_belt", "cable", "external_force")
"""Component names in the order of the supervisor's ``isolated`` output (1..6; 0 = none)."""

NONE = "none"
"""Label of ``isolated`` = 0 and of a fault-free run."""

UNMATCHED = -1
"""``isolated`` when the alarm pattern matches no single fault (the supervisor then stops)."""
UNMATCHED_LABEL = "unmatched"

MODES = ("normal", "zgc", "estop")
"""Supervisor modes, indexed by the ``mode`` output (0, 1, 2)."""
NORMAL, ZGC, ESTOP = range(len(MODES))

STRATEGY = {"motor_encoder": "zgc", "link_encoder": "zgc", "potentiometer": "zgc",
            "external_force": "zgc", "timing_belt": "estop", "cable": "estop"}
"""Table II of the paper: the FTC strategy for each component's fault (ZGC while the link can
still be driven through the spring, the emergency stop when the drive train is cut)."""

SENSORS = ("theta_m", "theta_o", "x")
"""Sensor readings; index i belongs to component i + 1 (motor_encoder, link_encoder,
potentiometer)."""
SENSOR_UNITS = {"theta_m": "rad", "theta_o": "rad", "x": "m"}


def isolated_label(code: int) -> str:
    """The label of an ``isolated`` code: ``none`` (0), a component (1..6), ``unmatched`` (-1)."""
    if code == 0:
        return NONE
    if 1 <= code <= len(COMPONENTS):
        return COMPONENTS[code - 1]
    if code == UNMATCHED:
        return UNMATCHED_LABEL
    raise ValueError(f"isolated code {code}: not 0, -1 or a component 1..{len(COMPONENTS)}")


def mode_label(code: int) -> str:
    """The label of a ``mode`` code (0 normal, 1 zgc, 2 estop)."""
    if 0 <= code < len(MODES):
        return MODES[code]
    raise ValueError(f"mode code {code}: not one of 0..{len(MODES) - 1}")

PERIOD = 1e-3
"""The control and communication period of the paper's experiments [s] (1 kHz)."""
STOP_TIME = 6.0
"""Duration of the paper's experiments [s] (sections 5 and appendix A)."""
