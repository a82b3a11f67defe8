"""The supervisor's parameters, each declared once: the plant's model and sensor parameters
(same names, units and defaults as :mod:`plant_model.parameters`, so one rig file configures
both) and the supervisor's own tunables (group ``rfdi``).

Relative uncertainties ``delta_<p>`` are the Djeziri bounds ``|dp/p| <= delta_p`` of the
supervisor's model against the real actuator; they are not the plant's parameters.  The
defaults are manufacturing tolerances of the kind of component named in each description.
"""
from __future__ import annotations

import math
from dataclasses import replace
from typing import Mapping

from plant_model.parameters import BY_NAME as PLANT_BY_NAME
from plant_model.parameters import PARAMETERS as PLANT_PARAMETERS
from plant_model.parameters import Parameter, ParameterError

from .change_test import LAG_MAX

_P = Parameter
_R = "rfdi"

POLICIES = ("constant", "adaptive", "doubt", "cusum")
"""Decision policies by code: 0 constant thresholds, 1 adaptive (Djeziri) thresholds, 2 adaptive
thresholds + doubt index (eq. 18), 3 adaptive thresholds + CUSUM on |r|/a."""

TUNABLES: tuple[Parameter, ...] = (
    _P("policy", "1", 3, 0, 3, "decision policy: 0 constant, 1 adaptive, 2 adaptive + doubt index, "
       "3 adaptive + CUSUM", "docs/rfdi.md, decision", group=_R, integer=True),
    # --- Djeziri relative uncertainty bounds ---
    _P("delta_J_m", "1", 0.2, 0.0, 10.0, "relative uncertainty of J_m", "rotor + pulley inertia estimate", group=_R),
    _P("delta_b_m", "1", 0.5, 0.0, 10.0, "relative uncertainty of b_m", "viscous friction is poorly known", group=_R),
    _P("delta_beta", "1", 1e-3, 0.0, 1.0, "relative uncertainty of beta", "ball-screw lead accuracy", group=_R),
    _P("delta_alpha", "1", 2e-3, 0.0, 1.0, "relative uncertainty of alpha", "timing-pulley pitch radius",
       group=_R),
    _P("delta_k", "1", 0.05, 0.0, 1.0, "relative uncertainty of k", "spring rate tolerance +-5 %", group=_R),
    _P("delta_b", "1", 0.3, 0.0, 10.0, "relative uncertainty of b", "damping is poorly known", group=_R),
    _P("delta_I_o", "1", 0.1, 0.0, 10.0, "relative uncertainty of I_o", "CAD inertia of link and load", group=_R),
    _P("delta_b_o", "1", 0.5, 0.0, 10.0, "relative uncertainty of b_o", "joint friction is poorly known",
       group=_R),
    _P("delta_W", "1", 0.02, 0.0, 1.0, "relative uncertainty of W", "weighed link and load", group=_R),
    _P("delta_l_c", "1", 0.02, 0.0, 1.0, "relative uncertainty of l_c", "CAD centroid", group=_R),
    _P("delta_g_tau", "1", 0.05, 0.0, 1.0, "relative uncertainty of the motor torque gain (Kt, driver)",
       "motor torque constant tolerance", group=_R),
    _P("tau_h_max", "N m", 0.3, 0.0, 100.0, "bound on the human interaction torque on the link (ARR1)",
       "light guiding by a user; the figure-14 scenarios use 0.25 N m", group=_R),
    _P("tau_f_max", "N m", 0.0, 0.0, 100.0, "bound on the link joint's friction that the model lacks "
       "(Coulomb: bearings, seals), added to ARR1's band like tau_h_max", "0 = the model's viscous b_o "
       "only; a rig's measured breakaway torque (figure 14: 0.1 N m)", group=_R),
    _P("x_max", "m", 0.0, 0.0, 1.0, "largest spring compression in fault-free use (ARR3 band x_max/beta); "
       "0 = from the rig: 4 mm times (W l_c + tau_h_max + tau_f_max) / (alpha k) over the default rig's",
       "our rig: gravity (2.9 mm at 90 deg) + tau_h_max (0.4 mm) + dynamics = 4 mm (x_max_auto)", group=_R),
    _P("noise_sigmas", "1", 5.0, 0.0, 20.0, "potentiometer noise bound in standard deviations",
       "5 sigma per sample", group=_R),
    # --- constant thresholds (policy 0) ---
    _P("thr_const1", "N m", 0.45, 0.0, 1e6, "constant threshold of ARR1 (policy 0)",
       "just above the peak adaptive threshold of the nominal 6 s run, 0.43 N m", group=_R, low_open=True),
    _P("thr_const2", "N", 1.7, 0.0, 1e9, "constant threshold of ARR2 (policy 0)",
       "peak adaptive threshold of the nominal run, 1.67 N", group=_R, low_open=True),
    _P("thr_const3", "rad", 6.4, 0.0, 1e6, "constant threshold of ARR3 (policy 0)",
       "peak adaptive threshold of the nominal run, 6.37 rad", group=_R, low_open=True),
    _P("thr_const4", "N m", 7.5e-3, 0.0, 1e6, "constant threshold of ARR4 (policy 0)",
       "peak adaptive threshold of the nominal run, 7.3e-3 N m", group=_R, low_open=True),
    # --- decision ---
    _P("doubt_limit", "1", 100, 1, 1e9, "doubt index alarm limit (policy 2): D >= limit, samples",
       "paper section 4.4: 100 at 1 kHz = 0.1 s", group=_R),
    _P("cusum_drift", "1", 1.0, 0.0, 100.0, "CUSUM drift nu on |r|/a (policy 3)",
       "1 = the adaptive threshold itself", group=_R),
    _P("cusum_h", "1", 4.0, 0.0, 1e6, "CUSUM alarm level h on sum(|r|/a - nu) (policy 3)",
       "docs/rfdi.md, decision", group=_R, low_open=True),
    _P("cusum_cap", "1", 3.0, 0.0, 1e6, "largest |r|/a one sample adds to the CUSUM (policy 3; "
       "0 = no cap): with nu + h/2 no single outlying sample can alarm",
       "docs/rfdi.md, decision: potentiometer-spike campaign", group=_R),
    _P("isolation_window", "s", 0.01, 0.0, 10.0, "least time after the first alarm before a single "
       "consistent candidate is isolated (its fault model tested on the samples since the onset)",
       "docs/rfdi.md, isolation", group=_R),
    _P("isolation_wait", "s", 0.15, 0.0, 10.0, "longest wait for the fault models to separate the "
       "candidates; then the best one, an emergency-stop candidate first (safe side)",
       "docs/rfdi.md, isolation", group=_R, low_open=True),
    _P("frozen_samples", "1", 25, 1, 1e9, "a potentiometer reading unchanged for this many samples "
       "is not a healthy noisy one (rules out the timing belt)", "docs/rfdi.md, isolation", group=_R, integer=True),
    # --- differentiators ---
    _P("fdi_cutoff", "rad/s", 2 * math.pi * 10, 0.0, 1e5, "cut-off of the residuals' filter H(s) = "
       "(wc/(s+wc))^3", "spring mode 4.8 Hz < wc/2pi; noise gain of s^2 H ~ 0.6 wc^2", group=_R, low_open=True),
    _P("ctrl_cutoff", "rad/s", 2 * math.pi * 80, 0.0, 1e5, "cut-off of the controllers' velocity "
       "filter (wc/(s+wc))^2", "closed-loop pole placement, docs/rfdi.md", group=_R, low_open=True),
    _P("control_period", "s", 1e-3, 0.0, 2e-3, "sampling period the supervisor is made for: its filters, "
       "thresholds and gains; the FMU refuses another communication step",
       "1 kHz, paper section 4.4; the controllers' poles are placed at it", group=_R, low_open=True),
    _P("monitor_only", "1", 0, 0, 1, "1: the host's own controller drives the plant; ARR4 uses the input "
       "tau_applied, outputs tau_m and mode are the supervisor's recommendation",
       "docs/rfdi.md, monitor mode", group=_R, integer=True),
    _P("torque_delay", "1", -1, -1, 10, "samples between a torque command and its application: "
       "-1 detected (0 or 1, from which explains ARR4 best before the first alarm), 0 Gauss-Seidel / "
       "in-process, 1 Jacobi master (declared: an override)", "docs/rfdi.md, masters", group=_R, integer=True),
    # --- controllers ---
    _P("tau_limit", "N m", 0.5, 0.0, 100.0, "motor torque command limit |tau_m| <= tau_limit",
       "peak torque of a 100 W motor (Kt 0.1 N m/A, 5 A)", group=_R, low_open=True),
    _P("kp_link", "N m/rad", 6.0, 0.0, 1e4, "nominal controller: link position gain",
       "link poles -12.6 +- 18.8j rad/s (linearised loop, docs/rfdi.md)", group=_R),
    _P("kd_link", "N m s/rad", 0.5, 0.0, 1e3, "nominal controller: link velocity gain",
       "least closed-loop damping ratio 0.56", group=_R),
    _P("kp_x", "N m/m", 400.0, 0.0, 1e7, "spring-compression PID: proportional gain (nominal and ZGC) on the "
       "default rig; on another rig (J_m, beta, alpha, I_o, k, b) the gains that keep its closed-loop poles "
       "(rfdi_fmu.controllers.CompressionPID)", "compression poles -87 +- 79j rad/s", group=_R),
    _P("ki_x", "N m/(m s)", 4000.0, 0.0, 1e9, "spring-compression PID: integral gain on the default "
       "rig (carried over like kp_x)",
       "integral corner kp/ki = 0.1 s", group=_R),
    _P("kd_x", "N m s/m", 6.0, 0.0, 1e5, "spring-compression PID: derivative gain (on the measured "
       "rate) on the default rig (carried over like kp_x)",
       "compression-mode damping ratio 0.74", group=_R),
    _P("zgc_damping", "N m s/rad", 0.1, 0.0, 100.0, "virtual damping of zero-gravity control "
       "(0 = the paper's pure gravity compensation)", "link at rest 0.25 s (I_o / zgc_damping) after release",
       group=_R),
    _P("omega_safe", "rad/s", 2.0, 0.0, 100.0, "speed bound of the link under ZGC and with the motor off: "
       "beyond SPEED_ONSET omega_safe a speed-limiting damping opposes the motion (zgc_speed_gain)",
       "link kinetic energy I_o omega^2 / 2 = 0.05 J, half ISO/TS 15066's lowest transient-contact "
       "energy (face, 0.11 J); centroid speed 0.3 m/s, near ISO 10218-1's 250 mm/s reduced speed "
       "(docs/rfdi.md, speed supervision)", group=_R, low_open=True),
    _P("omega_stop", "rad/s", 3.0, 0.0, 100.0, "link speed beyond which ZGC (or the motor off) ends in the "
       "emergency stop with the brake engaged", "kinetic energy 0.11 J = ISO/TS 15066 face limit "
       "(docs/rfdi.md, speed supervision)", group=_R, low_open=True),
    _P("zgc_speed_gain", "N m s/rad", 2.0, 0.0, 100.0, "speed-limiting damping of ZGC on the link speed "
       "beyond SPEED_ONSET omega_safe, at most SPEED_LAG_BUDGET I_o / (2/ctrl_cutoff + 1.5 control_period) "
       "(1.61 at 2 ms)", "1.5 N m of external torque held at 1.65 rad/s < omega_safe; 3 "
       "makes the link loop unstable at 1 ms, 2 at 2 ms (docs/rfdi.md, speed supervision)", group=_R),
    _P("overspeed_time", "s", 0.05, 0.0, 10.0, "how long the link may stay beyond omega_stop (the "
       "limiter braking it) before the emergency stop", "docs/rfdi.md, speed supervision", group=_R),
    _P("ref_internal", "1", 0, 0, 1, "1: follow the internal sine reference, ignore input theta_ref",
       "section 5.3", group=_R, integer=True),
    _P("ref_amplitude", "rad", 0.5, 0.0, 3.2, "internal sine reference: amplitude", "section 5.3", group=_R),
    _P("ref_frequency", "Hz", 0.5, 0.0, 100.0, "internal sine reference: frequency", "section 5.3", group=_R),
    _P("ref_ramp", "s", 0.5, 0.0, 100.0, "internal sine reference: soft-start time (0 = plain sine)",
       "no velocity step at t = 0", group=_R),
    _P("change_test", "1", 1, 0, 1, "1: the pose-referenced kinematic change test runs beside the ARRs (a "
       "frozen encoder on a held link); 0: off, the supervisor as without it, bit for bit",
       "docs/rfdi.md, change test", group=_R, integer=True),
    _P("force_test", "1", 1, 0, 1, "1: the pose-referenced torque change test on ARR1 runs beside the ARRs "
       "(an external torque beyond the hand's swing); 0: off, the supervisor as without it, bit for bit",
       "docs/rfdi.md, torque change test", group=_R, integer=True),
)

SHARED: tuple[Parameter, ...] = tuple(p for p in PLANT_PARAMETERS if p.group == "plant") + tuple(
    p for p in PLANT_PARAMETERS if p.group == "sensor" and p.name != "seed") + (
    replace(PLANT_BY_NAME["pot_delay"], description="delay of the potentiometer channel behind "
            "the encoders (0 = none), declared: the change test takes the encoder readings that much later "
            f"(rounded to control periods, at most {LAG_MAX} of them)",
            source="the rig's filter / ADC pipeline; the measured-data workflow names it (sensor_delay)"),)
"""Plant parameters the supervisor's model uses, under the plant's names (``pot_delay``: a rig
file naming the delay the measured-data workflow found configures both)."""
LATE = ("pot_delay", "force_test")
"""Parameters the supervisor FMUs declare after their outputs, so that adding them moved no
earlier value reference (the order of :data:`PARAMETERS` is otherwise the FMU's)."""
PARAMETERS: tuple[Parameter, ...] = SHARED + TUNABLES
BY_NAME = {p.name: p for p in PARAMETERS}


X_MAX_REF = 4.0e-3
"""[m] ``x_max`` on the default rig: its gravity compression at 90 deg (2.9 mm), the hand's
``tau_h_max`` (0.4 mm) and a margin for the dynamics."""


def _static_compression(p: Mapping[str, float]) -> float:
    """[m] what gravity at 90 deg, the hand and the joint's friction bound compress the spring."""
    return (p["W"] * p["l_c"] + p["tau_h_max"] + p["tau_f_max"]) / (p["alpha"] * p["k"])


def x_max_auto(p: Mapping[str, float]) -> float:
    """``x_max`` = 0 resolved [m]: :data:`X_MAX_REF` scaled by the rig's static compression over the
    default rig's (exactly 4 mm on the default rig).  Until 2026-12-22 4 mm on every rig, so a
    softer spring's healthy compression (4.5 mm held at 1.3 rad with a hand) alarmed ARR3 and
    was isolated as an external force (an outside probe).  A host controller (monitor mode) that
    compresses the spring more in its own motion must declare its ``x_max``."""
    ref = {q.name: q.default for q in PARAMETERS}
    return X_MAX_REF * (_static_compression(p) / _static_compression(ref))


def resolve(values: Mapping[str, float] | None = None) -> dict:
    """Defaults overridden by ``values`` (checked); plant names the supervisor does not use
    (effects, numerics, seed) are accepted and ignored, so a rig file configures both.
    ``x_max`` = 0 (the default) is resolved from the rig (:func:`x_max_auto`)."""
    out = {p.name: p.default for p in PARAMETERS}
    for name, value in (values or {}).items():
        if name in BY_NAME:
            out[name] = BY_NAME[name].check(value)
        elif name not in PLANT_BY_NAME:
            raise ParameterError(f"unknown supervisor parameter {name!r}; known: {', '.join(BY_NAME)}")
    if out["x_max"] == 0.0:
        out["x_max"] = x_max_auto(out)
    return out


__all__ = ["PARAMETERS", "TUNABLES", "SHARED", "LATE", "BY_NAME", "POLICIES", "resolve", "x_max_auto",
           "ParameterError"]
