"""The held-link closed loop in one process (issue 12): the Python plant and the supervisor,
the supervisor following its ``theta_ref`` input held at an angle, a fault switched on at a
time, the torque coupled as a Jacobi master (the plant applies each command one step late)
or a Gauss-Seidel one.  Used by ``benchmarks/held_sweep.py`` and ``tests/test_supervisor_held.py``.
"""
from __future__ import annotations

from plant_model.plant import APVSEAPlant
from rfdi_fmu.supervisor import NORMAL, Supervisor

ALGORITHMS = ("jacobi", "gauss-seidel")


def held_run(angle: float, t_fault: float, fault_input: str, value: float, algorithm: str = "jacobi",
             step: float = 1e-3, sup_params: dict | None = None, stop_after: float = 0.8,
             settle: float = 0.05, plant_params: dict | None = None, observe=None) -> Supervisor:
    """Hold the link at ``angle`` [rad] from rest; at ``t_fault`` [s] set plant input
    ``fault_input`` to ``value`` (``tau_ext``: an external torque [N m]); run until
    ``stop_after`` [s] after the fault, or ``settle`` [s] after the supervisor left normal
    mode.  ``plant_params``: the plant's parameters (the supervisor keeps its own, ``sup_params``);
    ``observe(t, supervisor)``, if given, is called after every supervisor step.  Returns the
    supervisor (``isolated``, ``mode``, ``switch_time``, ``candidates``, ``torque_delay``...)."""
    if algorithm not in ALGORITHMS:
        raise ValueError(f"algorithm {algorithm!r}: expected one of {', '.join(ALGORITHMS)}")
    plant = APVSEAPlant(dict(plant_params or {}), theta_o0=angle)
    sup = Supervisor(dict(sup_params or {}), step)
    jacobi = algorithm == "jacobi"
    y, tau_prev, tau_ext = plant.readings, 0.0, 0.0
    for k in range(int(round((t_fault + stop_after) / step))):
        t = k * step
        if t >= t_fault - 1e-9:
            if fault_input == "tau_ext":
                tau_ext = value
            else:
                setattr(plant, fault_input, value)
        tau = sup.step(*y, angle, t=t)
        if observe is not None:
            observe(t, sup)
        y = plant.step(step, tau_prev if jacobi else tau, 0.0, tau_ext)
        tau_prev = tau
        if sup.mode != NORMAL and t > sup.switch_time + settle:
            break
    return sup
