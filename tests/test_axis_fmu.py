"""The single-axis FMU equals the FMI-free axis core, every effect on."""
import numpy as np
import pytest
from fmpy import simulate_fmu

from plant_model.axis import Axis

EFFECTS = {"coulomb_friction": {"Fc": 20.0, "dFc": 2.0, "v_s": 1e-3}, "offset": {"F0": -3.0},
           "cubic_stiffness": {"k3": 1e5}, "backlash": {"width": 2e-4}, "sensor_delay": {"tau": 3.5e-3},
           "torque_saturation": {"u_max": 150.0}}
NOMINAL = {"m": 95.0, "c": 200.0, "k": 50.0, "gain": 1.0}


@pytest.fixture(scope="module")
def axis_fmu(fmu_dir):
    from fmus.build import build_axis
    return build_axis(fmu_dir)


@pytest.mark.parametrize("effects", [{}, EFFECTS], ids=["nominal", "all_effects"])
def test_fmu_matches_the_core(axis_fmu, effects):
    dt, n = 1e-3, 2000
    t = np.arange(n) * dt
    u = 200.0 * np.sin(2 * np.pi * 1.5 * t) + 60.0 * np.sign(np.sin(2 * np.pi * 0.4 * t))
    axis = Axis.from_dict(NOMINAL, effects)
    core = axis.run(axis.delayed_input(u, dt), dt, 0.01, 0.0)
    start = dict(NOMINAL, y0=0.01, v0=0.0)
    for e, vals in effects.items():
        start[f"{e}_on"] = 1
        start.update({f"{e}_{k}": v for k, v in vals.items()})
    inp = np.zeros(n, dtype=[("time", "f8"), ("u", "f8")])
    inp["time"], inp["u"] = t, u
    r = simulate_fmu(str(axis_fmu), stop_time=(n - 1) * dt, step_size=dt, output_interval=dt, input=inp,
                     start_values=start)
    assert np.ptp(core) > 0.01                                  # the axis really moves
    np.testing.assert_allclose(r["y"][:n], core, rtol=0, atol=1e-12)
