"""Every catalog FMU in a host written in C (tests/chost/fmi2_host.c): no Python in the
process, no LD_PRELOAD. The FMU's own binary (cosim/loader) loads libpython.

The host runs the FMI 2.0 co-simulation calling sequence (instantiate, setup, initialise,
steps with inputs set before each, state get and set, reset, free); its outputs are
compared with FMPy's for the same calls to 1e-12 (they are the same code on the same
numbers: identical in practice), the rerun after fmi2SetFMUstate and the run after
fmi2Reset bit for bit with the first run.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description

from cosim.catalog import CATALOG
from cosim.crosstool import ecos_environment
from cosim.loader import REAL_SUFFIX, fmi_headers
from cosim.slave import open_slave
from cosim.validate import perturbed, ports_of

HOST_SOURCE = Path(__file__).resolve().parent / "fmi2_host.c"
STEPS, STEP = 20, 1e-3
TOLERANCE = 1e-12

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"),
                                reason="the C host loads binaries/linux64")


@pytest.fixture(scope="module")
def host(tmp_path_factory: pytest.TempPathFactory) -> Path:
    cc = shutil.which(os.environ.get("CC") or "cc")
    if cc is None:
        pytest.skip("no C compiler (cc) to build the C host")
    headers = fmi_headers()
    assert headers is not None, "FMPy ships the FMI 2.0 headers in fmpy/c-code"
    exe = tmp_path_factory.mktemp("chost") / "fmi2_host"
    subprocess.run([cc, "-std=c99", "-O1", "-Wall", "-Werror", f"-I{headers}", "-o", str(exe),
                    str(HOST_SOURCE), "-ldl"], check=True, capture_output=True, text=True)
    return exe


def _unzip(fmu: Path, folder: Path) -> Path:
    with zipfile.ZipFile(fmu) as archive:
        archive.extractall(folder)
    return folder


def _plan(fmu: Path) -> tuple[list[dict[str, float]], list[str]]:
    """Real inputs held off their start values (the side that moves an output is found
    by the FMPy run), and the Real outputs."""
    md = read_model_description(str(fmu))
    outputs = [v.name for v in md.modelVariables
               if v.causality == "output" and v.type == "Real"]
    ports = [p for p in ports_of(md) if p.causality == "input" and p.type == "Real"]
    plans = []
    for sign in (1.0, -1.0):
        plans.append({p.name: v for i, p in enumerate(ports)
                      if (v := perturbed(p, sign / (1.0 + 0.7 * i))) is not None})
    return plans, outputs


def run_fmpy(fmu: Path, inputs: dict[str, float], outputs: list[str]) -> np.ndarray:
    """The host's first run (initialise, then STEPS steps) through FMPy."""
    slave = open_slave(fmu, instance_name="instance")
    try:
        slave.fmu.setupExperiment(startTime=0.0)
        slave.fmu.enterInitializationMode()
        slave.set(inputs)
        slave.fmu.exitInitializationMode()
        rows = [[slave.get(name) for name in outputs]]
        for k in range(STEPS):
            slave.set(inputs)
            slave.fmu.doStep(k * STEP, STEP)
            rows.append([slave.get(name) for name in outputs])
    finally:
        slave.free()
    return np.array(rows, dtype=float)


def run_host(host: Path, folder: Path, fmu: Path, inputs: dict[str, float],
             outputs: list[str], logging: bool = False,
             env: dict[str, str] | None = None) -> subprocess.CompletedProcess:
    md = read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    args = [str(host), str(folder), md.coSimulation.modelIdentifier, md.guid, str(STEPS),
            repr(STEP), "1" if logging else "0",
            ",".join(str(vr[n]) for n in inputs) or "-",
            ",".join(repr(float(v)) for v in inputs.values()) or "-",
            ",".join(str(vr[n]) for n in outputs)]
    return subprocess.run(args, capture_output=True, text=True, timeout=300,
                          env=ecos_environment() if env is None else env)


def _rows(stdout: str, phase: str) -> dict[int, list[float]]:
    out = {}
    for line in stdout.splitlines():
        fields = line.split()
        if fields and fields[0] == phase:
            out[int(fields[1])] = [float(x) for x in fields[2:]]
    return out


@pytest.mark.parametrize("name", [s.name for s in CATALOG if not s.testing])
def test_each_fmu_runs_in_the_c_host_like_in_fmpy(host: Path, fmu_dir: Path, tmp_path: Path,
                                                  name: str) -> None:
    fmu = fmu_dir / f"{name}.fmu"
    folder = _unzip(fmu, tmp_path / name)
    md = read_model_description(str(fmu))
    identifier = md.coSimulation.modelIdentifier
    real_binary = folder / "binaries" / "linux64" / f"{identifier}{REAL_SUFFIX}"
    assert real_binary.is_file(), "the FMU's binary is the loader, pythonfmu's is beside it"
    plans, outputs = _plan(fmu)
    for inputs in plans:
        expected = run_fmpy(fmu, inputs, outputs)
        if np.abs(expected).max() > 1e-6:
            break
    else:
        pytest.fail(f"{name}: every output stays 0 on both sides: the comparison is void")
    env = ecos_environment()
    assert "LD_PRELOAD" not in env
    done = run_host(host, folder, fmu, inputs, outputs, env=env)
    assert done.returncode == 0, f"{name}: rc {done.returncode}: {done.stderr[-2000:]}"
    run, restored, reset = (_rows(done.stdout, p) for p in ("run", "restored", "reset"))
    got = np.array([run[k] for k in range(STEPS + 1)])
    np.testing.assert_allclose(got, expected, rtol=TOLERANCE, atol=TOLERANCE, err_msg=name)
    assert sorted(restored) == list(range(STEPS // 2 + 1, STEPS + 1))
    for k, values in restored.items():
        assert values == run[k], f"{name}: step {k} after fmi2SetFMUstate differs"
    assert reset == run, f"{name}: the run after fmi2Reset differs"


@pytest.fixture(scope="module")
def python_without_numpy(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A virtual environment of this interpreter without numpy (nor the system's)."""
    folder = tmp_path_factory.mktemp("venv") / "no-numpy"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(folder)], check=True,
                   capture_output=True)
    assert subprocess.run([str(folder / "bin" / "python3"), "-c", "import numpy"],
                          capture_output=True).returncode != 0
    return folder


@pytest.mark.parametrize("logging", [False, True], ids=["logging-off", "logging-on"])
def test_a_python_without_numpy_is_named_not_a_crash(host: Path, fmu_dir: Path,
                                                     tmp_path: Path, python_without_numpy: Path,
                                                     logging: bool) -> None:
    """The python3 first on PATH lacks numpy: fmi2Instantiate returns NULL, and the FMI
    logger (logging on or off) and stderr name the missing module."""
    fmu = fmu_dir / "PitchPID.fmu"
    folder = _unzip(fmu, tmp_path / "PitchPID")
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONHOME", "PYTHONPATH")}
    env["PATH"] = os.pathsep.join([str(python_without_numpy / "bin"), env.get("PATH", "")])
    done = run_host(host, folder, fmu, {}, ["delta_h"], logging=logging, env=env)
    assert done.returncode == 2, done.stderr[-2000:]  # NULL from fmi2Instantiate, no crash
    logged = [line for line in done.stderr.splitlines() if line.startswith("log fatal")]
    assert logged, done.stderr[-2000:]
    assert "No module named 'numpy'" in done.stderr
    assert "fmi2Instantiate failed" in done.stderr  # the loader's own line on stderr


def test_no_python_library_is_a_message(host: Path, fmu_dir: Path, tmp_path: Path) -> None:
    """$SUPERCAV_LIBPYTHON naming no library: NULL, and the reason in the log."""
    fmu = fmu_dir / "PitchPID.fmu"
    folder = _unzip(fmu, tmp_path / "PitchPID")
    env = {**ecos_environment(), "SUPERCAV_LIBPYTHON": str(tmp_path / "libpython-missing.so")}
    done = run_host(host, folder, fmu, {}, ["delta_h"], env=env)
    assert done.returncode == 2, done.stderr[-2000:]
    assert "log fatal" in done.stderr and "libpython-missing.so" in done.stderr
