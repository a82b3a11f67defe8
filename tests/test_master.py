"""Tests of the co-simulation master (cosim): algorithms, initialisation, scenarios, errors,
SSD/TOML descriptions and result compatibility with fmpy, on tiny pythonfmu FMUs."""
from __future__ import annotations

import csv
import io
import itertools
from pathlib import Path

import numpy as np
import pytest
from fmpy.ssp.ssd import validate_tree
from fmpy.util import read_csv, write_csv
from fmpy.validation import validate_fmu
from lxml import etree
from pythonfmu.builder import FmuBuilder

from cosim import (Event, Execution, GaussSeidel, ProgressBar, Scenario, SimulationError, System,
                   gauss_seidel_order, load_system, simulate_system)

TOYS = Path(__file__).parent / "toyfmus"


@pytest.fixture(scope="session")
def fmus(tmp_path_factory) -> dict[str, Path]:
    """The toy FMUs, built once per session: integrator, gain, faulty clock."""
    out = tmp_path_factory.mktemp("toyfmus")
    return {name: Path(FmuBuilder.build_FMU(TOYS / f"toy_{name}.py", dest=out))
            for name in ("integrator", "gain", "faulty")}


def oscillator(fmus, w=2.0, h=0.01) -> System:
    """Two integrators in a loop: a' = -w b, b' = w a, a(0) = 1, b(0) = 0."""
    return System(components={"a": fmus["integrator"], "b": fmus["integrator"]},
                  connections=[("a.y", "b.u"), ("b.y", "a.u")],
                  parameters={"a": {"x0": 1.0, "k": -w}, "b": {"k": w}}, step=h)


def chain(fmus, h=0.1, order=("sink", "gain", "src")) -> System:
    """src (ramp y = t) -> gain (y = 2 u) -> sink (integrator), declared in ``order``."""
    paths = {"sink": fmus["integrator"], "gain": fmus["gain"], "src": fmus["integrator"]}
    return System(components={n: paths[n] for n in order},
                  connections=[("src.y", "gain.u"), ("gain.y", "sink.u")],
                  parameters={"src": {"u": 1.0}, "gain": {"g": 2.0}}, step=h)


def test_toy_fmus_pass_fmpy_validation(fmus):
    for path in fmus.values():
        assert validate_fmu(str(path)) == []


@pytest.mark.parametrize("algorithm", ["jacobi", "gauss-seidel"])
def test_oscillator_matches_discrete_and_analytic_solution(fmus, algorithm):
    w, h, n = 2.0, 0.01, 300
    result = simulate_system(oscillator(fmus, w, h), n * h, algorithm=algorithm, progress=False)
    assert len(result) == n + 1
    assert np.allclose(result["time"], h * np.arange(n + 1), rtol=0, atol=1e-12)
    # One step: Jacobi is explicit Euler, Gauss-Seidel (a, then b) symplectic Euler.
    if algorithm == "jacobi":
        step = np.array([[1.0, -w * h], [w * h, 1.0]])
    else:
        step = np.array([[1.0, -w * h], [w * h, 1.0 - (w * h) ** 2]])
    x, expected = np.array([1.0, 0.0]), []
    for _ in range(n + 1):
        expected.append(x)
        x = step @ x
    expected = np.array(expected)
    assert np.allclose(result["a.y"], expected[:, 0], rtol=0, atol=1e-12)
    assert np.allclose(result["b.y"], expected[:, 1], rtol=0, atol=1e-12)
    t = result["time"]
    radius = np.hypot(result["a.y"], result["b.y"])
    if algorithm == "jacobi":
        # explicit Euler grows the amplitude by sqrt(1 + (w h)^2) per step
        assert np.allclose(radius, (1 + (w * h) ** 2) ** (np.arange(n + 1) / 2), rtol=1e-12)
    else:
        assert np.max(np.abs(radius - 1)) < w * h
    # first order in h against cos/sin
    assert np.max(np.abs(result["a.y"] - np.cos(w * t))) < w * h * (1 + w * t[-1])
    assert np.max(np.abs(result["b.y"] - np.sin(w * t))) < w * h * (1 + w * t[-1])


def test_gauss_seidel_steps_in_graph_order_not_declaration_order(fmus):
    h, n = 0.1, 10
    system = chain(fmus, h)
    with Execution(system, "gauss-seidel") as ex:
        assert ex.algorithm.sequence == ["src", "gain", "sink"]
    k = np.arange(n + 1)
    gs = simulate_system(system, n * h, algorithm="gauss-seidel", progress=False)
    # sink gets 2 t_{k+1} in step k: sink(t_n) = h^2 n (n + 1)
    assert np.allclose(gs["sink.y"], h * h * k * (k + 1), rtol=0, atol=1e-12)
    jac = simulate_system(system, n * h, algorithm="jacobi", progress=False)
    # Jacobi delays by one step per hop: sink gets 2 t_{k-1}: sink(t_n) = h^2 (n - 1)(n - 2)
    expected = h * h * np.maximum(k - 1, 0) * np.maximum(k - 2, 0)
    assert np.allclose(jac["sink.y"], expected, rtol=0, atol=1e-12)
    # the declared (reverse) order as an explicit Gauss-Seidel order is as slow as Jacobi
    rev = simulate_system(system, n * h, algorithm=GaussSeidel(["sink", "gain", "src"]), progress=False)
    assert np.allclose(rev["sink.y"], expected, rtol=0, atol=1e-12)


def test_gauss_seidel_order_breaks_cycles_by_rule():
    # acyclic: feeders first whatever the declaration order
    assert gauss_seidel_order(["c", "b", "a"], [("a.y", "b.u"), ("b.y", "c.u")]) == ["a", "b", "c"]
    # 2-cycle fed from outside: tie broken by declaration order
    conns = [("s.y", "p.u"), ("p.y", "q.u"), ("q.y", "r.u"), ("r.y", "q.v")]
    assert gauss_seidel_order(["p", "q", "r", "s"], conns) == ["s", "p", "q", "r"]
    # 3-cycle a->b->c->a plus b->a: fewest inputs from unplaced members first
    conns = [("a.y", "b.u"), ("b.y", "c.u"), ("c.y", "a.u"), ("b.z", "a.v")]
    for names in itertools.permutations("abc"):
        order = gauss_seidel_order(list(names), conns)
        assert order[0] in ("b", "c") and sorted(order) == ["a", "b", "c"]
    assert gauss_seidel_order(["a", "b", "c"], conns) == ["b", "c", "a"]
    # independent components keep declaration order
    assert gauss_seidel_order(["x", "w"], []) == ["x", "w"]


def test_initial_exchange_settles_feedthrough_chain(fmus):
    h = 0.1
    system = System(components={"g2": fmus["gain"], "sink": fmus["integrator"],
                                "g1": fmus["gain"], "src": fmus["integrator"]},
                    connections=[("src.y", "g1.u"), ("g1.y", "g2.u"), ("g2.y", "sink.u")],
                    parameters={"src": {"x0": 3.0, "k": 0.0}, "g1": {"g": 2.0}, "g2": {"g": 5.0}},
                    step=h)
    result = simulate_system(system, 2 * h, record=["g1.y", "g2.y", "sink.u", "sink.y"], progress=False)
    assert result["g1.y"][0] == 6.0
    assert result["g2.y"][0] == 30.0
    assert result["sink.u"][0] == 30.0  # an input, read from the FMU
    assert result["sink.y"][1] == pytest.approx(30.0 * h, abs=1e-12)


def test_scenario_event_acts_on_the_step_starting_at_its_grid_point(fmus):
    h = 0.1
    system = System(components={"ramp": fmus["integrator"]}, parameters={"ramp": {"k": 1.0}}, step=h)
    scenario = Scenario([(0.6, "ramp.u", -2.0), Event(0.25, "ramp.u", 1.0)])
    result = simulate_system(system, 1.0, scenario=scenario, record=["ramp.y", "ramp.u"], progress=False)
    t = result["time"]
    # 0.25 lies between grid points: it acts from 0.3; 0.6 is a grid point: it acts from 0.6
    expected = np.where(t <= 0.3, 0.0, np.where(t <= 0.6, t - 0.3, 0.3 - 2.0 * (t - 0.6)))
    assert np.allclose(result["ramp.y"], expected, rtol=0, atol=1e-12)
    # the row at a grid point holds the value of the step that ended there
    u = dict(zip(np.round(t, 9), result["ramp.u"]))
    assert (u[0.3], u[0.4], u[0.6], u[0.7]) == (0.0, 1.0, 1.0, -2.0)
    assert [(round(tk, 9), e.value) for tk, e in scenario.applied] == [(0.3, 1.0), (0.6, -2.0)]


def test_scenario_sets_integer_fault_input(fmus):
    system = System(components={"clock": fmus["faulty"]}, parameters={"clock": {"t_fail": 10.0}}, step=0.1)
    result = simulate_system(system, 0.5, scenario=[(0.2, "clock.fault", 2.0)], progress=False)
    assert result["clock.fault_seen"].tolist() == [0, 0, 0, 2, 2, 2]
    with pytest.raises(ValueError, match="not an Integer"):
        simulate_system(system, 0.5, scenario=[(0.2, "clock.fault", 1.5)], progress=False)


def test_scenario_refuses_targets_it_cannot_change(fmus):
    with pytest.raises(ValueError, match="connected input"):
        simulate_system(chain(fmus), 0.5, scenario=[(0.2, "gain.u", 1.0)], progress=False)
    with pytest.raises(ValueError, match="cannot be changed"):
        simulate_system(chain(fmus), 0.5, scenario=[(0.2, "gain.g", 1.0)], progress=False)


def faulty_system(fmus, mode: int) -> System:
    return System(components={"clock": fmus["faulty"], "ramp": fmus["integrator"]},
                  connections=[("clock.t", "ramp.u")],
                  parameters={"clock": {"t_fail": 0.25, "mode": mode}}, step=0.1)


def test_fmu_error_stops_cleanly_and_keeps_results(fmus):
    with pytest.raises(SimulationError) as info:
        simulate_system(faulty_system(fmus, mode=0), 1.0, progress=False)
    e = info.value
    assert (e.component, e.function, e.status) == ("clock", "fmi2DoStep", 4)  # pythonfmu: Fatal
    assert e.time == pytest.approx(0.2)
    assert any("toy failure before t=0.3" in m for _, _, m in e.log)
    assert "clock" in str(e) and "t = 0.2 s" in str(e) and "toy failure" in str(e)
    r = e.result
    assert r.dtype.names == ("time", "clock.t", "clock.n", "clock.half", "clock.fault_seen", "ramp.y")
    assert np.allclose(r["time"], [0.0, 0.1, 0.2])
    assert np.allclose(r["clock.t"], [0.0, 0.1, 0.2])
    assert r["clock.n"].tolist() == [0, 1, 2] and r["clock.n"].dtype == np.int32
    assert r["clock.half"].tolist() == [False, False, True]
    assert np.allclose(r["ramp.y"], [0.0, 0.0, 0.01])  # Jacobi: integrates clock.t of the step start


def test_fmu_terminate_request_returns_results_so_far(fmus):
    with pytest.warns(RuntimeWarning, match="clock asked to terminate"):
        r = simulate_system(faulty_system(fmus, mode=1), 1.0, progress=False)
    assert np.allclose(r["time"], [0.0, 0.1, 0.2])


def test_system_checks(fmus):
    with pytest.raises(ValueError, match="more than once"):
        System(components={"a": fmus["gain"], "b": fmus["gain"]}, connections=[("a.y", "b.u"), ("b.y", "b.u")])
    with pytest.raises(ValueError, match="no component"):
        System(components={"a": fmus["gain"]}, connections=[("a.y", "c.u")])
    mismatch = System(components={"c": fmus["faulty"], "r": fmus["integrator"]}, connections=[("c.n", "r.u")])
    with pytest.raises(ValueError, match="types Integer -> Real"):
        Execution(mismatch)
    backwards = System(components={"a": fmus["gain"], "b": fmus["gain"]}, connections=[("a.u", "b.u")])
    with pytest.raises(ValueError, match="from an output to an input"):
        Execution(backwards)


def test_ssd_round_trip(fmus, tmp_path):
    system = System(components={"clock": fmus["faulty"], "ramp": fmus["integrator"], "gain": fmus["gain"]},
                    connections=[("clock.t", "ramp.u"), ("ramp.y", "gain.u")],
                    parameters={"clock": {"t_fail": 10.0, "mode": 1}, "ramp": {"x0": 0.5, "k": 0.1},
                                "gain": {"g": -3.0}},
                    step=0.05, name="toys", stop_time=0.5)
    path = system.to_ssd(tmp_path / "SystemStructure.ssd")
    root = etree.parse(str(path)).getroot()
    validate_tree(root, "SystemStructureDescription.xsd")  # fmpy's SSP 1.0 schema
    ns = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription"}
    connections = root.findall("ssd:System/ssd:Connections/ssd:Connection", ns)
    assert [(c.get("startElement"), c.get("startConnector"), c.get("endElement"), c.get("endConnector"))
            for c in connections] == [("clock", "t", "ramp", "u"), ("ramp", "y", "gain", "u")]
    back = System.from_ssd(path)
    assert back == system
    assert isinstance(back.parameters["clock"]["mode"], int)
    assert np.array_equal(simulate_system(back, progress=False), simulate_system(system, progress=False))


def test_toml_and_dict_descriptions(fmus, tmp_path):
    for name, path in fmus.items():
        (tmp_path / f"{name}.fmu").write_bytes(path.read_bytes())
    (tmp_path / "loop.toml").write_text(
        'name = "loop"\nstep = 0.01\nstop_time = 0.1\n'
        '[components]\na = "integrator.fmu"\nb = "gain.fmu"\n'
        '[connections]\n"a.y" = "b.u"\n"b.y" = ["a.u"]\n'
        '[parameters.a]\nx0 = 1.0\n[parameters.b]\ng = -1.0\n')
    system = load_system(tmp_path / "loop.toml")
    assert system.components == {"a": tmp_path / "integrator.fmu", "b": tmp_path / "gain.fmu"}
    assert system.connections == [("a.y", "b.u"), ("b.y", "a.u")]
    assert (system.step, system.stop_time, system.parameters["b"]) == (0.01, 0.1, {"g": -1.0})
    same = System.from_dict({"components": {"a": "integrator.fmu", "b": "gain.fmu"},
                             "connections": [["a.y", "b.u"], ["b.y", "a.u"]],
                             "parameters": {"a": {"x0": 1.0}, "b": {"g": -1.0}},
                             "step": 0.01, "stop_time": 0.1, "name": "loop"}, base_dir=tmp_path)
    assert same == system
    result = simulate_system(tmp_path / "loop.toml", progress=False)
    # x' = -x with the gain's feedthrough seen one step late (Jacobi): x_{n+1} = x_n - h x_{n-1}
    x = [1.0, 1.0 - 0.01]
    while len(x) < len(result):
        x.append(x[-1] - 0.01 * x[-2])
    assert np.allclose(result["a.y"], x, rtol=0, atol=1e-12)


def test_result_works_with_fmpy_write_csv(fmus, tmp_path):
    result = simulate_system(faulty_system(fmus, mode=0), 0.2, progress=False)
    assert result.dtype.names[0] == "time"
    # the dtypes of fmpy.simulate_fmu results: Real float64, Integer int32, Boolean bool
    assert [result.dtype[n] for n in result.dtype.names] == \
        [np.float64, np.float64, np.int32, np.bool_, np.int32, np.float64]
    write_csv(tmp_path / "result.csv", result)
    with open(tmp_path / "result.csv", newline="") as f:
        header, *rows = list(csv.reader(f))
    assert header == list(result.dtype.names)
    assert len(rows) == len(result) == 3
    for row, rec in zip(rows, result):
        assert [float(row[0]), float(row[1]), int(row[2]), row[3], float(row[5])] == \
            [rec["time"], rec["clock.t"], rec["clock.n"], str(rec["clock.half"]), rec["ramp.y"]]
    # fmpy's read_csv cannot parse Boolean literals: round-trip a column selection instead
    write_csv(tmp_path / "reals.csv", result, columns=["clock.t", "ramp.y"])
    back = read_csv(tmp_path / "reals.csv")
    assert back.dtype.names == ("time", "clock.t", "ramp.y")
    for name in back.dtype.names:
        assert np.array_equal(back[name], result[name])


class _FakeTty(io.StringIO):
    def isatty(self):
        return True


def test_progress_bar_only_on_a_tty(fmus):
    clock = itertools.count(0.0, 1.0)  # one "second" per call: always due
    tty, pipe = _FakeTty(), io.StringIO()
    for stream in (tty, pipe):
        bar = ProgressBar(stream=stream, delay=0.0, interval=0.0, clock=lambda: next(clock))
        simulate_system(chain(fmus), 1.0, progress=bar)
    assert pipe.getvalue() == ""
    text = tty.getvalue()
    assert text.startswith("\r[") and text.endswith("100%  t = 1 / 1 s  ETA 0 s \n")
    late = _FakeTty()
    simulate_system(chain(fmus), 1.0, progress=ProgressBar(stream=late, delay=1e9))
    assert late.getvalue() == ""


def test_ssd_runs_in_libcosim_like_our_jacobi(fmus, tmp_path):
    """libcosim (another master) loads our .ssd, parameters and step included, and its
    fixed-step algorithm gives our Jacobi results."""
    pytest.importorskip("libcosimpy")
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimObserver import CosimObserver

    system = oscillator(fmus, w=2.0, h=0.01)
    system.components["g"] = fmus["gain"]
    system.connections.append(("a.y", "g.u"))
    system.parameters["g"] = {"g": 3.0}
    path = system.to_ssd(tmp_path / "SystemStructure.ssd")
    ours = simulate_system(path, 1.0, progress=False)
    execution = CosimExecution.from_ssp_file(str(path))
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    assert execution.simulate_until(int(round(1.0 * 1e9)))
    index = {s.name.decode(): s.index for s in execution.slave_infos()}
    for name in ("a", "b", "g"):
        ref = next(v.reference for v in execution.slave_variables(index[name]) if v.name.decode() == "y")
        assert observer.last_real_values(index[name], [ref])[0] == pytest.approx(ours[f"{name}.y"][-1], abs=1e-12)


def test_our_csv_writer_is_fmpys_byte_for_byte(tmp_path):
    """cosim.write_csv (used by `apvsea simulate` / `apvsea plant`) writes what fmpy.util.write_csv
    writes, for every dtype our observers record and the awkward doubles (NaN, inf, -0, subnormal,
    1e16), whole and for a column selection, across the writer's chunk boundary."""
    from cosim import write_csv as ours
    rng = np.random.default_rng(7)
    n = 70000
    r = np.zeros(n, np.dtype([("time", np.float64), ("a.x", np.float64), ("a.i", np.int32),
                              ("a.b", np.bool_), ("a.y", np.float64)]))
    r["time"] = np.arange(n) * 1e-3
    r["a.x"] = rng.standard_normal(n) * 10.0 ** rng.integers(-320, 308, n)
    r["a.x"][:9] = [np.nan, np.inf, -np.inf, -0.0, 0.0, 5e-324, 1e16, 1e-5, 0.1]
    r["a.i"] = rng.integers(-2**31, 2**31 - 1, n)
    r["a.b"] = rng.integers(0, 2, n).astype(bool)
    r["a.y"] = rng.standard_normal(n)
    for cols in (None, ["a.b", "a.x"]):
        write_csv(tmp_path / "fmpy.csv", r, columns=cols)
        ours(tmp_path / "ours.csv", r, columns=cols)
        assert (tmp_path / "ours.csv").read_bytes() == (tmp_path / "fmpy.csv").read_bytes()
