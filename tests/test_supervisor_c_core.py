"""The generated C of the supervisor's per-sample code (fmus/sup_c/rfdi_core_generated.h) is bit
for bit the Python supervisor's: the Python supervisor runs the paper's scenarios in process
(plant + supervisor at 1 ms), every call of its residual filter / residuals / thresholds, decision,
rate filter and controllers is logged with its result, and a C harness compiled with
``-O2 -ffp-contract=off`` replays the log and compares every double by its bits."""
import math
import os
import struct
import subprocess
import zlib
from pathlib import Path

import numpy as np
import pytest

from apvsea.scenarios import PAPER_SCENARIOS
from codegen.supervisor_c import supervisor_translator
from fmus.build_me import CompilerNotFoundError, find_compiler
from plant_model.plant import APVSEAPlant
from rfdi_fmu.settings import PARAMETERS
from rfdi_fmu.supervisor import Supervisor

SRC = Path(__file__).resolve().parent.parent / "fmus" / "sup_c"
T = 1e-3
PAPER_FAULTS = [(s.input, s.fault_time, s.value) for s in PAPER_SCENARIOS if s.fault_time is not None]
"""The paper's fault scenarios (apvsea.scenarios): plant input, time [s], value."""


STATE = [py for _, py in supervisor_translator().flat_fields()]
"""Python attribute paths of the translated supervisor struct, in Supervisor_load order."""


def _state_reader(paths):
    """A function giving, for a supervisor ``s``, the values at ``paths`` in order (an int part
    indexes, a name part is an attribute), each shared prefix read once: the harness records
    read the state twice per sample, and walking every path part by part took most of this
    module's time (measured: 2.4 s -> 1.4 s of CPU per simulated second of :func:`logged_run`)."""
    from operator import attrgetter, itemgetter
    slot = {(): 0}                   # prefix -> index in the slots list
    ops = []                         # (parent slot, getter), in the order the slots are filled
    for path in paths:
        for i in range(1, len(path) + 1):
            prefix = tuple(path[:i])
            if prefix not in slot:
                part = prefix[-1]
                ops.append((slot[prefix[:-1]], itemgetter(part) if isinstance(part, int) else attrgetter(part)))
                slot[prefix] = len(slot)
    leaves = itemgetter(*(slot[tuple(p)] for p in paths))

    def read(s) -> list:
        slots = [s]
        append = slots.append
        for parent, get in ops:
            append(get(slots[parent]))
        return list(leaves(slots))
    return read


_state = _state_reader(STATE)
"""``_state(sup)``: the translated struct's values, in :data:`STATE` order."""


def _hex(values) -> str:
    return " ".join(map(float.hex, map(float, values)))


FULL_STATE = os.environ.get("APVSEA_HARNESS_FULL") == "1"
"""Step records with the whole state in hex (``U``, naming the differing field on a mismatch)
instead of its CRC-32 (``V``: the same bits compared, about SUPERVISOR_N_STATE times less text)."""


class _Delta:
    """The state before of the c / q / a harness records: the values changed since the previous
    such record (bit for bit: ``-0.0`` and NaN payloads count), as ``n index value ...``."""

    def __init__(self):
        self.prev = None

    def __call__(self, values) -> str:
        a = np.array(values, dtype=float)
        bits = a.view(np.int64)
        idx = range(len(a)) if self.prev is None else np.flatnonzero(bits != self.prev).tolist()
        self.prev = bits.copy()
        return " ".join([str(len(idx)), *(f"{i} {float.hex(float(a[i]))}" for i in idx)])


def _crc(values) -> int:
    """zlib's CRC-32 of the values as doubles in the host's byte order (the bytes the C harness hashes)."""
    return zlib.crc32(struct.pack(f"={len(values)}d", *values))


def logged_run(lines: list, params: dict, fault_input=None, t_fault=None, value=1, stop=6.0,
               host=None, corrupt=None) -> Supervisor:
    """Closed loop of the Python plant and supervisor; every per-sample call of the supervisor's
    core appended to ``lines`` as a harness record (fmus/sup_c/core_harness.c).  ``host(t, tau)``:
    the host's torque [N m] in monitor mode (applied to the plant and given as ``tau_applied``);
    ``corrupt[k] = (sensor, value)``: that reading replaced from sample k on."""
    plant = APVSEAPlant({}, theta_o0=0.0)
    sup = Supervisor(params, T)
    p = sup.params
    lines.append("P " + _hex(p[prm.name] for prm in PARAMETERS))
    flt = sup.residuals.filter
    lines.append("F " + _hex([*flt.phi.ravel(), *flt.g_prev.ravel(), *flt.g_now.ravel(), *sup.thresholds_model.floor]))
    lines.append("R " + _hex([*sup.rates.phi.ravel(), *sup.rates.g_prev.ravel(), *sup.rates.g_now.ravel()]))
    load, step, decide, rates = sup._fdi_load, sup._fdi_step, sup._decide, sup._rates
    torque, nominal, zgc, reference = sup.pid.torque, sup._x_ref.nominal, sup._x_ref.zgc, sup.reference

    def log(kind, args, result):
        lines.append(f"{kind} " + _hex([*args, *result]))
        return result

    def load_(z, u_prev):
        lines.append("L " + _hex([*np.asarray(z).ravel(), *u_prev]))
        return load(z, u_prev)

    def decide_(r, thr, const):
        alarms = decide(r, thr, const)
        d = sup.decision
        lines.append(f"D {d.policy} " + _hex([*r, *thr, *const, *d.doubt_state, *d.cusum_state, *alarms]))
        return alarms

    sup._fdi_load = load_
    sup._fdi_step = lambda *a: log("S", a, step(*a))
    sup._decide = decide_
    sup._rates = lambda *a: log("r", a, rates(*a))
    sup.pid.torque = lambda *a: log("T", a, (torque(*a),))[0]
    sup._x_ref.nominal = lambda *a: log("N", a, (nominal(*a),))[0]
    sup._x_ref.zgc = lambda *a: log("Z", a, (zgc(*a),))[0]
    class LoggedReference:                 # the reference's attributes stay readable (state records)
        def __call__(self, t):
            return log("E", (t,), reference(t))

        def __getattr__(self, name):
            return getattr(reference, name)

    sup.reference = LoggedReference()
    control = sup._control

    delta = _Delta()

    def record(kind, before, args, result):
        if FULL_STATE:
            lines.append(f"{kind} " + _hex([*before, *args, result, *_state(sup)]))
        else:
            lines.append(f"{kind.lower()} {delta(before)} " + _hex([*args, result]) + f" {_crc(_state(sup))}")

    def control_(th_m, th_o, xs, ref, rates):
        before = _state(sup)
        tau = control(th_m, th_o, xs, ref, rates)
        record("C", before, [th_m, th_o, xs, ref, *rates], tau)
        return tau

    sup._control = control_
    applied = sup._applied

    def applied_(tau_applied):
        before = _state(sup)
        v = applied(tau_applied)
        record("A", before, [tau_applied], v)
        return v

    sup._applied = applied_
    readings = sup._readings

    def readings_(values):
        before = _state(sup)
        first = readings(values)
        record("Q", before, list(values), first)
        return first

    sup._readings = readings_
    y = plant.readings
    bad = {}
    for k in range(int(round(stop / T))):
        t = k * T
        if corrupt and k in corrupt:
            bad[corrupt[k][0]] = corrupt[k][1]
        y = tuple(bad.get(i, v) for i, v in enumerate(y))
        if host is None:
            tau = sup.step(*y, 0.5 * math.sin(2 * math.pi * 0.5 * t))
        else:
            tau_host = host(t, sup.tau)
            sup.step(*y, 0.5 * math.sin(2 * math.pi * 0.5 * t), t, tau_host)
            tau = tau_host if math.isfinite(tau_host) else 0.0
        tau_ext = 0.0
        if fault_input is not None and t >= t_fault - 1e-9:
            if fault_input == "tau_ext":
                tau_ext = value
            else:
                setattr(plant, fault_input, value)
        plant.brake = sup.brake
        y = plant.step(T, tau, 0.0, tau_ext)
    return sup


@pytest.fixture(scope="module")
def harness(tmp_path_factory):
    try:
        cc = find_compiler()
    except CompilerNotFoundError as e:
        pytest.skip(str(e))
    exe = tmp_path_factory.mktemp("sup_c") / "core_harness"
    cmd = [cc, "-std=c99", "-O2", "-ffp-contract=off", "-Wall", "-Werror", "-Wno-unused-function", "-I", str(SRC),
           "-o", str(exe), str(SRC / "core_harness.c"), "-lm"]
    r = subprocess.run(cmd, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    return exe


def _replay(harness, tmp_path, lines):
    log = tmp_path / "calls.log"
    log.write_text("\n".join(lines) + "\n")
    r = subprocess.run([str(harness), str(log)], capture_output=True, text=True)
    return r


@pytest.mark.parametrize("policy", [0, 1, 2, 3], ids=["constant", "adaptive", "doubt", "cusum"])
def test_c_core_matches_python_nominal(harness, tmp_path, policy):
    lines = []
    logged_run(lines, {"policy": policy})
    r = _replay(harness, tmp_path, lines)
    assert r.returncode == 0, r.stdout + r.stderr
    n = int(r.stdout.split()[1])
    assert n >= 4 * 6000 - 10          # fdi, decision, rates, pid each about once per sample


@pytest.mark.parametrize("fault_input,t_fault,value", PAPER_FAULTS, ids=[f[0] for f in PAPER_FAULTS])
def test_c_core_matches_python_paper_faults(harness, tmp_path, fault_input, t_fault, value):
    lines = []
    sup = logged_run(lines, {}, fault_input, t_fault, value, stop=t_fault + 0.5)
    assert sup.isolated != 0                             # the run reached isolation and the switch
    assert any(line.startswith("Z") for line in lines) or sup.mode == 2
    r = _replay(harness, tmp_path, lines)
    assert r.returncode == 0, r.stdout + r.stderr


def test_c_core_matches_python_internal_reference(harness, tmp_path):
    lines = []
    logged_run(lines, {"ref_internal": 1}, stop=2.0)
    assert sum(line.startswith("E") for line in lines) >= 2000
    r = _replay(harness, tmp_path, lines)
    assert r.returncode == 0, r.stdout + r.stderr


def test_c_core_matches_python_bad_readings(harness, tmp_path):
    """Bad input: a NaN link encoder at 1.0 s, a potentiometer beyond its range at 1.5 s (the
    readings' check, hold, switch to ZGC, then the stop with two failed sensors)."""
    lines = []
    plant_readings = {1000: (1, math.nan), 1500: (2, 1.0)}
    sup = logged_run(lines, {}, stop=2.0, corrupt=plant_readings)
    assert sup.failed[1] and sup.failed[2] and sup.mode == 2
    assert sum(line[0] in "Qq" for line in lines) == 2000
    r = _replay(harness, tmp_path, lines)
    assert r.returncode == 0, r.stdout + r.stderr


def test_c_core_matches_python_monitor_mode(harness, tmp_path):
    """Monitor mode: the host's torque checked like a reading (a NaN at 1.5 s fails it)."""
    lines = []
    sup = logged_run(lines, {"monitor_only": 1}, stop=2.0,
                     host=lambda t, tau: math.nan if abs(t - 1.5) < 1e-9 else tau)
    assert sup.torque_failed and sum(line[0] in "Aa" for line in lines) == 2000
    r = _replay(harness, tmp_path, lines)
    assert r.returncode == 0, r.stdout + r.stderr


def test_c_discretisation_matches_python_startup(harness, tmp_path):
    """rfdi_fmu.startup.Discretisation translated to C: the same bits, for the residual filter
    (order 3, foh and zoh) and the rate filter (order 2) over a range of cut-offs and periods;
    and within 1e-11 of the largest entry of numpy's discretise_blas (which sums by BLAS; measured:
    at most 5.7e-12 over this grid)."""
    from rfdi_fmu.differentiator import discretise, discretise_blas
    from rfdi_fmu.startup import Discretisation
    lines = []
    for order in (2, 3):
        for wc in (2 * math.pi * 10, 2 * math.pi * 80, 3.7, 2500.0):
            for period in (1e-3, 5e-4, 2e-3):
                for foh in (True, False):
                    d = Discretisation(order, wc, period, foh)
                    phi, gp, gn = discretise_blas(order, wc, period, "foh" if foh else "zoh")
                    mine = np.array([*d.phi[:order * order], *d.g_prev[:order], *d.g_now[:order]])
                    ours = discretise(order, wc, period, "foh" if foh else "zoh")     # what the supervisor uses
                    assert np.array_equal(np.concatenate([ours[0].ravel(), ours[1], ours[2]]), mine)
                    ref = np.concatenate([phi.ravel(), gp, gn])
                    assert np.max(np.abs(mine - ref)) <= 1e-11 * np.max(np.abs(ref)), (order, wc, period, foh)
                    lines.append(f"X {order} {_hex([wc, period])} {int(foh)} {_hex(mine)}")
    r = _replay(harness, tmp_path, lines)
    assert r.returncode == 0 and "records 48 mismatches 0" in r.stdout, r.stdout + r.stderr


def test_c_l1_gain_matches_python_startup(harness, tmp_path):
    """Discretisation.l1_gain (the thresholds' noise gains) in C = in Python bit for bit, for the
    residual filter's holds and the supervisor's own ARR coefficients; within 1e-11 of numpy's
    ``sum |impulse_response @ c|`` (pairwise sum; measured <= 9.5e-13)."""
    from rfdi_fmu import _arrs
    from rfdi_fmu.differentiator import Differentiator
    from rfdi_fmu.settings import resolve
    from rfdi_fmu.startup import Discretisation
    p = resolve()
    lines = []
    for hold in ("foh", "zoh"):
        imp = Differentiator(3, p["fdi_cutoff"], T, (hold,)).impulse_response(hold)
        for terms in _arrs.residual_terms(p):
            for channel in range(len(_arrs.CHANNELS)):
                cs = [0.0, 0.0, 0.0]
                for ch, order, coef in terms:
                    if ch == channel:
                        cs[order] += coef
                if not any(cs):
                    continue
                gain = Discretisation(3, p["fdi_cutoff"], T, hold == "foh").l1_gain(*cs, len(imp))
                ref = float(np.sum(np.abs(imp @ np.array(cs))))
                assert abs(gain - ref) <= 1e-11 * ref, (hold, channel, cs)
                lines.append(f"G 3 {_hex([p['fdi_cutoff'], T])} {int(hold == 'foh')} {_hex(cs)} {len(imp)} "
                             f"{float(gain).hex()}")
    assert len(lines) >= 16
    r = _replay(harness, tmp_path, lines)
    assert r.returncode == 0 and "mismatches 0" in r.stdout, r.stdout + r.stderr


def test_harness_detects_a_flipped_bit(harness, tmp_path):
    """The comparison can fail: one expected residual off by one ulp is reported."""
    lines = []
    logged_run(lines, {}, stop=0.1)
    i = next(k for k, line in enumerate(lines) if line.startswith("S") and k > 20)
    fields = lines[i].split()
    fields[5] = float.hex(math.nextafter(float.fromhex(fields[5]), math.inf))
    lines[i] = " ".join(fields)
    r = _replay(harness, tmp_path, lines)
    assert r.returncode == 1 and "mismatches 1" in r.stdout


def test_c_variable_table_is_the_pythonfmu_supervisors(tmp_path):
    """The compiled supervisor's variable table (fmus/sup_c/rfdi_vars_generated.h) lists the built
    RFDI_Supervisor.fmu's variables: name, value reference, type, causality, in order; its
    PARAMS_DEFAULT are the parameters' start values, to the bit."""
    import re

    from fmpy import read_model_description

    from fmus.build import build_supervisor
    text = (SRC / "rfdi_vars_generated.h").read_text()
    rows = re.findall(r"\{(\d+), '(\w)', CAUS_(\w+), (?:offsetof\(Params, \w+\)|-1), \"(\w+)\"\}", text)
    defaults = [float(v.strip("()")) for v in re.findall(r"^    (\S+),  /\* ", text.split("PARAMS_DEFAULT")[1], re.M)]
    md = read_model_description(str(build_supervisor(tmp_path)))
    theirs = [(str(v.valueReference), v.type[0], v.causality.upper(), v.name) for v in md.modelVariables]
    assert len(rows) == 99 and rows == theirs          # 97 + pot_delay, force_test (settings.LATE: after the outputs)
    assert ("67", "R", "INPUT", "x") in rows and ("97", "R", "PARAMETER", "pot_delay") in rows   # no value reference moved
    assert rows[-1] == ("98", "I", "PARAMETER", "force_test")
    starts = {v.name: float(v.start) for v in md.modelVariables if v.causality == "parameter"}
    assert [starts[p.name] for p in PARAMETERS] == defaults


# ---------------------------------------------------------------------- the whole step (Supervisor_step)
def _io_names():
    from codegen.supervisor_c import _io_tables
    return _io_tables()


def _outputs(sup, names) -> list:
    """Getters of the slave's outputs after a step (rfdi_supervisor_slave._fast_outputs), in
    ``names`` order: each reads ``sup`` when called."""
    import types

    from rfdi_fmu.rfdi_supervisor_slave import _fast_outputs
    get = _fast_outputs(types.SimpleNamespace(_sup=sup))
    return [get[n] for n in names]


def step_run(lines: list, params: dict, fault=None, stop=2.0, host=None, corrupt=None, jacobi=False,
             until_alarm=False, plant_params=None, theta_o0=0.0, reference=None, human=None,
             period=T) -> Supervisor:
    """Closed loop of the Python plant and supervisor (unpatched) at 1 ms; per step an ``U`` record:
    the slave's inputs, the outputs it reads after the step and the translated struct.  ``fault``:
    (plant input, time [s], value); ``jacobi``: the plant gets the command one step late;
    ``until_alarm``: records stop before the first alarm; ``plant_params``, ``theta_o0`` [rad]: the
    plant's; ``reference(t)`` [rad], ``human(t)`` [N m]: the profiles (default: a 0.5 rad 0.5 Hz
    sine, no human torque)."""
    ins, outs = _io_names()
    plant = APVSEAPlant(plant_params or {}, theta_o0=theta_o0)
    sup = Supervisor(params, period)
    lines.append("I " + _hex([*(sup.params[prm.name] for prm in PARAMETERS), period, *_state(sup)]))
    y = plant.readings
    outputs = _outputs(sup, outs)
    bad, last_tau = {}, 0.0
    for k in range(int(round(stop / period))):
        t = k * period
        if corrupt and k in corrupt:
            bad[corrupt[k][0]] = corrupt[k][1]
        y = tuple(bad.get(i, v) for i, v in enumerate(y))
        ref = 0.5 * math.sin(2 * math.pi * 0.5 * t) if reference is None else reference(t)
        tau_host = host(t, sup.tau) if host is not None else 0.0
        values = dict(zip(("theta_m", "theta_o", "x"), y), theta_ref=ref, tau_applied=tau_host, command=0.0)
        tau = sup.step(*y, ref, t, tau_host)
        if until_alarm and not math.isnan(sup.first_alarm_time):
            break
        if FULL_STATE:
            lines.append("U " + _hex([t, *(values[n] for n in ins), *(float(get()) for get in outputs), *_state(sup)]))
        else:
            lines.append("V " + _hex([t, *(values[n] for n in ins), *(float(get()) for get in outputs)]) + " "
                         + str(_crc(_state(sup))))
        if host is not None:
            tau = tau_host if math.isfinite(tau_host) else 0.0
        applied, last_tau = (last_tau, tau) if jacobi else (tau, tau)
        tau_ext = 0.0
        if fault is not None and t >= fault[1] - 1e-9:
            if fault[0] == "tau_ext":
                tau_ext = fault[2]
            else:
                setattr(plant, fault[0], fault[2])
        plant.brake = sup.brake
        y = plant.step(period, applied, 0.0 if human is None else human(t), tau_ext)
    return sup


def _replay_ok(harness, tmp_path, lines, n_min):
    r = _replay(harness, tmp_path, lines)
    assert r.returncode == 0, r.stdout + r.stderr
    assert int(r.stdout.split()[1]) >= n_min, r.stdout


def test_the_state_crc_catches_a_one_bit_difference(harness, tmp_path):
    """The state checks by CRC are not vacuous: one step's (one _control call's) CRC off by one fails
    the replay, naming the line; the untouched logs pass."""
    lines = []
    step_run(lines, {}, stop=0.3)
    assert _replay(harness, tmp_path, lines).returncode == 0
    k = next(i for i, line in enumerate(lines) if line.startswith("V ")) + 100
    head, crc = lines[k].rsplit(" ", 1)
    lines[k] = f"{head} {(int(crc) + 1) % 2**32}"
    r = _replay(harness, tmp_path, lines)
    assert r.returncode == 1 and f"line {k + 1} step state: CRC" in r.stderr, r.stderr
    lines = []
    logged_run(lines, {}, stop=0.3)
    assert _replay(harness, tmp_path, lines).returncode == 0
    k = [i for i, line in enumerate(lines) if line.startswith("c ")][200]
    head, crc = lines[k].rsplit(" ", 1)
    lines[k] = f"{head} {(int(crc) + 1) % 2**32}"
    r = _replay(harness, tmp_path, lines)
    assert r.returncode == 1 and f"line {k + 1} control state: CRC" in r.stderr, r.stderr


@pytest.mark.parametrize("policy", [0, 1, 2, 3], ids=["constant", "adaptive", "doubt", "cusum"])
def test_c_step_matches_python_nominal(harness, tmp_path, policy):
    """Supervisor_init + Supervisor_step in C = the Python supervisor, every output and the whole
    translated state bit for bit, each step of a fault-free run (torque delay detected: 0)."""
    lines = []
    sup = step_run(lines, {"policy": policy}, stop=3.0)
    assert sup.delay_locked and sup.torque_delay == 0
    _replay_ok(harness, tmp_path, lines, 3001)


def test_c_step_matches_python_jacobi_detected_and_declared(harness, tmp_path):
    """The master's one-sample delay: detected (torque_delay -1 finds 1) and declared (1)."""
    for params in ({}, {"torque_delay": 1}):
        lines = []
        sup = step_run(lines, params, stop=2.0, jacobi=True)
        assert sup.torque_delay == 1, params
        _replay_ok(harness, tmp_path, lines, 2001)


def test_c_step_matches_python_monitor_and_bad_input(harness, tmp_path):
    """Monitor mode with a NaN host torque at 1.5 s; bad readings (NaN link encoder at 1.0 s, the
    potentiometer beyond its range at 1.5 s: ZGC, then the stop); the internal reference."""
    runs = [({"monitor_only": 1}, dict(host=lambda t, tau: math.nan if abs(t - 1.5) < 1e-9 else tau)),
            ({}, dict(corrupt={1000: (1, math.nan), 1500: (2, 1.0)})),
            ({"ref_internal": 1}, {})]
    for params, kw in runs:
        lines = []
        sup = step_run(lines, params, stop=2.0, **kw)
        assert sup.mode == (2 if params.get("ref_internal") is None else 0), params
        _replay_ok(harness, tmp_path, lines, 2001)


@pytest.mark.parametrize("fault_input,t_fault,value", PAPER_FAULTS, ids=[f[0] for f in PAPER_FAULTS])
def test_c_step_matches_python_paper_faults(harness, tmp_path, fault_input, t_fault, value):
    """The paper's faults through detection, isolation (the translated MultipleModel: candidates
    every step) and the switch, to +0.5 s: every output and the state bit for bit."""
    from common.names import COMPONENTS
    from apvsea.scenarios import PAPER_SCENARIOS as S
    component = next(sc.name for sc in S if sc.input == fault_input)
    lines = []
    sup = step_run(lines, {}, (fault_input, t_fault, value), stop=t_fault + 0.5)
    assert sup.isolated == COMPONENTS.index(component) + 1 and sup.mode != 0
    _replay_ok(harness, tmp_path, lines, int(t_fault / T) + 500)


def test_harness_detects_a_flipped_bit_in_a_step(harness, tmp_path):
    """The whole-step comparison can fail: one ulp off in one expected tau_m is reported."""
    lines = []
    step_run(lines, {}, stop=0.3)
    i = next(k for k, line in enumerate(lines) if line[0] in "UV" and k > 250)
    fields = lines[i].split()
    j = 1 + 1 + len(_io_names()[0])            # "U"/"V", t, the inputs: then tau_m
    fields[j] = float.hex(math.nextafter(float.fromhex(fields[j]), math.inf))
    lines[i] = " ".join(fields)
    r = _replay(harness, tmp_path, lines)
    assert r.returncode == 1 and "mismatches 1" in r.stdout, r.stdout + r.stderr


CAMPAIGN_RUNS = (0, 8, 4, 21, 26)
"""Of ``apvsea.campaign.sample_runs(40, 7)``: potentiometer and timing belt on a held link
(Gauss-Seidel), external force on steps (Gauss-Seidel), cable under a human's torque (Jacobi),
fault-free under a human's torque (Jacobi, first 3 s)."""


@pytest.mark.parametrize("index", CAMPAIGN_RUNS)
def test_c_step_matches_python_campaign_sample(harness, tmp_path, index):
    """Campaign runs (mismatched rig, noise seed, operating condition, master) in process: the C
    step = the Python step, every output and the state, bit for bit."""
    from apvsea.campaign import sample_runs
    from apvsea.run import profile
    spec = sample_runs(40, 7)[index]
    rig = {k: v for k, v in spec.plant.items() if k != "theta_o_start"}
    fault = None
    if spec.component != "none":
        fault = ("tau_ext" if spec.component == "external_force" else f"fault_{spec.component}",
                 spec.fault_time, spec.value)
    lines = []
    sup = step_run(lines, spec.supervisor, fault, stop=3.0 if fault is None else spec.fault_time + 1.0,
                   jacobi=spec.master == "jacobi", plant_params=rig, theta_o0=spec.plant.get("theta_o_start", 0.0),
                   reference=profile(spec.reference) if spec.reference else None,
                   human=profile(spec.human) if spec.human else None)
    if fault is not None:
        assert sup.isolated != 0, (spec.component, spec.condition)       # detected, isolated, switched
    _replay_ok(harness, tmp_path, lines, 3000 if fault is None else int((spec.fault_time + 1.0) / T))


CHANGE_RUNS = ((1813, 3), (221, 3), (1286, 3), (221, 2), ("fault-free", 3))
"""``change_test`` = 1, (run, policy): of ``apvsea.campaign.sample_runs(2000, 1)``, frozen link
encoders on a held link that the campaign missed (Gauss-Seidel, Jacobi, Jacobi;
docs/campaign_conditions/README.md section 5), one of them under the doubt index (the change
test's persistence rule), and the first fault-free held run of ``sample_runs(n, 101)``'s held
condition (3 s)."""


@pytest.mark.parametrize("index,policy", CHANGE_RUNS, ids=[f"{i}-policy{p}" for i, p in CHANGE_RUNS])
def test_c_step_matches_python_change_test(harness, tmp_path, index, policy):
    """The change test (rfdi_fmu/change_test.py, translated with its ``__init__``) through its
    alarm under the policy, the isolation and the switch: every output and the state bit for bit."""
    from apvsea.campaign import sample_runs
    from apvsea.run import profile
    if index == "fault-free":
        spec = sample_runs(10, 101, conditions=("held",), components=("none",))[0]
    else:
        spec = sample_runs(index + 1, 1)[index]
    rig = {k: v for k, v in spec.plant.items() if k != "theta_o_start"}
    fault = None if spec.fault_time is None else (f"fault_{spec.component}", spec.fault_time, spec.value)
    stop = 3.0 if fault is None else spec.fault_time + 0.6
    lines = []
    sup = step_run(lines, dict(spec.supervisor, change_test=1, policy=policy), fault, stop=stop, jacobi=spec.master == "jacobi",
                   plant_params=rig, theta_o0=spec.plant.get("theta_o_start", 0.0),
                   reference=profile(spec.reference) if spec.reference else None,
                   human=profile(spec.human) if spec.human else None)
    if fault is None:
        assert sup.change_alarm == 0 and sup.mode == 0 and sup.change.worst > 0.0
    else:
        assert sup.change_alarm == 1 and sup.isolated_name() == "link_encoder" and sup.mode == 1
    _replay_ok(harness, tmp_path, lines, int(stop / T) - 1)


FORCE_RUNS = ((224, 3), (1056, 3), (1056, 2), ("fault-free", 3))
"""``force_test`` = 1, (run, policy): of ``apvsea.campaign.sample_runs(2000, 1)``, external forces the
campaign missed before the torque change test (a human moving the link, Gauss-Seidel; held,
Gauss-Seidel), one of them under the doubt index, and the first fault-free run of
``sample_runs(n, 101)``'s human condition (3 s: the hand's swing)."""


@pytest.mark.parametrize("index,policy", FORCE_RUNS, ids=[f"{i}-policy{p}" for i, p in FORCE_RUNS])
def test_c_step_matches_python_force_test(harness, tmp_path, index, policy):
    """The torque change test (rfdi_fmu/force_test.py, translated with ``__init__`` and ``prepare``)
    through its alarm under the policy, the isolation and the switch: every output and the state
    bit for bit."""
    from apvsea.campaign import sample_runs
    from apvsea.run import profile
    if index == "fault-free":
        spec = sample_runs(10, 101, conditions=("human",), components=("none",))[0]
    else:
        spec = sample_runs(index + 1, 1)[index]
    rig = {k: v for k, v in spec.plant.items() if k != "theta_o_start"}
    fault = None if spec.fault_time is None else ("tau_ext", spec.fault_time, spec.value)
    stop = 3.0 if fault is None else spec.fault_time + 0.6
    lines = []
    sup = step_run(lines, dict(spec.supervisor, force_test=1, policy=policy), fault, stop=stop,
                   jacobi=spec.master == "jacobi", plant_params=rig, theta_o0=spec.plant.get("theta_o_start", 0.0),
                   reference=profile(spec.reference) if spec.reference else None,
                   human=profile(spec.human) if spec.human else None)
    if fault is None:
        assert sup.force_alarm == 0 and sup.mode == 0 and sup.force.worst > 0.0
    else:
        assert sup.force_alarm == 1 and sup.isolated_name() == "external_force" and sup.mode == 1
    _replay_ok(harness, tmp_path, lines, int(stop / T) - 1)


@pytest.mark.parametrize("params,period", [
    ({"pot_noise": 0.0, "change_test": 1}, 1e-3),
    ({}, 5e-4),
    ({"fdi_cutoff": 2 * math.pi * 15, "cusum_cap": 0.0, "pot_noise": 0.0, "policy": 2}, 1e-3),
    ({"torque_delay": 3, "k": 26000.0, "b": 90.0, "ctrl_cutoff": 2 * math.pi * 50, "isolation_wait": 0.05}, 2e-3),
    ({"pot_delay": 0.0042}, 1e-3),
], ids=["change-test-no-dither", "half-period", "cutoff-cap-noise", "delay-rig", "pot-delay"])
def test_c_step_matches_python_other_settings(harness, tmp_path, params, period):
    """Supervisor_init from other parameters and periods (every start-up constant: filters, gains,
    floors, the isolator's bands and waits), then a potentiometer fault through isolation: bit for bit."""
    lines = []
    sup = step_run(lines, params, ("fault_potentiometer", 0.6, 1), stop=1.0, period=period)
    assert sup.isolated != 0 and sup.mode != 0, params
    _replay_ok(harness, tmp_path, lines, int(1.0 / period))
