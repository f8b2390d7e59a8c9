"""The project's FMUs in other importers: libcosim (C++), ecos (a non-Python host) and
fmu-manipulation-toolbox, each compared with FMPy.

Tolerances, and why:
- libcosim against the FMPy loop: rtol = atol = 1e-12. Same FMUs, same algorithm order;
  the only difference is time, which libcosim keeps in integer nanoseconds and converts
  to seconds (k * 10_000_000 / 1e9 against k * 0.01): a few ulp in t, measured 5e-15.
- the closed loop (depth-dqn-adrc) in libcosim against the master in Jacobi mode:
  rtol = 1e-9, atol = 1e-12. Measured over 0.5 s: 1.3e-13 relative at most (rudder), the
  ventilation bit for bit. The whole difference is libcosim's nanosecond time: it passes
  doStep the step t_k+1 - t_k of two rounded times (0.0009999999999999992 for 1 ms at
  some k), and the controllers and the 6-DOF integrate over it; with libcosim's t and dt
  the master gives identical bits. 1e-9 leaves room for that to grow over the run, and
  stays far below any real difference (a flipped ventilation level is >= 1e-3 kg/s).
- ecos against the FMPy loop: atol = 1e-6. ecos writes its CSV with "%f" (6 decimals),
  so the rounding alone is up to 5e-7.
"""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
import textwrap
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description

from cosim.catalog import CATALOG
from cosim.crosstool import (
    PARAMETER_SET,
    SspSystem,
    ecos_unavailable_reason,
    fmutool_check,
    run_fmpy_reference,
    run_in_ecos,
    run_ssp_libcosim,
    seconds_to_ns,
    write_ssp,
)
from cosim.loader import unavailable_reason
from cosim.validate import perturbed, ports_of

LIBCOSIM_TOL = 1e-12
CLOSED_LOOP_RTOL, CLOSED_LOOP_ATOL = 1e-9, 1e-12
ECOS_ATOL = 1e-6
LOADER_BUILT = unavailable_reason() is None  # else the FMUs need libpython preloaded
CHAIN_OUTPUTS = ["source.y", "gain.y", "integrator.x"]
STOP, STEP = 1.0, 0.01


def _libcosim_unavailable_reason() -> str | None:
    if importlib.util.find_spec("libcosimpy") is not None:
        return None
    if sys.version_info < (3, 11):
        return "libcosimpy 0.0.6 has no wheel for Python 3.10 (the test extra skips it there)"
    return "libcosimpy is not installed (pip install -e \".[test]\")"


needs_libcosim = pytest.mark.skipif(
    _libcosim_unavailable_reason() is not None,
    reason=f"libcosim unavailable: {_libcosim_unavailable_reason()}")
needs_ecos = pytest.mark.skipif(ecos_unavailable_reason() is not None,
                                reason=f"ecos unavailable: {ecos_unavailable_reason()}")


@pytest.fixture(scope="module")
def chain(fmu_dir: Path) -> SspSystem:
    """TestSource -> TestGain -> TestIntegrator with every parameter off its default."""
    return SspSystem(
        name="chain",
        components={"source": fmu_dir / "TestSource.fmu", "gain": fmu_dir / "TestGain.fmu",
                    "integrator": fmu_dir / "TestIntegrator.fmu"},
        connections=(("source.y", "gain.u"), ("gain.y", "integrator.u")),
        parameters={"source.offset": 0.5, "source.frequency": 2.0, "gain.k": 3.0,
                    "integrator.x0": 0.25})


@pytest.fixture(scope="module")
def reference(chain: SspSystem) -> dict[str, np.ndarray]:
    return run_fmpy_reference(chain, STOP, STEP, CHAIN_OUTPUTS)


@pytest.fixture(scope="module")
def chain_ssp(chain: SspSystem, tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_ssp(chain, tmp_path_factory.mktemp("ssp") / "chain.ssp")


def test_reference_loop_is_jacobi_with_the_parameters(reference) -> None:
    t = reference["time"]
    source, gain, x = reference["source.y"], reference["gain.y"], reference["integrator.x"]
    np.testing.assert_allclose(source, 0.5 + np.sin(2.0 * np.pi * 2.0 * t), atol=1e-12)
    assert x[0] == 0.25
    # each connection delays by one step (Jacobi): gain(t_k+1) = k source(t_k) and
    # x(t_k+1) = x(t_k) + h gain(t_k). gain(t0) itself comes from the initialisation, i.e.
    # from what the source showed in initialization mode (see docs/compliance.md)
    np.testing.assert_allclose(gain[1:], 3.0 * source[:-1], rtol=1e-12)
    np.testing.assert_allclose(np.diff(x), STEP * gain[:-1], rtol=1e-9, atol=1e-15)
    assert x[-1] > 1.0  # it moved


@needs_libcosim
def test_libcosim_runs_the_ssp_like_fmpy(chain_ssp: Path, reference) -> None:
    got = run_ssp_libcosim(chain_ssp, STOP, STEP, CHAIN_OUTPUTS)
    np.testing.assert_allclose(got["time"], reference["time"], rtol=0, atol=1e-12)
    for name in CHAIN_OUTPUTS:
        np.testing.assert_allclose(got[name], reference[name], rtol=LIBCOSIM_TOL,
                                   atol=LIBCOSIM_TOL, err_msg=name)


@needs_libcosim
def test_libcosim_runs_an_unzipped_ssp_folder(chain: SspSystem, tmp_path: Path,
                                              reference) -> None:
    folder = write_ssp(chain, tmp_path / "chain")
    assert (folder / "SystemStructure.ssd").exists()
    got = run_ssp_libcosim(folder, STOP, STEP, ["integrator.x"])
    np.testing.assert_allclose(got["integrator.x"], reference["integrator.x"],
                               rtol=LIBCOSIM_TOL, atol=LIBCOSIM_TOL)


@needs_libcosim
def test_libcosim_times_are_whole_nanoseconds(chain_ssp: Path) -> None:
    assert seconds_to_ns(0.01) == 10_000_000
    assert seconds_to_ns(1e-4) == 100_000
    with pytest.raises(ValueError, match="nanoseconds"):
        seconds_to_ns(1.5e-10)
    with pytest.raises(ValueError, match="nanoseconds"):
        run_ssp_libcosim(chain_ssp, 1e-9, 1e-10, ["integrator.x"])


def _master_chain(fmu_dir: Path, method: str = "jacobi"):
    """The chain as the master's System (cosim.system), same values as `chain`."""
    load_system = pytest.importorskip("cosim.system").load_system
    return load_system({
        "name": "chain",
        "components": {
            "source": {"fmu": "TestSource.fmu", "parameters": {"offset": 0.5,
                                                              "frequency": 2.0}},
            "gain": {"fmu": "TestGain.fmu", "parameters": {"k": 3.0}},
            "integrator": {"fmu": "TestIntegrator.fmu", "parameters": {"x0": 0.25}}},
        "connections": {"source.y": "gain.u", "gain.y": "integrator.u"},
        "experiment": {"stop_time": STOP, "step": STEP},
        "algorithm": {"method": method, "order": ["source", "gain", "integrator"]},
        "record": {"variables": CHAIN_OUTPUTS}}, fmu_dir=fmu_dir)


@needs_libcosim
def test_master_exported_ssp_runs_in_libcosim(fmu_dir: Path, tmp_path: Path,
                                              reference) -> None:
    export_ssp = pytest.importorskip("cosim.ssp").export_ssp
    path = tmp_path / "master_chain.ssp"
    export_ssp(_master_chain(fmu_dir), path)
    got = run_ssp_libcosim(path, STOP, STEP, CHAIN_OUTPUTS)
    for name in CHAIN_OUTPUTS:
        np.testing.assert_allclose(got[name], reference[name], rtol=LIBCOSIM_TOL,
                                   atol=LIBCOSIM_TOL, err_msg=name)


@needs_libcosim
def test_master_jacobi_matches_libcosim(fmu_dir: Path, tmp_path: Path) -> None:
    simulate = pytest.importorskip("cosim.master").simulate
    export_ssp = pytest.importorskip("cosim.ssp").export_ssp
    system = _master_chain(fmu_dir)
    path = tmp_path / "master_chain.ssp"
    export_ssp(system, path)
    got = run_ssp_libcosim(path, STOP, STEP, CHAIN_OUTPUTS)
    result = simulate(system, progress=False)
    assert result.ok, result.message
    for name in CHAIN_OUTPUTS:
        np.testing.assert_allclose(got[name], result[name], rtol=LIBCOSIM_TOL,
                                   atol=LIBCOSIM_TOL, err_msg=name)


# The closed loop's FMU outputs compared: depth, pitch, rudder, cavity length, ventilation.
# Outputs rather than the inputs they drive: the master records an input as its source's
# value at that time, libcosim as the value the FMU stepped with (one step earlier).
CLOSED_LOOP = ["vehicle.depth", "vehicle.attitude.theta", "pitch.delta_h",
               "cavity.cavity.length", "ventilation.ventilation.mass_flow",
               "ventilation.dqn.action"]
CLOSED_LOOP_STOP = 0.4

_LIBCOSIM_CHILD = textwrap.dedent("""
    import os, sys
    from pathlib import Path
    import numpy as np
    from cosim.crosstool import run_ssp_libcosim
    ssp, stop, step, out = sys.argv[1], float(sys.argv[2]), float(sys.argv[3]), sys.argv[4]
    got = run_ssp_libcosim(Path(ssp), stop, step, sys.argv[5:])
    with open(out + ".part", "wb") as f:
        np.savez(f, **got)
    os.replace(out + ".part", out)
""")


def _libcosim_in_child(ssp: Path, stop: float, step: float, variables: list[str],
                       out: Path) -> dict[str, np.ndarray]:
    """run_ssp_libcosim in a child process that then exits normally (interpreter
    finalisation, every exit handler): it must exit with status 0."""
    proc = subprocess.run([sys.executable, "-c", _LIBCOSIM_CHILD, str(ssp), repr(stop),
                           repr(step), str(out), *variables], capture_output=True,
                          text=True, timeout=300, cwd=Path(__file__).resolve().parents[2],
                          env={**os.environ, "PYTHONPATH": os.pathsep.join(
                              [str(Path(__file__).resolve().parents[2]),
                               os.environ.get("PYTHONPATH", "")])})
    if not out.exists() or proc.returncode != 0:
        pytest.fail(f"libcosim child failed (rc {proc.returncode}): {proc.stderr[-2000:]}")
    with np.load(out) as data:
        return {name: data[name] for name in data.files}


@needs_libcosim
def test_closed_loop_ssp_in_libcosim_matches_the_master(fmu_dir: Path,
                                                        tmp_path: Path) -> None:
    """depth-dqn-adrc (Vehicle, Cavity, DepthLoop, PitchADRC, VentilationDQN) exported as
    SSP and run in libcosim, against the master in Jacobi mode (libcosim's algorithm).
    SSP 1.0 has no step multiple, so every component steps every 1 ms here (the
    ventilation still decides at its own interval)."""
    load_system = pytest.importorskip("cosim.system").load_system
    simulate = pytest.importorskip("cosim.master").simulate
    export_ssp = pytest.importorskip("cosim.ssp").export_ssp
    system = load_system("depth-dqn-adrc", stop_time=CLOSED_LOOP_STOP, algorithm="jacobi",
                         step=1e-3, output_interval=1e-3, fmu_dir=fmu_dir)
    for comp in system.components.values():
        comp.step_multiple = 1
    system.record = list(dict.fromkeys([*system.record, *CLOSED_LOOP]))
    path = tmp_path / "closed_loop.ssp"
    export_ssp(system, path)
    got = _libcosim_in_child(path, CLOSED_LOOP_STOP, system.step, CLOSED_LOOP,
                             tmp_path / "libcosim.npz")
    result = simulate(system, progress=False)
    assert result.ok, result.message
    np.testing.assert_allclose(got["time"], result.time, rtol=0, atol=1e-12)
    for name in CLOSED_LOOP:
        np.testing.assert_allclose(got[name], result[name], rtol=CLOSED_LOOP_RTOL,
                                   atol=CLOSED_LOOP_ATOL, err_msg=name)
    # the comparison is not void: the loop moved and the DQN ventilates
    assert result["ventilation.ventilation.mass_flow"].max() > 0.0
    assert result["vehicle.depth"][-1] > 0.1
    assert np.abs(result["pitch.delta_h"]).max() > 1e-3
    assert np.ptp(result["cavity.cavity.length"]) > 0.01


@needs_ecos
def test_ecos_runs_the_ssp_in_a_non_python_host(chain_ssp: Path, reference,
                                                tmp_path: Path) -> None:
    run = run_in_ecos(chain_ssp, STOP, STEP, parameter_set=PARAMETER_SET, workdir=tmp_path)
    with open(run.command[0], "rb") as f:
        assert f.read(4) == b"\x7fELF"  # a native program, not a Python interpreter
    if LOADER_BUILT:
        assert "LD_PRELOAD" not in run.env  # the FMUs' own binary loads libpython
    assert run.csv_path is not None and run.csv_path.exists()
    np.testing.assert_allclose(run.results["time"], reference["time"], atol=1e-9)
    for name in CHAIN_OUTPUTS:
        np.testing.assert_allclose(run.results[name], reference[name], rtol=0,
                                   atol=ECOS_ATOL, err_msg=name)


def _real_outputs(fmu: Path) -> list[str]:
    md = read_model_description(str(fmu))
    return [v.name for v in md.modelVariables if v.causality == "output" and v.type == "Real"]


def _moved_inputs(fmu: Path, sign: float) -> dict[str, float]:
    """Real inputs held off their start values, on the side given by `sign`."""
    ports = [p for p in ports_of(read_model_description(str(fmu)))
             if p.causality == "input" and p.type == "Real"]
    return {f"instance.{p.name}": v for i, p in enumerate(ports)
            if (v := perturbed(p, sign / (1.0 + 0.7 * i))) is not None}


@needs_ecos
@pytest.mark.parametrize("name", [s.name for s in CATALOG])
def test_each_fmu_in_ecos_matches_fmpy(fmu_dir: Path, tmp_path: Path, name: str) -> None:
    """Every FMU alone in ecos and in FMPy, its inputs held off their start values through
    an SSP parameter binding (ecos sets them before initialisation, the FMPy loop in it),
    on whichever side makes an output non-zero (one side saturates VentilationPI).
    Array outputs (station[k].radius ...) are compared too."""
    fmu = fmu_dir / f"{name}.fmu"
    outputs = [f"instance.{v}" for v in _real_outputs(fmu)]
    assert outputs, f"{name}: no Real output that ecos results keep by name"
    stop, step = 0.02, 1e-3  # 20 steps: ecos needs 10 or more
    for sign in (1.0, -1.0):
        system = SspSystem(name, {"instance": fmu}, parameters=_moved_inputs(fmu, sign))
        expected = run_fmpy_reference(system, stop, step, outputs)
        if any(np.abs(expected[out]).max() > 1e-6 for out in outputs):
            break
    else:
        pytest.fail(f"{name}: all outputs stay 0 on both sides: the comparison would be void")
    run = run_in_ecos(write_ssp(system, tmp_path / f"{name}.ssp"), stop, step,
                      parameter_set=PARAMETER_SET)
    for out in outputs:
        np.testing.assert_allclose(run.results[out], expected[out], rtol=0, atol=ECOS_ATOL,
                                   err_msg=f"{name}: {out}")


@needs_ecos
def test_ecos_needs_ten_steps(fmu_dir: Path) -> None:
    with pytest.raises(ValueError, match="at least 10 steps"):
        run_in_ecos(fmu_dir / "TestSource.fmu", 0.05, 0.01)


@pytest.mark.parametrize("name", [s.name for s in CATALOG])
def test_fmutool_check_passes(fmu_dir: Path, name: str) -> None:
    assert fmutool_check(fmu_dir / f"{name}.fmu") == []


def test_fmutool_check_reports_a_broken_description(tmp_path: Path) -> None:
    bad = tmp_path / "Broken.fmu"
    with zipfile.ZipFile(bad, "w") as archive:
        archive.writestr("modelDescription.xml", '<?xml version="1.0"?><fmiModelDescription '
                         'fmiVersion="2.0" modelName="x" guid="{x}"><ModelVariables>'
                         '<ScalarVariable name="y" valueReference="0" causality="output">'
                         '<Real/></ScalarVariable></ModelVariables></fmiModelDescription>')
    assert fmutool_check(bad) != []


def test_ecos_without_tbb_is_a_reason_not_a_crash(monkeypatch: pytest.MonkeyPatch) -> None:
    import builtins

    import cosim.crosstool as crosstool

    def no_library(name: str, *args: object, **kwargs: object) -> object:
        raise OSError(f"{name}: cannot open shared object file")

    monkeypatch.setattr(crosstool.ctypes, "CDLL", no_library)
    assert crosstool.ecos_unavailable_reason() == (
        "ecos needs Intel TBB: apt-get install -y libtbb12")

    real_import = builtins.__import__

    def ecospy_fails(name: str, *args: object, **kwargs: object) -> object:
        if name == "ecospy":
            raise OSError("libfoo.so: cannot open shared object file")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(crosstool.ctypes, "CDLL", lambda *a, **k: None)
    monkeypatch.setattr(builtins, "__import__", ecospy_fails)
    reason = crosstool.ecos_unavailable_reason()
    assert reason is not None and "does not load: libfoo.so" in reason


# The main loop (depth-dqn-adrc) exported with export_ssp and run unchanged in other tools:
# depth at 1 s against the master's own run (its Gauss-Seidel order and step multiples).
# SSP 1.0 holds neither, so libcosim and ecos run it Jacobi with every FMU at every 1 ms
# step: measured -0.81 % in both. 1 % is the bound a user of the exported file can expect.
MAIN_LOOP_STOP = 1.0
MAIN_LOOP_RTOL = 0.01


@pytest.fixture(scope="module")
def main_loop(fmu_dir: Path, tmp_path_factory: pytest.TempPathFactory):
    """(exported SSP, the master's depth at 1 s, the export's warnings)."""
    load_system = pytest.importorskip("cosim.system").load_system
    simulate = pytest.importorskip("cosim.master").simulate
    from cosim.ssp import export_ssp

    # at 1 ms, the ventilation deciding every 10 ms and the rest at every step, whatever
    # the scenario file's own step
    system = load_system("depth-dqn-adrc", stop_time=MAIN_LOOP_STOP, step=1e-3,
                         output_interval=1e-3, fmu_dir=fmu_dir)
    for name, comp in system.components.items():
        comp.step_multiple = 10 if name == "ventilation" else 1
    path = tmp_path_factory.mktemp("main_loop") / "depth-dqn-adrc.ssp"
    warnings = export_ssp(system, path)
    result = simulate(system, progress=False)
    assert result.ok, result.message
    assert result.time[-1] == pytest.approx(MAIN_LOOP_STOP)
    depth = float(result["vehicle.depth"][-1])
    assert depth > 0.5  # the 5 m step is under way: a run without parameters stays near 0
    return path, depth, warnings


def test_main_loop_export_says_what_it_loses(main_loop) -> None:
    _, _, warnings = main_loop
    text = " ".join(warnings)
    assert "signal depth_command" in text and "start value 5" in text
    assert "step multiples (ventilation: 10)" in text
    assert "gauss-seidel" in text and "Jacobi" in text


@needs_libcosim
def test_main_loop_ssp_in_libcosim_within_1_percent(main_loop, tmp_path: Path) -> None:
    path, depth, _ = main_loop
    got = _libcosim_in_child(path, MAIN_LOOP_STOP, 1e-3, ["vehicle.depth"],
                             tmp_path / "main.npz")
    assert got["time"][-1] == pytest.approx(MAIN_LOOP_STOP)
    assert got["vehicle.depth"][-1] == pytest.approx(depth, rel=MAIN_LOOP_RTOL)


@needs_ecos
def test_main_loop_ssp_in_ecos_within_1_percent(main_loop) -> None:
    """ecos applies the parameter sets named by --parameterSet: every component's set
    has the one name PARAMETER_SET, so all of them (the signals' start values too)."""
    from cosim.ssp import PARAMETER_SET as EXPORTED_SET

    path, depth, _ = main_loop
    run = run_in_ecos(path, MAIN_LOOP_STOP, 1e-3, parameter_set=EXPORTED_SET)
    assert "LD_PRELOAD" not in run.env or not LOADER_BUILT
    assert run.results["vehicle.depth"][-1] == pytest.approx(depth, rel=MAIN_LOOP_RTOL)


def test_main_loop_in_fmpy_simulate_ssp_is_refused_for_known_reasons(
        main_loop, capfd: pytest.CaptureFixture[str]) -> None:
    """FMPy 0.3.32's simulate_ssp cannot run this system, for two reasons of its own
    (docs/compliance.md): it applies parameters only through its parameter_set argument
    and cannot set String ones (vehicle.thrust_mode), and it gives every connected input
    0.0 at the first step instead of its source's initial output, which the FMUs refuse
    as out of range (a vehicle speed of 0 m/s). Should a later FMPy run it, this fails,
    and the export is to be checked against it like libcosim and ecos."""
    from fmpy.ssp.simulation import simulate_ssp
    from fmpy.ssp.ssd import read_ssv

    from cosim.ssp import SYSTEM_PARAMETERS

    path, _, _ = main_loop
    everything = read_ssv(str(path), resource=SYSTEM_PARAMETERS)
    names = {p.name for p in everything.parameters}
    assert {"depth.depth_ref", "vehicle.thrust_mode"} <= names  # qualified, for FMPy
    with pytest.raises(Exception, match="Unsupported type: String"):
        simulate_ssp(str(path), stop_time=0.01, step_size=1e-3, parameter_set=everything)
    numeric = type(everything)(name=everything.name)
    numeric.parameters = [p for p in everything.parameters if p.type != "String"]
    with pytest.raises(Exception, match="status 2"):  # fmi2Discard at the first step
        simulate_ssp(str(path), stop_time=0.01, step_size=1e-3, parameter_set=numeric)
    logged = capfd.readouterr()
    assert "at t = 0 s: input" in logged.out + logged.err
    assert "= 0.0 m/s is outside its valid range" in logged.out + logged.err


# Exit: pythonfmu 0.7.0's library destructor used to decrement a count in freed memory at
# every process exit ("corrupted double-linked list", depending on the heap's history; see
# docs/compliance.md). The loader releases the state first. A few repetitions here; 20 of
# every FMU in benchmarks/bench_exit.py.
def _bench_exit():
    path = Path(__file__).resolve().parents[2] / "benchmarks" / "bench_exit.py"
    spec = importlib.util.spec_from_file_location("bench_exit", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_a_python_host_that_loaded_every_fmu_exits_with_status_0(fmu_dir: Path) -> None:
    fmus = [fmu_dir / f"{s.name}.fmu" for s in CATALOG if not s.testing]
    clean, failures = _bench_exit().python_runs(fmus, 1)
    assert (clean, failures) == (1, [])


@needs_ecos
@pytest.mark.parametrize("name", ["Vehicle", "Cavity"])
def test_ecos_exits_cleanly_again_and_again(fmu_dir: Path, name: str) -> None:
    clean, failures = _bench_exit().ecos_runs(fmu_dir / f"{name}.fmu", 2)
    assert (clean, failures) == (2, [])
