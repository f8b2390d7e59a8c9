"""The master on systems with known answers: algorithms, multi-rate, time, failures."""

from __future__ import annotations

import json
import math
import os
import signal
import tempfile
import threading
from pathlib import Path

import numpy as np
import pytest
from fmpy.util import read_csv

from cosim import master
from cosim.master import simulate
from cosim.system import load_system

from .conftest import write_system


def source(t: np.ndarray) -> np.ndarray:
    """The chain's source: offset 1, amplitude 2, 0.5 Hz."""
    return 1.0 + 2.0 * np.sin(2.0 * np.pi * 0.5 * t)


def test_gauss_seidel_chain_matches_the_discrete_answer(chain, fmu_dir):
    r = simulate(load_system(chain("gauss-seidel"), fmu_dir=fmu_dir))
    assert r.ok and r.status == "ok" and r.failed_component is None
    h, t = 0.01, np.arange(101) * 0.01
    assert np.array_equal(r.time, t)
    # each component reads the newest outputs: the gain sees the source at the end of the
    # same macro step, the integrator the gain's new output
    np.testing.assert_allclose(r["source.y"], source(t), atol=1e-12)
    np.testing.assert_allclose(r["gain.y"], 3.0 * source(t), atol=1e-12)
    x = np.concatenate([[0.0], np.cumsum(h * 3.0 * source(t[1:]))])
    np.testing.assert_allclose(r["integ.x"], x, atol=1e-12)
    # a recorded input shows what drives it
    np.testing.assert_array_equal(r["gain.u"], r["source.y"])


def test_jacobi_chain_matches_the_discrete_answer(chain, fmu_dir):
    r = simulate(load_system(chain("jacobi"), fmu_dir=fmu_dir))
    assert r.ok
    h, t = 0.01, np.arange(101) * 0.01
    # every input from the previous macro step: one step of delay per link
    gain = 3.0 * source(np.concatenate([[0.0], t[:-1]]))
    np.testing.assert_allclose(r["gain.y"], gain, atol=1e-12)
    x = np.concatenate([[0.0], np.cumsum(h * gain[:-1])])
    np.testing.assert_allclose(r["integ.x"], x, atol=1e-12)


def test_jacobi_lags_gauss_seidel_by_exactly_one_step_per_link(chain, fmu_dir):
    gs = simulate(load_system(chain("gauss-seidel"), fmu_dir=fmu_dir))
    jac = simulate(load_system(chain("jacobi"), fmu_dir=fmu_dir))
    np.testing.assert_array_equal(gs["source.y"], jac["source.y"])
    np.testing.assert_allclose(jac["gain.y"][1:], gs["gain.y"][:-1], atol=1e-12)
    assert jac["gain.y"][0] == gs["gain.y"][0] == pytest.approx(3.0)  # initialised in order


def test_algorithm_override(chain, fmu_dir):
    system = load_system(chain("gauss-seidel"), fmu_dir=fmu_dir, algorithm="jacobi")
    assert system.algorithm == "jacobi"


MULTIRATE = """
[components.integ]
fmu = "TestIntegrator.fmu"
step_multiple = 4

[components.fast]
fmu = "TestIntegrator.fmu"

[signals.rate]
kind = "constant"
value = 2.0
targets = ["integ.u", "fast.u"]

[experiment]
stop_time = 0.1
step = 0.01

[algorithm]
method = "{method}"
"""


@pytest.mark.parametrize("in_process", [False, True])
@pytest.mark.parametrize("method", ["gauss-seidel", "jacobi"])
def test_step_multiple_steps_every_m_macro_steps_over_m_h(tmp_path, fmu_dir, method,
                                                         in_process):
    path = write_system(tmp_path, MULTIRATE.format(method=method))
    r = simulate(load_system(path, fmu_dir=fmu_dir), in_process=in_process)
    assert r.ok
    k = np.arange(11)
    # the slow integrator steps at k = 0, 4, 8 over 4 h (the last cut to 2 h at the stop
    # time) and holds its output in between
    np.testing.assert_allclose(r["integ.x"], 2.0 * 0.01 * np.minimum(4 * np.ceil(k / 4), 10),
                               atol=1e-12)
    np.testing.assert_allclose(r["fast.x"], 2.0 * 0.01 * k, atol=1e-12)


def test_time_is_start_plus_k_h_without_drift(tmp_path, fmu_dir):
    start, h, n = 0.3, 0.1, 100_000
    path = write_system(tmp_path, f"""
        [components.source]
        fmu = "TestSource.fmu"
        parameters = {{ frequency = 0.01 }}

        [experiment]
        start_time = {start}
        stop_time = {start + n * h!r}
        step = {h}
        """)
    system = load_system(path, fmu_dir=fmu_dir)
    assert system.n_steps == n
    r = simulate(system, progress=False)
    assert r.ok and len(r.time) == n + 1
    assert r.time[-1] == start + n * h  # exactly: computed as start + k*h
    assert np.array_equal(r.time, start + np.arange(n + 1) * h)
    accumulated = start
    for _ in range(n):
        accumulated += h
    assert accumulated != r.time[-1]  # what adding h up would have given
    # the FMU was told t_k = start + k h at every step (it evaluates at t_k + h)
    assert r["source.y"][-1] == math.sin(2 * math.pi * 0.01 * ((start + (n - 1) * h) + h))


def test_output_interval_records_every_nth_step(chain, fmu_dir):
    path = chain(extra="")
    system = load_system(path, fmu_dir=fmu_dir, output_interval=0.05)
    r = simulate(system)
    np.testing.assert_allclose(r.time, np.arange(21) * 0.05, atol=1e-15)
    full = simulate(load_system(path, fmu_dir=fmu_dir))
    np.testing.assert_array_equal(r["integ.x"], full["integ.x"][::5])


FAILING = """
[components.gain]
fmu = "TestGain.fmu"

[components.integ]
fmu = "TestIntegrator.fmu"

[connections]
"gain.y" = "integ.u"

# 1e9 is beyond the gain input's maximum 1e6: the FMU refuses the step (fmi2Discard)
[signals.command]
kind = "table"
time = [0.0, 0.05]
value = [1.0, 1e9]
interpolation = "hold"
targets = "gain.u"

[experiment]
stop_time = 1.0
step = 0.01

[algorithm]
method = "{method}"
order = ["gain", "integ"]

[record]
variables = ["command", "gain.y", "integ.x"]
"""


@pytest.mark.parametrize("method", ["gauss-seidel", "jacobi"])
def test_discard_stops_the_run_keeps_partial_results_and_frees_all(tmp_path, fmu_dir,
                                                                   monkeypatch, method):
    opened = []

    def spy(*args, **kwargs):
        slave = open_slave(*args, **kwargs)
        opened.append(slave)
        return slave

    open_slave = master.open_slave
    monkeypatch.setattr(master, "open_slave", spy)
    path = write_system(tmp_path, FAILING.format(method=method))
    r = simulate(load_system(path, fmu_dir=fmu_dir))
    assert r.status == "discard at t=0.05"
    assert not r.ok and r.failed_component == "gain"
    assert "input u = 1000000000.0" in r.message and "[-1e+06, 1e+06]" in r.message
    assert r.time[-1] == pytest.approx(0.05) and len(r.time) == 6
    np.testing.assert_allclose(r["gain.y"][:5], 2.0)
    assert r["command"][-1] == 1e9
    assert len(opened) == 2 and all(s._freed for s in opened)
    assert not any(Path(s.unzip_dir).exists() for s in opened)
    assert r.status_line().startswith("system: discard at t=0.05 in gain: TestGain at t = 0.05")

    written = r.write_outputs(tmp_path / "out")
    data = read_csv(str(written["csv"]))
    assert len(data) == 6 and data["time"][-1] == pytest.approx(0.05)
    metrics = json.loads(written["metrics"].read_text())
    assert metrics["status"] == "discard at t=0.05"
    assert metrics["failed_component"] == "gain" and "input u" in metrics["message"]


def test_failure_at_initialisation_is_reported(tmp_path, fmu_dir):
    path = write_system(tmp_path, """
        [components.source]
        fmu = "TestSource.fmu"
        parameters = { frequency = -1.0 }   # below the parameter's minimum 0

        [experiment]
        stop_time = 0.1
        step = 0.01
        """)
    r = simulate(load_system(path, fmu_dir=fmu_dir))
    assert r.status == "error at t=0" and r.failed_component == "source"
    assert "frequency" in r.message
    assert len(r.time) == 0


def test_two_instances_of_one_fmu(tmp_path, fmu_dir):
    path = write_system(tmp_path, """
        [components.a]
        fmu = "TestGain.fmu"
        parameters = { k = 2.0, u = 1.5 }   # u: start value of an undriven input

        [components.b]
        fmu = "TestGain.fmu"
        parameters = { k = 5.0 }

        [connections]
        "a.y" = "b.u"

        [experiment]
        stop_time = 0.05
        step = 0.01

        [record]
        variables = ["a.u", "a.y", "b.y"]
        """)
    r = simulate(load_system(path, fmu_dir=fmu_dir))
    assert r.ok
    np.testing.assert_allclose(r["a.u"], 1.5)
    np.testing.assert_allclose(r["b.y"], 15.0)


@pytest.mark.parametrize("in_process", [False, True])
def test_integer_and_boolean_inputs_and_outputs(tmp_path, logic_fmu, in_process):
    path = write_system(tmp_path, f"""
        [components.first]
        fmu = "{logic_fmu}"

        [components.second]
        fmu = "{logic_fmu}"

        [signals.count]
        kind = "table"
        time = [0.0, 0.02]
        value = [3, 7]
        interpolation = "hold"
        targets = "first.count"

        [signals.flag]
        kind = "step"
        initial = 0
        final = 1
        time = 0.03
        targets = "first.flag"

        [signals.x]
        kind = "constant"
        value = 2.5
        targets = ["first.x", "second.x"]

        [connections]
        "first.doubled" = "second.count"
        "first.negated" = "second.flag"

        [experiment]
        stop_time = 0.05
        step = 0.01

        [record]
        variables = ["first.doubled", "first.negated", "first.y", "second.doubled",
                     "second.negated", "second.y"]
        """)
    r = simulate(load_system(path), in_process=in_process)
    assert r.ok, r.message
    # at t_k the FMU has stepped with the inputs of t_(k-1)
    np.testing.assert_array_equal(r["first.doubled"][1:], [6, 6, 14, 14, 14])
    np.testing.assert_array_equal(r["first.negated"][1:], [1, 1, 1, 0, 0])
    np.testing.assert_array_equal(r["first.y"][1:], [-2.5, -2.5, -2.5, 2.5, 2.5])
    np.testing.assert_array_equal(r["second.doubled"][1:], [12, 12, 28, 28, 28])
    np.testing.assert_array_equal(r["second.negated"][1:], [0, 0, 0, 1, 1])


def test_quiet_when_stderr_is_not_a_terminal(chain, fmu_dir, capsys):
    simulate(load_system(chain(), fmu_dir=fmu_dir))
    assert capsys.readouterr().err == ""


def test_simulate_accepts_a_path(chain, fmu_dir):
    r = simulate(chain(), fmu_dir=fmu_dir, stop_time=0.1)
    assert r.ok and r.time[-1] == pytest.approx(0.1)


def test_a_real_controller_fmu_in_the_loop(tmp_path, fmu_dir):
    """PitchADRC driven by signals (units checked), its rudder answering a pitch error."""
    if not (fmu_dir / "PitchADRC.fmu").is_file():
        pytest.skip("PitchADRC is not built")
    path = write_system(tmp_path, """
        [components.pitch]
        fmu = "PitchADRC.fmu"
        role = "pitch"

        [signals.command]
        kind = "step"
        final = 0.02
        time = 0.01
        unit = "rad"
        targets = "pitch.theta_ref"

        [experiment]
        stop_time = 0.1
        step = 0.001

        [record]
        variables = ["command", "pitch.delta_h", "pitch.eso.z1"]

        [metrics]
        pitch = "pitch.eso.z1"
        pitch_ref = "command"
        rudder = "pitch.delta_h"
        """)
    r = simulate(load_system(path, fmu_dir=fmu_dir))
    assert r.ok, r.message
    assert r.units["pitch.delta_h"] == "rad" and r.units["command"] == "rad"
    assert r["pitch.delta_h"][0] == 0.0 and r["pitch.delta_h"][-1] > 0.0  # nose-up rudder
    assert [p.name for p in r.plot(tmp_path / "plots")] == ["attitude.png"]


# ------------------------------------------------------------ signals and recording
def test_a_signal_stops_the_run_at_a_step_boundary_with_its_samples(chain, fmu_dir, tmp_path,
                                                                    monkeypatch):
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path / "tmp"))
    (tmp_path / "tmp").mkdir()
    system = load_system(chain(stop=1e6, step=0.001), fmu_dir=fmu_dir)
    threading.Timer(1.5, os.kill, (os.getpid(), signal.SIGTERM)).start()
    with master.stop_on_signals(redeliver=False):  # else SIGTERM ends pytest after the run
        r = simulate(system, progress=False)
    assert r.status == "interrupted" and r.stop_signal == signal.SIGTERM
    assert "interrupted by SIGTERM at t=" in r.message
    assert len(r.time) > 10 and r.steps == len(r.time) - 1  # a sample at every step
    assert np.array_equal(r.time, np.arange(len(r.time)) * 0.001)
    assert not np.isnan(r["integ.x"]).any()
    assert list((tmp_path / "tmp").iterdir()) == []  # no FMU folder, no spool file
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL  # the handler is given back


def test_samples_go_to_disk_in_blocks_and_large_records_stay_mapped(tmp_path, monkeypatch):
    from cosim import results

    spool = results.SampleSpool(2, 4, 1.0, 0.5, tmp_path)
    for block in range(3):
        for row in range(4):
            spool.values[row] = (block * 4 + row, -(block * 4 + row))
        spool.flush(4)
    assert spool.path.stat().st_size == 12 * 3 * 8  # time + 2 columns, 12 rows
    monkeypatch.setattr(results, "IN_MEMORY_BYTES", 64)
    time, values = spool.finish(["a", "b"])
    assert isinstance(values["a"], np.memmap)
    assert np.array_equal(time, 1.0 + np.arange(12) * 0.5)
    assert np.array_equal(values["a"], np.arange(12)) and np.array_equal(values["b"],
                                                                         -np.arange(12))
    assert list(tmp_path.iterdir()) == []  # unlinked; the mapping keeps the data


def test_a_long_run_allocates_nothing_up_front(chain, fmu_dir):
    # 1e10 macro steps: the recording array used to be allocated for all of them
    system = load_system(chain(stop=1e7, step=0.001), fmu_dir=fmu_dir)
    system.roles.clear()
    threading.Timer(1.0, os.kill, (os.getpid(), signal.SIGINT)).start()
    r = simulate(system, progress=False)
    assert r.status == "interrupted" and r.stop_signal == signal.SIGINT and len(r.time) > 1


def test_a_sigterm_still_ends_a_library_process_once_the_fmus_are_freed(chain, fmu_dir,
                                                                        tmp_path):
    import subprocess
    import sys

    script = (f"import os, signal, threading\n"
              f"from cosim.master import simulate\n"
              f"from cosim.system import load_system\n"
              f"s = load_system({str(chain(stop=1e6, step=0.001))!r}, fmu_dir={str(fmu_dir)!r})\n"
              f"threading.Timer(1.0, os.kill, (os.getpid(), signal.SIGTERM)).start()\n"
              f"simulate(s, progress=False)\n"
              f"print('not reached')\n")
    env = {**os.environ, "TMPDIR": str(tmp_path)}
    p = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                       env=env, timeout=120, cwd=Path(__file__).resolve().parents[2])
    assert p.returncode == -signal.SIGTERM and "not reached" not in p.stdout
    assert [x.name for x in tmp_path.iterdir()] == ["system.toml"]  # no FMU folder, no spool


# ------------------------------------------------------------------ in-process components
def _same_records(a, b, names) -> None:
    assert np.array_equal(a.time, b.time)
    for name in names:
        assert np.array_equal(a[name], b[name], equal_nan=True), name


@pytest.mark.parametrize("method", ["gauss-seidel", "jacobi"])
def test_in_process_is_the_fmi_run_bit_for_bit(chain, fmu_dir, method):
    system = load_system(chain(method), fmu_dir=fmu_dir)
    fmi = simulate(system)
    for local in (True, ["gain"], ["source", "integ"]):
        own = simulate(system, in_process=local)
        assert own.ok and own.status == "ok", own.message
        _same_records(fmi, own, system.record)


@pytest.mark.parametrize("method", ["gauss-seidel", "jacobi"])
def test_in_process_failures_are_those_over_fmi(tmp_path, fmu_dir, method):
    # the slave's own guard (an input out of its range) stops the run, as over FMI
    system = load_system(write_system(tmp_path, FAILING.format(method=method)),
                         fmu_dir=fmu_dir)
    fmi, own = simulate(system), simulate(system, in_process=True)
    assert own.status == fmi.status == "discard at t=0.05"
    assert own.failed_component == fmi.failed_component == "gain"
    assert own.message == fmi.message
    _same_records(fmi, own, system.record)


def test_in_process_initialisation_failure_is_reported(tmp_path, fmu_dir):
    path = write_system(tmp_path, """
        [components.source]
        fmu = "TestSource.fmu"
        parameters = { frequency = -1.0 }

        [experiment]
        stop_time = 0.1
        step = 0.01
        """)
    r = simulate(load_system(path, fmu_dir=fmu_dir), in_process=True)
    assert r.status == "error at t=0" and r.failed_component == "source"
    assert "frequency" in r.message


def test_in_process_refuses_what_it_cannot_run(tmp_path, chain, fmu_dir):
    system = load_system(chain(), fmu_dir=fmu_dir)
    with pytest.raises(ValueError, match="in_process names nonsense, not components"):
        simulate(system, in_process=["nonsense"])
    with pytest.raises(TypeError, match="in_process and instances"):
        simulate(system, in_process=True, instances=object())
    # an FMU whose code is not Python (here: a description and no code at all)
    from .fakes import write_description_fmu

    fmu = write_description_fmu(tmp_path / "Plain.fmu", "Plain",
                                [("y", "output", "Real", "", None)])
    plain = load_system(write_system(tmp_path, f"""
        [components.plain]
        fmu = "{fmu}"
        [experiment]
        stop_time = 0.1
        step = 0.01
        """, name="plain.toml"))
    r = simulate(plain, in_process=True)
    assert r.status == "error at t=0" and r.failed_component == "plain"
    assert "not a Python FMU" in r.message and "only run over FMI" in r.message


def test_timings_count_every_call(chain, fmu_dir):
    system = load_system(chain(stop=0.2), fmu_dir=fmu_dir)
    for local in (False, True):
        timings: dict = {}
        r = simulate(system, in_process=local, timings=timings)
        assert r.ok
        assert set(timings) == {"source", "gain", "integ"}
        for name, t in timings.items():
            assert t["steps"] == system.n_steps == 20, name
            assert t["step"] > 0.0 and t["get"] > 0.0 and t["record"] == 0.0
        assert timings["source"]["set"] == 0.0 < timings["gain"]["set"]
        _same_records(r, simulate(system), system.record)


def test_a_slave_exception_is_fmi2fatal_with_its_message():
    from pythonfmu import Fmi2Causality, Fmi2Slave, Real

    from cosim.inprocess import PythonFMU

    class Broken(Fmi2Slave):
        def __init__(self, **kwargs):
            super().__init__(**kwargs)
            self.y = 0.0
            self.register_variable(Real("y", causality=Fmi2Causality.output))

        def do_step(self, current_time, step_size):
            self.log("about to fail")
            raise RuntimeError("boom")

    messages: list = []
    fmu = PythonFMU(Broken, "broken", Path("."), messages)
    calls = fmu.loop_calls()
    out = np.zeros(1)
    assert calls["fmi2GetReal"](None, [0], 1, out) == 0 and out[0] == 0.0
    assert calls["fmi2DoStep"](None, 0.0, 0.1, 1) == 4
    assert messages == [("ok", "about to fail"), ("fatal", "fmi2DoStep: RuntimeError: boom")]
    with pytest.raises(master.FMICallException, match="fmi2DoStep failed with status 4"):
        fmu.doStep(0.0, 0.1)


def test_the_command_line_runs_in_process(chain, fmu_dir, tmp_path, capsys):
    from cosim import cli

    out = tmp_path / "inproc"
    status = cli.main(["run", str(chain(stop=0.1)), "--in-process", "--fmu-dir", str(fmu_dir),
                       "--out", str(out), "--quiet"])
    assert status == 0, capsys.readouterr().err
    data = read_csv(str(out / "results.csv"))
    fmi = simulate(load_system(chain(stop=0.1), fmu_dir=fmu_dir))
    np.testing.assert_array_equal(data["integ.x"], fmi["integ.x"])


def test_a_mapped_component_in_process_converts_as_over_fmi(chain, fmu_dir):
    maps = {"gain": {"u": {"var": "u", "gain": 2.0, "offset": 0.5},
                     "y": {"var": "y", "gain": -1.0, "offset": 1.0}}}
    system = load_system(chain(stop=0.2), fmu_dir=fmu_dir, maps=maps)
    fmi, own = simulate(system), simulate(system, in_process=True)
    assert fmi.ok and own.ok
    _same_records(fmi, own, system.record)
    # role y = -(FMU y) + 1, FMU u = (role u - 0.5) / 2: at t = 0 the source gives 1
    assert own["gain.y"][0] == pytest.approx(1.0 - 3.0 * 0.25)
