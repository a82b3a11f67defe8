"""The master's C step loop (cosim/native.py) against its Python loop: the same results bit
for bit -- recorded outputs and non-outputs, scenario events, time tables (Real and
Integer), both algorithms, a run continued and an observer added later, an FMU failing in
doStep, a slave asking to terminate, an interrupt -- and the compiled pair's campaign runs."""
from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
import pytest
from pythonfmu.builder import FmuBuilder

from cosim import (Execution, Interrupted, Scenario, SimulationError, System, TimeSeriesObserver, TimeTable,
                   clear_interrupt, request_interrupt, simulate_system)
from cosim import native
from tests.conftest import assert_same_bits

TOYS = Path(__file__).parent / "toyfmus"
pytestmark = pytest.mark.skipif(not native.available(), reason="no C compiler for the native step loop")


@pytest.fixture(scope="module")
def toys(tmp_path_factory) -> dict[str, Path]:
    out = tmp_path_factory.mktemp("toyfmus")
    return {name: Path(FmuBuilder.build_FMU(TOYS / f"toy_{name}.py", dest=out))
            for name in ("integrator", "gain", "faulty")}


def loop_system(toys) -> System:
    """src (integrator of a driven input) -> gain -> sink, plus a clock whose Integer input
    ``fault`` is driven by a table and whose outputs feed nothing, and a free integrator."""
    return System(components={"sink": toys["integrator"], "gain": toys["gain"], "src": toys["integrator"],
                              "clock": toys["faulty"], "free": toys["integrator"]},
                  connections=[("src.y", "gain.u"), ("gain.y", "sink.u")],
                  parameters={"gain": {"g": 2.0}, "clock": {"t_fail": 100.0}}, step=0.01)


RECORD = ["sink.y", "gain.y", "src.y", "src.u", "gain.u", "gain.g", "clock.n", "clock.half",
          "clock.fault_seen", "clock.fault", "free.u", "free.y"]


def both(run):
    """``run(native)`` on the Python loop and on the C loop."""
    out = []
    for flag in (False, None):
        out.append(run(flag))
    return out


def assert_same_results(a, b):
    assert a.dtype == b.dtype
    for name in a.dtype.names:
        assert_same_bits(b[name], a[name], err_msg=name)


@pytest.mark.parametrize("algorithm", ["jacobi", "gauss-seidel"])
def test_tables_events_and_non_outputs_bit_for_bit(toys, algorithm):
    def run(flag):
        with Execution(loop_system(toys), algorithm, native=flag) as ex:
            hooks = [Scenario([(0.123, "free.u", -1.5), (0.5, "free.u", 3.0)]),
                     TimeTable("src.u", lambda t: math.sin(7.0 * t) + 0.1),
                     TimeTable("clock.fault", lambda t: int(t * 10) % 4)]
            return simulate_system(ex.system, 0.9, scenario=hooks[0], manipulators=hooks[1:], record=RECORD,
                                   progress=False, execution=ex)
    py, c = both(run)
    assert len(py) == 91 and len(set(py["src.u"].tolist())) > 80 and set(py["clock.fault"].tolist()) == {0, 1, 2, 3}
    assert py["free.u"][13:15].tolist() == [0.0, -1.5] and py["free.u"][-1] == 3.0
    assert_same_results(py, c)


def test_a_table_before_a_python_hook_keeps_their_order(toys):
    """A Python hook after a time table on the same variable wins, in both loops."""
    class Late:
        variable = "src.u"

        def start(self, execution, k, k_end):
            self._ex = execution
            return 40

        def commence(self, k, t):
            self._ex.set_value("src.u", 5.0)
            return k + 1 if k < 44 else 10**9

    def run(flag):
        with Execution(loop_system(toys), "gauss-seidel", native=flag) as ex:
            return simulate_system(ex.system, 0.6, manipulators=[TimeTable("src.u", lambda t: t), Late()],
                                   record=RECORD, progress=False, execution=ex)
    py, c = both(run)
    assert py["src.u"][41:46].tolist() == [5.0] * 5 and py["src.u"][47] != 5.0
    assert_same_results(py, c)


def test_a_hook_that_only_looks_like_a_table_stays_python(toys):
    """A manipulator with ``variable`` and an array ``values`` (discrepancy.confirm's replayed
    input has both) is not a time table: it runs as its own hook, in both loops (it was taken
    for a table and its array called: TypeError in the CI run of 2026-12-16)."""
    class Replay:
        def __init__(self):
            self.variable, self.values = "src.u", np.linspace(0.0, 3.0, 61)

        def start(self, execution, k, k_end):
            self._ex = execution
            return k

        def commence(self, k, t):
            self._ex.set_value(self.variable, float(self.values[min(k, len(self.values) - 1)]))
            return k + 1

    def run(flag):
        with Execution(loop_system(toys), "gauss-seidel", native=flag) as ex:
            return simulate_system(ex.system, 0.6, manipulators=[Replay()], record=RECORD, progress=False,
                                   execution=ex)
    py, c = both(run)
    replayed = set(np.linspace(0.0, 3.0, 61).tolist())
    assert set(py["src.u"].tolist()) <= replayed and len(set(py["src.u"].tolist())) > 50
    assert_same_results(py, c)


def test_a_continued_run_and_a_late_observer(toys):
    def run(flag):
        with Execution(loop_system(toys), "gauss-seidel", native=flag) as ex:
            first = TimeSeriesObserver(RECORD)
            ex.add_observer(first)
            ex.add_manipulator(TimeTable("src.u", lambda t: 1.0 + t * t))
            ex.simulate_until(0.37)
            late = TimeSeriesObserver(["sink.y", "src.u"])
            ex.add_observer(late)
            ex.simulate_until(1.0)
            assert ex.step_count == 100
            return first.result(), late.result()
    (a, b), (c, d) = both(run)
    assert len(a) == 101 and len(b) == 63          # the late one from t = 0.38 s
    assert_same_results(a, c)
    assert_same_results(b, d)


def faulty(toys, mode) -> System:
    return System(components={"clock": toys["faulty"], "ramp": toys["integrator"]},
                  connections=[("clock.t", "ramp.u")],
                  parameters={"clock": {"t_fail": 0.25, "mode": mode}}, step=0.1)


def test_a_failing_doStep_gives_the_same_error_and_rows(toys):
    def run(flag):
        with Execution(faulty(toys, 0), native=flag) as ex:
            with pytest.raises(SimulationError) as info:
                simulate_system(ex.system, 1.0, progress=False, execution=ex)
            return info.value, ex.step_count
    (e1, k1), (e2, k2) = both(run)
    assert (e2.component, e2.function, e2.status, e2.time, k2) == (e1.component, e1.function, e1.status, e1.time, k1)
    assert (e1.function, k1) == ("fmi2DoStep", 2) and len(e1.result) == 3
    assert_same_results(e1.result, e2.result)


def test_a_terminate_request_gives_the_same_rows(toys):
    def run(flag):
        with Execution(faulty(toys, 1), native=flag) as ex:
            with warnings.catch_warnings(record=True) as w:
                warnings.simplefilter("always")
                r = simulate_system(ex.system, 1.0, progress=False, execution=ex)
            assert any("clock asked to terminate" in str(x.message) for x in w)
            return r, ex.terminated_by, ex.step_count
    (r1, by1, k1), (r2, by2, k2) = both(run)
    assert (by1, k1) == (by2, k2) == ("clock", 2)
    assert_same_results(r1, r2)


def test_an_interrupt_stops_at_the_same_step(toys):
    class Interrupt:
        def start(self, execution, k, k_end):
            return 150

        def commence(self, k, t):
            request_interrupt()
            return 10**9

    def run(flag):
        with Execution(loop_system(toys), "gauss-seidel", native=flag) as ex:
            try:
                with pytest.raises(Interrupted) as info:
                    simulate_system(ex.system, 5.0, manipulators=[Interrupt(), TimeTable("src.u", lambda t: t)],
                                    record=RECORD, progress=False, execution=ex)
            finally:
                clear_interrupt()
            return info.value, ex.step_count
    (e1, k1), (e2, k2) = both(run)
    assert k1 == k2 == 192 and e1.time == e2.time     # the check at the next multiple of 64 steps
    assert_same_results(e1.result, e2.result)


def test_the_compiled_pairs_campaign_runs_bit_for_bit(all_fmus, monkeypatch):
    """A run per operating condition on the compiled pair (when built) and the pythonfmu pair,
    with instances reused: every recorded signal equal in both loops."""
    from apvsea import campaign
    from apvsea.run import close_reused, run
    folder = all_fmus[0].parent
    pairs = [False] + ([True] if (folder / "RFDI_Supervisor_C.fmu").exists() else [])
    every = campaign.sample_runs(60, seed=11)
    specs = [next(s for s in every if s.condition == c) for c in campaign.CONDITIONS][:4]
    for compiled in pairs:
        for s in specs:
            sc = s.scenario()
            results = []
            for flag in ("0", "1"):
                monkeypatch.setenv("COSIM_NATIVE", flag)
                results.append(run(sc, folder, supervisor=s.supervisor, truth=s.plant, progress=False,
                                   compiled=compiled, reuse=True))
            assert_same_results(*results)
    close_reused()


def test_the_c_loop_is_the_one_that_runs(toys, monkeypatch):
    """With the compiled loop available the steps go through it (not the Python loop), in
    blocks of at most INTERRUPT_EVERY steps; with native=False never."""
    from cosim import execution
    blocks = []
    real = execution._NativePlan.run
    monkeypatch.setattr(execution._NativePlan, "run", lambda self, k, stop: blocks.append(stop - k) or real(self, k, stop))
    for flag, expected in ((None, [64, 64, 22]), (False, [])):
        blocks.clear()
        with Execution(loop_system(toys), "gauss-seidel", native=flag) as ex:
            simulate_system(ex.system, 1.5, manipulators=[TimeTable("src.u", lambda t: t)], progress=False,
                            execution=ex)
        assert blocks == expected


def test_profile_blocks_are_the_profiles_bit_for_bit():
    """apvsea.run.profile_block (the time tables' blocks) against profile (one call per step)
    over the campaign's sampled references and human torques, every kind."""
    from apvsea import campaign
    from apvsea.run import profile, profile_block
    t0, h, n = 0.25, 1e-3, 3001
    times = t0 + np.arange(0, n) * h
    kinds = set()
    for s in campaign.sample_runs(150, seed=5):
        for spec in (s.reference, s.human):
            if spec:
                kinds.add(spec[0] if isinstance(spec[0], str) else "human sine")
                f = profile(spec)
                assert_same_bits(profile_block(spec)(times), np.array([f(t0 + i * h) for i in range(n)], float),
                                 err_msg=str(spec))
    assert kinds == {"hold", "sine", "steps", "chirp", "multisine", "human sine"}
    for spec in (("sine", 0.1, 0.5, 1.0, 0.0), ("chirp", 0.0, 0.2, 0.1, 2.0, 6.0, 0.0)):   # no soft start
        f = profile(spec)
        assert_same_bits(profile_block(spec)(times), np.array([f(t0 + i * h) for i in range(n)], float))


def _state(ex) -> dict:
    """Every output and the non-outputs of RECORD, now."""
    out = {t: a.copy() for t, a in ex.outputs.items()}
    out.update({n: np.asarray(ex.get_value(n)) for n in RECORD if ex.output_index(n) is None})
    return out


def _assert_same_state(a, b):
    assert a.keys() == b.keys()
    for name in a:
        assert_same_bits(b[name], a[name], err_msg=name)


@pytest.mark.parametrize("algorithm", ["jacobi", "gauss-seidel"])
def test_advance_in_pieces_is_simulate_until_bit_for_bit(toys, algorithm):
    """Execution.advance (a host's doStep: the step loop without its per-call set-up) in
    pieces of 1, 7, 64 and 28 steps, a Python hook added in between and removed, an observer
    added later: the same outputs, non-outputs and rows as one simulate_until, in both loops."""
    def reference(flag):
        with Execution(loop_system(toys), algorithm, native=flag) as ex:
            ex.set_value("src.u", 0.5)
            ex.simulate_until(0.72)
            late = TimeSeriesObserver(["sink.y", "src.y", "clock.n"])
            ex.add_observer(late)
            ex.simulate_until(1.0)
            return _state(ex), late.result(), ex.step_count

    def pieces(flag):
        with Execution(loop_system(toys), algorithm, native=flag) as ex:
            ex.set_value("src.u", 0.5)
            for n in (1, 7, 64):
                ex.advance(n)
            ex.advance(0)
            late = TimeSeriesObserver(["sink.y", "src.y", "clock.n"])
            ex.add_observer(late)
            ex.advance(28)
            return _state(ex), late.result(), ex.step_count

    runs = [run(flag) for run in (reference, pieces) for flag in (False, None)]
    state, rows, k = runs[0]
    assert k == 100 and len(rows) == 28 and rows["clock.n"].tolist() == list(range(73, 101)) and state["Real"].any()
    for other_state, other_rows, other_k in runs[1:]:
        assert other_k == k
        _assert_same_state(state, other_state)
        assert_same_results(rows, other_rows)


@pytest.mark.parametrize("flag", [False, None])
def test_a_failure_or_a_terminate_request_inside_an_advance_of_several_steps(toys, flag):
    """The step from 0.2 s fails (mode 0) or asks to terminate (mode 1) inside an advance of
    5 steps from 0.1 s: the same step count, error time and final outputs as simulate_until;
    advance gives no warning of the request (its caller reports it), simulate_until does."""
    def run(mode, by_advance):
        with Execution(faulty(toys, mode), native=flag) as ex:
            with warnings.catch_warnings(record=True) as w:
                warnings.simplefilter("always")
                try:
                    if by_advance:
                        ex.advance(1)
                        ex.advance(5)
                    else:
                        ex.simulate_until(0.6)
                    error = None
                except SimulationError as e:
                    error = (e.component, e.function, e.status, e.time)
            return error, ex.terminated_by, ex.step_count, ex.outputs["Real"].copy(), [str(x.message) for x in w]

    failed = [run(0, by_advance) for by_advance in (False, True)]
    assert failed[0][:3] == failed[1][:3] == (("clock", "fmi2DoStep", failed[0][0][2], 0.2), None, 2)
    assert_same_bits(failed[1][3], failed[0][3])
    asked = [run(1, by_advance) for by_advance in (False, True)]
    assert asked[0][1:3] == asked[1][1:3] == ("clock", 2) and asked[0][0] is asked[1][0] is None
    assert_same_bits(asked[1][3], asked[0][3])
    assert any("clock asked to terminate the simulation in the step from t = 0.2 s" in m for m in asked[0][4])
    assert not any("terminate" in m for m in asked[1][4])
    with Execution(faulty(toys, 1), native=flag) as ex:
        ex.advance(3)
        with pytest.raises(RuntimeError, match="terminated by clock"):
            ex.advance(1)


def test_advance_builds_the_c_program_once_without_observers_or_tables(toys, monkeypatch):
    """The cheap path: without observers and time tables the C loop's program is built once
    for all advances (and runs, a Python hook in between); an observer or a table gets its
    own program per run."""
    from cosim import execution
    built = []
    real = execution._NativePlan.__init__
    monkeypatch.setattr(execution._NativePlan, "__init__",
                        lambda self, ex, lib, tables, k_end: built.append(len(tables)) or real(self, ex, lib, tables,
                                                                                                 k_end))
    with Execution(loop_system(toys), "gauss-seidel") as ex:
        for _ in range(20):
            ex.advance(1)
        ex.add_manipulator(Scenario([(0.25, "free.u", 2.0)]))
        ex.simulate_until(0.3)
        assert built == [0] and ex.step_count == 30 and ex.get_value("free.u") == 2.0
        ex.manipulators.clear()
        ex.add_manipulator(TimeTable("src.u", lambda t: t))
        ex.advance(1)
        ex.advance(1)
        assert built == [0, 1, 1]
        ex.manipulators.clear()
        ex.add_observer(TimeSeriesObserver(["sink.y"]))
        ex.advance(1)
        ex.advance(1)
        assert built == [0, 1, 1, 0, 0]
