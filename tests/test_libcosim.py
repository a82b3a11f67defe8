"""Another tool chain: the paper's fault scenarios in libcosim (libcosimpy) with our two FMUs
give the isolated component and mode-switch time of our master.

libcosim steps Jacobi, so the supervisor runs with ``torque_delay = 1`` there (its ARR4 then
pairs each torque command with the step the plant applies it in).  Against our master on the
same system and algorithm (Jacobi) the results are the same to the step; against our master
as ``apvsea simulate`` runs it (Gauss-Seidel, supervisor first, ``torque_delay = 0``) the
isolated component is the same and the mode switches within one step (with the first-crossing
isolation before issue 12 the potentiometer scenario switched 2 steps earlier under Jacobi;
with the fault models both switch at 2.218 s).
"""
from __future__ import annotations

import numpy as np
import pytest

from cosim import GaussSeidel, simulate_system
from apvsea.scenarios import PAPER_SCENARIOS
from apvsea.system import ORDER, coupled_system, defaults_for
from tests.conftest_system import real_supervisor_fmu, standin_fmu  # noqa: F401

pytest.importorskip("libcosimpy")
from cosim.libcosim import simulate_libcosim  # noqa: E402

H = 1e-3
ALGORITHM_SHIFT: dict[str, int] = {}
"""Measured mode-switch shift [steps], Jacobi (libcosim) minus Gauss-Seidel, where it exceeds one step."""
RECORD = ["plant.theta_m", "plant.theta_o", "plant.x", "supervisor.tau_m", "supervisor.mode", "supervisor.isolated"]


def switch_time(result) -> float | None:
    """First recorded time with mode != normal [s], None if it never leaves normal."""
    moved = np.flatnonzero(result["supervisor.mode"] != 0)
    return float(result["time"][moved[0]]) if moved.size else None


def system_for(plant_fmu, supervisor_fmu, scenario, torque_delay):
    params = defaults_for(supervisor_fmu)
    params["supervisor"] = dict(params.get("supervisor", {}), **scenario.supervisor, torque_delay=torque_delay)
    return coupled_system(plant_fmu, supervisor_fmu, step=H, parameters=params)


@pytest.mark.parametrize("scenario", PAPER_SCENARIOS, ids=[s.name for s in PAPER_SCENARIOS])
def test_libcosim_isolates_and_switches_as_our_master(scenario, plant_fmu, real_supervisor_fmu):
    jacobi_system = system_for(plant_fmu, real_supervisor_fmu, scenario, torque_delay=1)
    theirs = simulate_libcosim(jacobi_system, scenario.stop_time, scenario=scenario.events(), record=RECORD)
    ours_jacobi = simulate_system(jacobi_system, scenario.stop_time, scenario=scenario.events(),
                                  record=RECORD, progress=False)
    ours = simulate_system(system_for(plant_fmu, real_supervisor_fmu, scenario, torque_delay=0),
                           scenario.stop_time, algorithm=GaussSeidel(list(ORDER)),
                           scenario=scenario.events(), record=RECORD, progress=False)
    assert len(theirs) == len(ours) == round(scenario.stop_time / H) + 1
    assert np.allclose(theirs["time"], ours["time"], rtol=0, atol=1e-12)
    # same algorithm: every mode and isolation sample and every sensor reading the same
    for name in ("supervisor.mode", "supervisor.isolated", "plant.theta_m", "plant.theta_o", "plant.x"):
        assert np.array_equal(theirs[name], ours_jacobi[name]), name
    # apvsea simulate's algorithm: same isolated component, mode switch within one step
    assert theirs["supervisor.isolated"][-1] == ours["supervisor.isolated"][-1]
    assert theirs["supervisor.mode"][-1] == ours["supervisor.mode"][-1]
    t_theirs, t_ours = switch_time(theirs), switch_time(ours)
    if scenario.component == "none":
        assert t_theirs is None and t_ours is None
        assert theirs["supervisor.isolated"][-1] == 0
    else:
        assert t_theirs is not None and t_ours is not None, (t_theirs, t_ours)
        assert switch_time(ours_jacobi) == t_theirs
        shift = round((t_theirs - t_ours) / H)
        if scenario.name in ALGORITHM_SHIFT:
            assert shift == ALGORITHM_SHIFT[scenario.name], (t_theirs, t_ours)
        else:
            assert abs(shift) <= 1, (t_theirs, t_ours)
        assert t_ours > scenario.fault_time            # no switch before the fault


def test_libcosim_applies_events_at_the_master_grid_point(plant_fmu, standin_fmu):
    """Mechanics on the stand-in: an event between grid points acts from the next one, as in
    our master (Jacobi), sample by sample."""
    system = coupled_system(plant_fmu, standin_fmu, step=H)
    events = [(0.7005, "plant.fault_motor_encoder", 1), (0.3, "plant.tau_ext", 0.4)]
    theirs = simulate_libcosim(system, 1.0, scenario=events, record=RECORD)
    ours = simulate_system(system, 1.0, scenario=events, record=RECORD, progress=False)
    for name in RECORD:
        assert np.allclose(theirs[name], ours[name], rtol=0, atol=1e-9), name
    k = round(0.701 / H)   # motor encoder frozen from the step starting at 0.701 s
    assert np.all(theirs["plant.theta_m"][k + 1:] == theirs["plant.theta_m"][k + 1])
    assert theirs["plant.theta_m"][k] != theirs["plant.theta_m"][k - 5]
    shifted = simulate_system(system, 1.0, scenario=[(0.702, "plant.fault_motor_encoder", 1), events[1]],
                              record=RECORD, progress=False)
    assert not np.array_equal(shifted["plant.theta_m"], theirs["plant.theta_m"])
