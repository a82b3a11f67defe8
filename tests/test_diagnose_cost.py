"""The measured-data replay's fast paths give the physics and the fits of the plain ones.

* the compiled batch loop (:mod:`discrepancy.kernel`, ``_batch.c``) against the numpy loop of
  :func:`discrepancy.apvsea.simulate` (``APVSEA_REPLAY=numpy``), rigid belt with every smooth
  effect on and belt 02 with its play;
* a column's simulation does not depend on the rest of its batch (contact sub-steps per column);
* the variable-projection tangents of the replay (:func:`discrepancy.apvsea.replay_tangents`,
  the fit's Jacobian) give the gradient of the replay's squared residual that finite
  differences of whole replays give.

The cost itself is measured by ``benchmarks/bench_diagnose.py``, never by a timed test.
"""
from __future__ import annotations

import numpy as np
import pytest

from discrepancy import kernel
from discrepancy.apvsea import ApvseaRecord, Model, replay_apvsea, replay_tangents, simulate, substeps_of
from discrepancy.synthetic import apvsea_closed_loop_log

DT = 1e-3
MODELS = {"rigid": {"F_c_screw": 15.0, "tau_c_link": 0.1, "k3": 1e8, "tau_max": 0.06, "pot_delay": 0.003},
          "backlash": {"backlash": 0.006, "tau_c_link": 0.1}}


def _batch(extra: dict, n: int = 3, windows: int = 40, length: int = 200, seed: int = 0):
    rng = np.random.default_rng(seed)
    models = [Model.from_dict({**extra, "J_m": 4e-5 * (1 + 0.1 * i), "b": 80.0 + 20 * i}) for i in range(n)]
    B = n * windows
    X0 = np.zeros((6, B))
    X0[0] = rng.normal(0.0, 20.0, B)
    X0[1] = rng.normal(0.0, 5.0, B)
    X0[2] = X0[0] * models[0].params["beta"] / models[0].params["alpha"] + rng.normal(0.0, 1e-3, B)
    X0[4] = models[0].params["beta"] * X0[0] - models[0].params["alpha"] * X0[2]
    tau = rng.normal(0.0, 0.08, (B, length))
    return models, X0, tau, rng.normal(0.0, 0.1, (B, length))


@pytest.mark.parametrize("variant", MODELS)
def test_compiled_batch_agrees_with_the_numpy_loop(monkeypatch, variant):
    if kernel.load() is None:
        pytest.skip("no C compiler: the numpy loop is the only one")
    models, X0, tau, tau_h = _batch(MODELS[variant], windows=40 if variant == "rigid" else 8, length=150)
    assert models[0].variant == variant
    ss = substeps_of(models[0], DT)
    compiled = simulate(models, X0, tau, DT, ss, tau_h=tau_h)
    monkeypatch.setenv("APVSEA_REPLAY", "numpy")
    assert kernel.engine() == "numpy"
    plain = simulate(models, X0, tau, DT, ss, tau_h=tau_h)
    for i in range(3):
        scale = np.max(np.abs(plain[i]))
        assert scale > 0.0
        assert np.max(np.abs(compiled[i] - plain[i])) <= 1e-12 * scale, i


@pytest.mark.parametrize("engine", ("c", "numpy"))
def test_a_column_does_not_depend_on_its_batch(monkeypatch, engine):
    if engine == "numpy":
        monkeypatch.setenv("APVSEA_REPLAY", "numpy")
    elif kernel.load() is None:
        pytest.skip("no C compiler")
    models, X0, tau, _ = _batch(MODELS["backlash"], windows=4, length=150)   # b differs: so do contact sub-steps
    together = simulate(models, X0, tau, DT, substeps_of(models[0], DT))
    alone = simulate(models[:1], X0[:, :4], tau[:4], DT, substeps_of(models[0], DT))
    assert np.array_equal(together[:, :4], alone)


@pytest.fixture(scope="module")
def record():
    d = {"J_m": 4.4e-5, "k": 2.6e4, "I_o": 0.027}
    log = apvsea_closed_loop_log({**d, "F_c_screw": 12.0}, d, 2.0, DT, seed=5, ref_amplitude=0.5,
                                 ref_frequency=0.6)
    rig = Model.from_dict(d)
    return rig, ApvseaRecord.from_columns("log", log, DT, rig.params)


@pytest.mark.parametrize("name", ("J_m", "k", "b", "I_o", "W", "F_c_screw"))
def test_tangents_give_the_gradient_of_the_replay(record, name):
    rig, rec = record
    L = 250
    value = rig.params[name]
    moved = rig.with_values({name: value * (1 + 1e-4) if value else 0.05})
    r0 = replay_apvsea([rig], rec, L)[0].residual
    diff = replay_apvsea([moved], rec, L)[0].residual - r0
    tangent = replay_tangents(rig, [moved], rec, L)[1][0]
    assert tangent.shape == r0.shape
    g_fd, g_t = float(np.sum(r0 * diff)), float(np.sum(r0 * tangent))
    assert abs(g_fd) > 10.0 * float(np.sum(diff * diff))           # first order dominates the step
    assert g_t == pytest.approx(g_fd, rel=2e-3)
    assert replay_tangents(rig, [rig.with_values({"backlash": 0.004})], rec, L) is None   # another variant


@pytest.mark.parametrize("extra", ({}, {"backlash": 0.004}))
def test_tangents_from_the_kept_starts_are_those_of_a_fresh_replay(record, extra):
    """The fit's Jacobian reuses the starts of the residual's replay at the same point
    (:func:`discrepancy.apvsea.tangents_at`): the very numbers of :func:`replay_tangents`."""
    from discrepancy.apvsea import replay_with_starts, tangents_at
    rig, rec = record
    model = rig.with_values(extra)
    L = 250
    perturbed = [model.with_values({name: model.params[name] * (1 + 1e-4)}) for name in ("J_m", "k", "b")]
    rep, starts = replay_with_starts(model, rec, L)
    assert np.array_equal(rep.residual, replay_apvsea([model], rec, L)[0].residual)
    assert starts.matches(model, rec, L) and not starts.matches(perturbed[0], rec, L)
    fresh = replay_tangents(model, perturbed, rec, L)[1]
    kept = tangents_at(starts, perturbed)
    for a, b in zip(fresh, kept):
        assert np.max(np.abs(a)) > 0.0
        assert np.array_equal(a, b)
    assert tangents_at(starts, [model.with_values({"backlash": 0.0 if extra else 0.004})]) is None


# ----------------------------------------------------------------------------- the axis replay

from plant_model.axis import Axis                      # noqa: E402
from discrepancy.replay import AxisRecord, replay_axis  # noqa: E402

AXES = {"every_force_effect": ({"m": 5.0, "c": 20.0}, {"coulomb_friction": {"Fc": 1.5, "dFc": 0.3, "v_s": 2e-4},
                                                       "offset": {"F0": -0.5}, "cubic_stiffness": {"k3": 4e5},
                                                       "torque_saturation": {"u_max": 2.0}}),
        "backlash_spring": ({"m": 2.0, "c": 5.0, "k": 300.0, "gain": 3.0}, {"backlash": {"width": 2e-3},
                                                                            "coulomb_friction": {"Fc": 0.4}}),
        "linear": ({"m": 1.0, "c": 0.0}, {})}


def _axis_batch(B: int = 60, L: int = 300, seed: int = 2):
    rng = np.random.default_rng(seed)
    u = np.cumsum(rng.normal(0.0, 0.4, (B, L)), axis=1)
    return u, rng.normal(0.0, 0.05, B), rng.normal(0.0, 0.02, B), rng.normal(0.0, 1e-3, B)


@pytest.mark.parametrize("name", AXES)
@pytest.mark.parametrize("substeps", (1, 3))
def test_compiled_axis_agrees_with_the_numpy_loop(name, substeps):
    if kernel.load_axis() is None:
        pytest.skip("no C compiler: the numpy loop is the only one")
    axis = Axis.from_dict(*AXES[name])
    u, y0, v0, dy = _axis_batch()
    out0 = y0 + dy if "backlash" in axis.effects else None
    plain = axis.run(u, DT, y0=y0, v0=v0, out0=out0, substeps=substeps)
    compiled = kernel.axis_run(axis, u, DT, y0, v0, out0=out0, substeps=substeps)
    scale = np.max(np.abs(plain))
    assert scale > 0.0 and np.all(np.isfinite(plain))
    assert np.max(np.abs(compiled - plain)) <= 1e-12 * scale
    again = kernel.axis_run(axis, u, DT, y0, v0, out0=out0, substeps=substeps)
    assert np.array_equal(compiled, again)                                    # bit-identical across runs
    alone = kernel.axis_run(axis, u[:5], DT, y0[:5], v0[:5], out0=None if out0 is None else out0[:5],
                            substeps=substeps)
    assert np.array_equal(compiled[:5], alone)                                # a column alone, the same


def test_axis_replay_is_the_same_in_c_and_numpy(monkeypatch):
    """The whole windowed replay (initial-state fit, play positions) agrees to rounding."""
    if kernel.load_axis() is None:
        pytest.skip("no C compiler")
    from discrepancy.synthetic import closed_loop_log
    true = Axis.from_dict(*AXES["backlash_spring"])
    log = closed_loop_log(true, 3.0, DT, seed=3, amplitude=0.05, noise_std=2e-6, quantum=1e-6)
    rec = AxisRecord.from_arrays("log", log["u"], log["y"], DT)
    model = Axis.from_dict({"m": 2.1, "c": 4.0, "k": 310.0, "gain": 3.0},
                           {"backlash": {"width": 1.8e-3}, "sensor_delay": {"tau": 1.5e-3}})
    compiled = replay_axis(model, rec, 250)
    monkeypatch.setenv("APVSEA_REPLAY", "numpy")
    assert kernel.engine() == "numpy"
    plain = replay_axis(model, rec, 250)
    assert plain.rmse > 0.0
    assert np.max(np.abs(compiled.pred - plain.pred)) <= 1e-9 * np.max(np.abs(plain.pred))
    assert compiled.rmse == pytest.approx(plain.rmse, rel=1e-9)
