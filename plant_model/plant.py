"""The APVSEA plant as a plain Python class: state equations, integrator, sensors, faults.

The state is ``X = (theta_m [rad], omega_m [rad/s], theta_o [rad], omega_o [rad/s], x [m],
delta [m])`` (``delta``: belt-02 contact stretch, used only with backlash).  The state
equations are generated from the bond graph (:mod:`codegen.plant`).

Integration: fixed internal sub-steps ``h <= h_int`` (:func:`substeps`; a step across an edge
of the backlash play is retaken with sub-steps of two belt-contact time constants,
:data:`CONTACT_STEP`) of the linearly implicit midpoint rule
(one-stage Rosenbrock method, gamma = 1/2):

    (I - h/2 J(X_n)) k = h f(X_n, u),   X_{n+1} = X_n + k

with the exact Jacobian J; the sub-step, linear solve included, is generated straight-line
code (:func:`codegen.plant.substep`).  It is second order, A-stable (no step-size limit from the stiff
spring, the belt contact or the regularised Coulomb friction) and, like the trapezoidal rule,
adds no numerical damping to the oscillatory spring mode, so energy balances hold.  Inputs
are held over a communication step (zero-order hold, as a co-simulation master gives them).
"""
from __future__ import annotations

import math
from typing import Callable, Mapping, NamedTuple

import numpy as np

from . import _equations as eqs
from .faults import BY_COMPONENT
from .parameters import PARAMETERS, resolve
from .sensors import Encoder, Potentiometer

class Equations(NamedTuple):
    """The generated functions of one belt variant (:mod:`plant_model._equations`)."""
    rhs: Callable      # dX/dt
    jac: Callable      # d(dX/dt)/dX
    force: Callable    # spring force F [N]
    substep: Callable  # one linearly implicit midpoint sub-step
    energy: Callable   # stored energy [J]


EQUATIONS = {v: Equations(getattr(eqs, f"rhs_{v}"), getattr(eqs, f"jac_{v}"), getattr(eqs, f"force_{v}"),
                          getattr(eqs, f"substep_{v}"), getattr(eqs, f"energy_{v}")) for v in ("rigid", "broken", "backlash")}
_B = [q.name for q in PARAMETERS].index("b")
"""Position of the spring damping ``b`` in the generated functions' parameter tuple."""
NEWTON_ITERATIONS = 50
"""Newton iterations of the static spring deflection (quadratic convergence: far more than
enough for any k3 in its range)."""
FAULT_NAMES = tuple(f.name for f in BY_COMPONENT.values())
_FAULT_MODES = tuple((f.name, frozenset(f.modes)) for f in BY_COMPONENT.values())


#: Steps across an edge of belt 02's play are retaken with sub-steps of at most
#: ``CONTACT_STEP`` contact time constants ``b / (k + k_belt)`` (about 46 us with the
#: defaults), where the midpoint rule's amplification of the contact mode,
#: ``(1 + z/2) / (1 - z/2)`` at ``z = -h (k + k_belt) / b``, is 0.  With ``h`` = 0.5 ms
#: (``z`` about -11, amplification -0.7) across the edges the belt rang: the stretch kept
#: falling back into the play while the spring was loaded, and the motor angle and the
#: compression were 45 noise floors off within 0.25 s.  Inside the play and in lasting
#: contact the ``h_int`` sub-steps are accurate (the ringing needs the switching).
CONTACT_STEP = 2.0


def substeps(params: Mapping[str, float], dt: float) -> int:
    """Fixed internal sub-steps of a step of ``dt`` [s]: ``h = dt / n <= h_int`` [s]."""
    return max(1, math.ceil(dt / params["h_int"] - 1e-9))


def contact_substeps(params: Mapping[str, float], dt: float) -> int:
    """Sub-steps of a step of ``dt`` [s] in which belt 02 enters or leaves its play (backlash):
    also ``h <= CONTACT_STEP * b / (k + k_belt)`` [s] (with ``b > 0``); never fewer than
    :func:`substeps`."""
    n = substeps(params, dt)
    if params["b"] > 0.0:
        hc = CONTACT_STEP * params["b"] / (params["k"] + params["k_belt"])
        n = max(n, math.ceil(dt / hc - 1e-9))
    return n


def half_play(params: Mapping[str, float]) -> float:
    """Half the play of belt 02 in stretch units [m]: ``alpha backlash / 2``."""
    return 0.5 * params["alpha"] * params["backlash"]


def contact_mode(delta, half):
    """Belt-02 contact mode of the stretch ``delta`` [m] for the half play ``half`` [m]:
    -1 / +1 in contact on either side, 0 inside the play (works on numpy arrays too)."""
    return (delta > half) * 1 - (delta < -half) * 1


def belt_stretch_at_rest(params: Mapping[str, float], x: float) -> float:
    """Belt-02 stretch ``delta`` [m] carrying the spring force ``F = k x + k3 x^3`` [N] at rest:
    ``sign(F) (alpha backlash / 2 + |F| / k_belt)``, the play taken up on the loaded side (0
    without backlash or without load)."""
    if params["backlash"] <= 0.0:
        return 0.0
    force = params["k"] * x + params["k3"] * x * x * x
    if force == 0.0:
        return 0.0
    return math.copysign(half_play(params) + abs(force) / params["k_belt"], force)


class InputError(ValueError):
    """An input value (torque, fault mode) that the plant cannot take; names the input."""


class APVSEAPlant:
    """APVSEA actuator: ``step(dt, tau_m, tau_h, tau_ext)`` advances by ``dt`` [s] and samples
    the sensors; the fault modes are the attributes ``fault_<component>`` (Integer), the
    holding brake on motor 01 the attribute ``brake`` (0 released, 1 engaged)."""

    def __init__(self, params: Mapping[str, float] | None = None, theta_o0: float = 0.0):
        self.params = resolve(params)
        self._p = tuple(self.params[q.name] for q in PARAMETERS)
        p = self.params
        self.gamma = p["alpha"] / p["beta"]
        for name in FAULT_NAMES:
            setattr(self, name, 0)
        self.brake = 0
        self.theta_brake = 0.0
        self.time = 0.0
        self.X = self.equilibrium(theta_o0)
        self.theta_brake = float(self.X[0])
        self.tau_act = 0.0
        self.enc_m = Encoder(p["enc_m_cpr"])
        self.enc_o = Encoder(p["enc_o_cpr"])
        self.pot = Potentiometer(p["pot_range"], p["pot_bits"], p["pot_noise"], p["pot_delay"], p["seed"],
                                 p["pot_spike_rate"], p["pot_spike_amp"])
        self.readings = (0.0, 0.0, 0.0)
        self._sample(1e-3)

    # ------------------------------------------------------------------ set-up
    def equilibrium(self, theta_o: float) -> np.ndarray:
        """Static state at link angle ``theta_o`` [rad]: the spring carries the gravity torque,
        alpha (k x + k3 x^3) = W l_c sin(theta_o) (Newton, generated from the bond graph:
        :func:`plant_model._equations.static_compression`); with backlash belt 02 carries the same force
        (:func:`belt_stretch_at_rest`); the motor angle follows from x and the stretch."""
        p = self.params
        x = eqs.static_compression(theta_o, self._p)      # generated from the graph, as in C
        delta = belt_stretch_at_rest(p, x)
        theta_m = (x + delta + p["alpha"] * theta_o) / p["beta"]
        return np.array([theta_m, 0.0, theta_o, 0.0, x, delta])

    def variant(self) -> str:
        """Belt variant of the equations: either broken belt (mode 1, belt 02; mode 2, belt 01)
        leaves a massless, back-drivable part between motor and link (docs/model.md, 5)."""
        if self.fault_timing_belt:
            return "broken"
        return "backlash" if self.params["backlash"] > 0.0 else "rigid"

    # ------------------------------------------------------------------ physics
    def applied_torque(self, tau_m: float) -> float:
        """Motor torque reaching the rotor [N m]: 0 with a broken cable, else saturated."""
        if self.fault_cable:
            return 0.0
        t = self.params["tau_max"]
        return min(max(tau_m, -t), t) if t > 0.0 else tau_m

    def spring_force(self) -> float:
        """F = k x + k3 x^3 + b dx/dt [N] in the current state."""
        return EQUATIONS[self.variant()].force(self.X, (self.tau_act, 0.0, 0.0, float(self.brake), self.theta_brake),
                                                   self._p)

    def energy(self) -> float:
        """Stored energy [J]: kinetic, spring, belt-02 contact (with backlash), and gravity
        (zero with the link hanging down), derived from the bond graph's storages."""
        return EQUATIONS[self.variant()].energy(self.X, (self.tau_act, 0.0, 0.0, float(self.brake), self.theta_brake),
                                                    self._p)

    def step(self, dt: float, tau_m: float, tau_h: float = 0.0, tau_ext: float = 0.0) -> tuple:
        """Advance by ``dt`` [s] with inputs held; return the sensor readings (theta_m, theta_o, x)."""
        for name, v in (("tau_m", tau_m), ("tau_h", tau_h), ("tau_ext", tau_ext)):
            if not math.isfinite(v):
                raise InputError(f"input {name} = {v} [N m] is not finite; the step was not taken")
        for name, modes in _FAULT_MODES:
            if getattr(self, name) not in modes:
                raise InputError(f"input {name} = {getattr(self, name)}: not a fault mode {sorted(modes)}")
        if self.brake not in (0, 1):
            raise InputError(f"input brake = {self.brake}: expected 0 (released) or 1 (engaged)")
        variant = self.variant()
        substep = EQUATIONS[variant].substep
        p = self._p
        if variant == "broken" and self.params["b"] <= 0.0:
            # no damper: the massless moving plant sheds the spring's force at once
            self.X[4] = 0.0
            p = p[:_B] + (1.0,) + p[_B + 1:]
        self.tau_act = self.applied_torque(tau_m)
        u = (self.tau_act, tau_h, tau_ext, float(self.brake))
        n = substeps(self.params, dt)
        if variant == "backlash":
            X = self._backlash_step(u, p, dt, n)
        else:
            X, h = self.X, dt / n
            for _ in range(n):
                X = substep(X, u + (self.theta_brake,), p, h)
                self._slip(X[0])
        if not all(map(math.isfinite, X)):
            raise FloatingPointError(f"plant state not finite at t = {self.time + dt:.6f} s: {X}")
        self.X = np.array(X)
        self.time += dt
        return self._sample(dt)

    def _backlash_step(self, u, p, dt: float, n: int):
        """The step with belt 02's play: ``n`` sub-steps, retaken from the start with
        :func:`contact_substeps` if the belt entered or left its play at any of them (see
        :data:`CONTACT_STEP`)."""
        substep = EQUATIONS["backlash"].substep
        half = half_play(self.params)
        mode = contact_mode(self.X[5], half)
        X, h, switched, anchor = self.X, dt / n, False, self.theta_brake
        for _ in range(n):
            X = substep(X, u + (self.theta_brake,), p, h)
            self._slip(X[0])
            switched = switched or contact_mode(X[5], half) != mode
        if switched:
            nf = contact_substeps(self.params, dt)
            if nf > n:
                X, h, self.theta_brake = self.X, dt / nf, anchor
                for _ in range(nf):
                    X = substep(X, u + (self.theta_brake,), p, h)
                    self._slip(X[0])
        return X

    def _slip(self, theta_m: float) -> None:
        """The brake's anchor angle ``theta_brake`` [rad] after a sub-step: released, it follows
        the motor; engaged, it stays put while the hub's torque ``k_brake (theta_m -
        theta_brake)`` is within the holding torque and slides to keep it there beyond
        (elasto-plastic stiction, docs/model.md)."""
        if not self.brake:
            self.theta_brake = theta_m
            return
        p = self.params
        e = p["k_brake"] * (theta_m - self.theta_brake)
        if e > p["tau_brake"]:
            self.theta_brake = theta_m - p["tau_brake"] / p["k_brake"]
        elif e < -p["tau_brake"]:
            self.theta_brake = theta_m + p["tau_brake"] / p["k_brake"]

    def _sample(self, dt: float) -> tuple:
        X = self.X
        self.readings = (self.enc_m.read(X[0], self.fault_motor_encoder),
                         self.enc_o.read(X[2], self.fault_link_encoder),
                         self.pot.read(X[4], self.fault_potentiometer, dt))
        return self.readings
