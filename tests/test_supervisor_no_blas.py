"""The Python supervisor's numbers do not depend on the CPU's BLAS kernel (docs/rfdi.md, "No BLAS
in the supervisor"): the same closed-loop fault run under three OpenBLAS kernels forced by
``OPENBLAS_CORETYPE`` gives the same output trace to the bit.  Before the supervisor summed
left to right, these three kernels gave three different traces of this run."""
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
KERNELS = ("Haswell", "Sandybridge", "Nehalem")
RUN = """
import hashlib, math, struct
from plant_model.plant import APVSEAPlant
from rfdi_fmu.differentiator import discretise_blas
from rfdi_fmu.supervisor import Supervisor
T = 1e-3
plant = APVSEAPlant({}, theta_o0=0.0)
sup = Supervisor({}, T)
y = plant.readings
h = hashlib.sha256()
for k in range(1500):
    t = k * T
    tau = sup.step(*y, 0.5 * math.sin(2 * math.pi * 0.5 * t))
    h.update(struct.pack("<12d", tau, *sup.r_values, *sup._thr, *sup.decision.cusum_state[:2], sup.isolated))
    if t >= 1.0 - 1e-9:
        plant.fault_motor_encoder = 1
    plant.brake = sup.brake
    y = plant.step(T, tau, 0.0, 0.0)
blas = discretise_blas(3, 2 * math.pi * 10, T, "foh")[0].ravel()
print(h.hexdigest(), sup.isolated, " ".join(float(v).hex() for v in blas))
"""


@pytest.mark.slow
def test_supervisor_trace_is_the_same_under_every_blas_kernel():
    out = {}
    for kernel in KERNELS:
        env = dict(os.environ, OPENBLAS_CORETYPE=kernel, PYTHONPATH=str(ROOT))
        r = subprocess.run([sys.executable, "-c", RUN], capture_output=True, text=True, env=env, cwd=ROOT)
        assert r.returncode == 0, r.stderr
        out[kernel] = r.stdout.split(maxsplit=2)
    traces = {k: v[0] for k, v in out.items()}
    assert all(v[1] == "1" for v in out.values()), out          # the run reached the motor encoder's isolation
    assert len(set(traces.values())) == 1, traces
    if len({v[2] for v in out.values()}) == 1:
        pytest.skip("this CPU's OpenBLAS gives the same numpy products under every kernel: the check proves nothing")
