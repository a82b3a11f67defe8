"""A broken timing belt is not taken for a frozen potentiometer because a healthy, noisy
potentiometer happened to read still (rfdi_fmu/isolation.py, STILL_PROBABILITY; found by an
outside probe on 2026-12-22: on a rig with a 10-bit potentiometer over +-20 mm and 10 um of noise,
28 of 300 broken belts were isolated as the potentiometer and handled with zero-gravity control)."""
from __future__ import annotations

import math
import pytest

from apvsea.campaign import sample_runs
from apvsea.run import profile
from common.names import COMPONENTS
from plant_model.parameters import defaults
from plant_model.plant import APVSEAPlant
from rfdi_fmu.isolation import STILL_NEVER, STILL_PROBABILITY
from rfdi_fmu.settings import POLICIES
from rfdi_fmu.supervisor import ESTOP, Supervisor

COARSE = {"enc_m_cpr": 20000, "enc_o_cpr": 65536, "pot_bits": 10, "pot_noise": 1e-05, "pot_range": 0.02,
          "k": 45516.252549070974, "W": 10.01208676299211, "l_c": 0.12245353457720975, "I_o": 0.03500974664340496,
          "J_m": 4.557283774829088e-05, "b": 54.92504026923772}
"""The probe's rig: a potentiometer whose noise is a quarter of its step (LSB 39 um, 10 um)."""
BELT = COMPONENTS.index("timing_belt") + 1


def test_still_samples_from_the_noise_and_the_step():
    """``still_samples`` is the fewest samples a healthy reading at the middle of a step stays on
    it with probability <= STILL_PROBABILITY: ``P^n <= 1e-6 < P^(n-1)``; our rig 55, the coarse 265;
    no noise: never; never fewer than ``frozen_samples``."""
    for rig, expected in (({}, 55), (COARSE, 265)):
        iso = Supervisor(rig).isolator
        p = Supervisor(rig).params
        lsb = 2.0 * p["pot_range"] / (1 << int(p["pot_bits"]))
        stay = math.erf(lsb / (2.0 * math.sqrt(2.0) * p["pot_noise"]))
        n = iso.still_samples
        assert n == expected and stay ** n <= STILL_PROBABILITY < stay ** (n - 1)
    assert Supervisor({"pot_noise": 0.0}).isolator.still_samples == STILL_NEVER
    assert not Supervisor({"pot_noise": 0.0}).isolator.pot_noisy
    assert Supervisor({"frozen_samples": 500}).isolator.still_samples == 500


def _belt_run(spec, rig):
    d = defaults()
    plant_params = {k: v for k, v in spec.plant.items() if k != "theta_o_start"}
    for p in ("k", "b", "I_o", "W"):            # the campaign's mismatch, around the rig's values
        plant_params[p] = rig[p] * spec.plant[p] / d[p]
    plant = APVSEAPlant({**rig, **plant_params}, theta_o0=spec.plant.get("theta_o_start", 0.0))
    sup = Supervisor(dict(spec.supervisor, **rig, policy=POLICIES.index("cusum")))
    ref = profile(spec.reference) if spec.reference else (lambda t: 0.0)
    hand = profile(spec.human) if spec.human else (lambda t: 0.0)
    y, tau_prev, applied = plant.readings, 0.0, False
    for k in range(int(round((spec.fault_time + 0.5) / 1e-3))):
        t = k * 1e-3
        if not applied and t >= spec.fault_time - 1e-9:
            applied = True
            plant.fault_timing_belt = int(spec.value)
        tau = sup.step(*y, ref(t), t=t)
        y = plant.step(1e-3, tau_prev if spec.master == "jacobi" else tau, hand(t), 0.0)
        tau_prev = tau
    return sup


@pytest.mark.parametrize("index", [1, 8, 9, 55, 59, 73, 74, 78])
def test_a_broken_belt_on_a_coarse_potentiometer_rig_is_stopped(index):
    """The probe's first eight belt faults handled with ZGC (campaign sampling, seed 909, belt
    faults only, the coarse rig given to plant and supervisor), in process: isolated as the belt,
    the emergency stop."""
    spec = sample_runs(index + 1, 909, components=("timing_belt",))[index]
    sup = _belt_run(spec, COARSE)
    assert sup.isolated == BELT and sup.mode == ESTOP, (sup.isolated_name(), sup.mode_name())
