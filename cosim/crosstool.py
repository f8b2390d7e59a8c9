"""The same FMUs in importers other than FMPy: libcosim, ecos, fmu-manipulation-toolbox.

- `run_ssp_libcosim` runs an SSP in libcosim (Open Simulation Platform, C++, through
  libcosimpy) with its fixed-step algorithm; `run_fmpy_reference` runs the same system
  in a hand-written FMPy loop with libcosim's algorithm order, for comparison.
- `run_in_ecos` runs an FMU or SSP in ecospy's `ecos` command line: a C++ process with
  no Python of its own, into which our FMUs embed Python: their binary (cosim/loader)
  loads libpython itself, no LD_PRELOAD needed (`ecos_environment(preload=True)` is the
  recipe for FMUs built without the loader).
- `fmutool_check` is fmu-manipulation-toolbox's `fmutool -check` through its Python API.
- `SspSystem` / `write_ssp`: a few FMU instances, their connections and parameters
  written as an SSP by `cosim.ssp.export_ssp` (parameters in an inline parameter set
  named "initial", `PARAMETER_SET`, which ecos applies by that name).
"""

from __future__ import annotations

import csv
import ctypes
import logging
import os
import shutil
import stat
import subprocess
import sys
import tempfile
import zipfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .loader import libpython_path
from .ssp import PARAMETER_SET as PARAMETER_SET  # the set ecos is told to apply
from .ssp import export_ssp
from .system import System


# ------------------------------------------------------------------------- the system
@dataclass(frozen=True)
class SspSystem:
    """FMU instances, output -> input connections ("inst.var") and parameter values (or
    start values of inputs), the least a cross-tool run needs."""

    name: str
    components: Mapping[str, Path]
    connections: Sequence[tuple[str, str]] = ()
    parameters: Mapping[str, Any] = field(default_factory=dict)

    def as_system(self, stop_time: float = 1.0, step: float = 0.01) -> System:
        """The master's System of these instances (Jacobi: what libcosim and ecos do)."""
        from .system import load_system

        params: dict[str, dict[str, Any]] = {inst: {} for inst in self.components}
        for ref, value in self.parameters.items():
            inst, var = _split(ref)
            params[inst][var] = value
        return load_system({
            "name": self.name,
            "components": {inst: {"fmu": str(Path(fmu).resolve()), "parameters": params[inst]}
                           for inst, fmu in self.components.items()},
            "connections": [list(pair) for pair in self.connections],
            "experiment": {"start_time": 0.0, "stop_time": stop_time, "step": step},
            "algorithm": {"method": "jacobi", "order": list(self.components)}})


def _split(ref: str) -> tuple[str, str]:
    """'instance.variable' -> (instance, variable); variable names may hold dots."""
    instance, _, variable = ref.partition(".")
    if not variable:
        raise ValueError(f"{ref!r} is not 'instance.variable'")
    return instance, variable


def write_ssp(system: SspSystem, out: Path) -> Path:
    """Write `system` as an SSP through `cosim.ssp.export_ssp` (the project's one SSP
    writer): a zip archive when `out` ends with .ssp, else that archive unzipped into the
    folder `out`."""
    out = Path(out)
    if out.suffix == ".ssp":
        export_ssp(system.as_system(), out)
        return out
    with tempfile.TemporaryDirectory(prefix="supercav_ssp_") as tmp:
        archive = Path(tmp) / f"{system.name}.ssp"
        export_ssp(system.as_system(), archive)
        out.mkdir(parents=True, exist_ok=True)
        with zipfile.ZipFile(archive) as zipped:
            zipped.extractall(out)
    return out


def _steps(start: float, stop: float, step: float) -> int:
    n = round((stop - start) / step)
    if n < 1 or abs(start + n * step - stop) > 1e-9 * max(1.0, abs(stop)):
        raise ValueError(f"[{start}, {stop}] s is not a whole number of {step} s steps")
    return n


# ---------------------------------------------------------------------------- libcosim
def seconds_to_ns(seconds: float) -> int:
    """libcosim's time unit. Its Python binding truncates a float to an int nanosecond
    count: 0.01 would become 0 ns and crash, so convert here and insist on whole ns."""
    ns = round(seconds * 1e9)
    if ns <= 0 or abs(ns - seconds * 1e9) > 1e-3:
        raise ValueError(f"{seconds!r} s is not a positive whole number of nanoseconds")
    return ns


def run_ssp_libcosim(ssp_path: Path, stop: float, step: float,
                     variables: Sequence[str]) -> dict[str, np.ndarray]:
    """Run an SSP (folder, .ssd or .ssp) in libcosim's fixed-step algorithm from t = 0.

    Returns "time" (s) and each "instance.variable" (Real or Integer) at t = 0 (after
    initialisation) and after every step. libcosim steps all FMUs in parallel, then
    copies outputs to inputs (Jacobi); it applies the SSP's inline parameter bindings.
    """
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    n = _steps(0.0, stop, step)
    step_ns = seconds_to_ns(step)
    log_output_level(CosimLogLevel.WARNING)  # the default level logs every FMI call
    execution = CosimExecution.from_ssp_file(str(ssp_path), step_size=step_ns)
    observer = CosimObserver.create_time_series(buffer_size=n + 2)
    execution.add_observer(observer)
    wanted: list[tuple[str, int, int, CosimVariableType]] = []
    for ref in variables:
        inst, var = _split(ref)
        index = execution.slave_index_from_instance_name(inst)
        if index is None:
            raise KeyError(f"no instance {inst!r} in {ssp_path}")
        desc = next((v for v in execution.slave_variables(index)
                     if v.name.decode() == var), None)
        if desc is None:
            raise KeyError(f"{inst} has no variable {var!r}")
        kind = CosimVariableType(desc.type)
        if kind not in (CosimVariableType.REAL, CosimVariableType.INTEGER):
            raise TypeError(f"{ref}: only Real and Integer variables can be observed")
        observer.start_time_series(index, desc.reference, kind)
        wanted.append((ref, index, desc.reference, kind))
    if not execution.simulate_until(n * step_ns):
        raise RuntimeError(f"libcosim failed to simulate {ssp_path} to {stop} s")
    out: dict[str, np.ndarray] = {}
    for ref, index, vr, kind in wanted:
        get = (observer.time_series_real_samples if kind == CosimVariableType.REAL
               else observer.time_series_integer_samples)
        # libcosimpy trims its answer by counting step numbers equal to 0, so the step-0
        # sample comes back only when asked together with step 1, and steps 1..n apart
        t0, _, v0 = get(index, vr, 0, 2)
        times, steps, values = get(index, vr, 1, n)
        if len(values) != n or steps[-1] != n:
            raise RuntimeError(f"{ref}: libcosim returned {len(values)} of {n} samples")
        out[ref] = np.array([v0[0], *values], dtype=float)
        out["time"] = np.array([t0[0], *times], dtype=float) * 1e-9
    if "time" not in out:
        out["time"] = np.arange(n + 1) * step
    return out


# ---------------------------------------------------------------- FMPy reference loop
def run_fmpy_reference(system: SspSystem, stop: float, step: float,
                       variables: Sequence[str]) -> dict[str, np.ndarray]:
    """The system in a hand-written FMPy loop, in libcosim's order of calls.

    Initialisation: enter initialisation mode, set the parameters, copy outputs to inputs
    once per FMU (libcosim's initial-value iterations), exit, copy again. Then at every
    step: doStep on every FMU at t = k h, then copy every output to its inputs (Jacobi).
    """
    from cosim.slave import open_slave

    n = _steps(0.0, stop, step)
    slaves = {}
    try:
        for inst, fmu in system.components.items():
            slaves[inst] = open_slave(fmu, instance_name=inst)
        links = []
        for source, target in system.connections:
            (si, sv), (ti, tv) = _split(source), _split(target)
            links.append((slaves[si], slaves[si].vr[sv], slaves[ti], slaves[ti].vr[tv]))

        def transfer() -> None:
            values = [src.fmu.getReal([svr])[0] for src, svr, _, _ in links]
            for (_, _, dst, dvr), value in zip(links, values, strict=True):
                dst.fmu.setReal([dvr], [value])

        for s in slaves.values():
            s.fmu.setupExperiment(startTime=0.0)
            s.fmu.enterInitializationMode()
        for ref, value in system.parameters.items():
            inst, var = _split(ref)
            slaves[inst].set({var: value})
        for _ in slaves:
            transfer()
        for s in slaves.values():
            s.fmu.exitInitializationMode()
        transfer()
        probes = [(ref, slaves[_split(ref)[0]], _split(ref)[1]) for ref in variables]
        rows = [[s.get(var) for _, s, var in probes]]
        for k in range(n):
            for s in slaves.values():
                s.fmu.doStep(k * step, step)
            transfer()
            rows.append([s.get(var) for _, s, var in probes])
    finally:
        for s in slaves.values():
            s.free()
    table = np.array(rows, dtype=float).reshape(n + 1, len(variables))
    out = {ref: table[:, i] for i, ref in enumerate(variables)}
    out["time"] = np.arange(n + 1) * step
    return out


# -------------------------------------------------------------------------------- ecos
class EcosError(RuntimeError):
    """ecos failed: the message holds its exit status and the end of its output."""


@dataclass(frozen=True)
class EcosRun:
    """One ecos run: its CSV, the parsed columns, and how it was started."""

    csv_path: Path | None
    results: dict[str, np.ndarray]
    command: list[str]
    env: dict[str, str]
    output: str


def ecos_environment(base: Mapping[str, str] | None = None,
                     preload: bool = False) -> dict[str, str]:
    """Environment in which a non-Python host runs our FMUs with this interpreter.

    The FMUs' loader embeds the `python3` first on PATH (else the one that built them),
    so this interpreter's folder goes first on PATH; a PYTHONHOME pointing at a venv
    would send the embedded interpreter elsewhere, so it is dropped. `preload=True` adds
    the LD_PRELOAD of libpython that an FMU with pythonfmu's plain binary (built without
    a C compiler) needs: that binary does not link libpython.
    """
    env = dict(os.environ if base is None else base)
    lib = libpython_path()
    if lib is None:
        raise EcosError("this Python has no shared libpython (built without "
                        "--enable-shared): a non-Python host cannot embed it")
    if preload:
        env["LD_PRELOAD"] = os.pathsep.join(
            x for x in (str(lib), env.get("LD_PRELOAD", "")) if x)
    env["PATH"] = os.pathsep.join(
        x for x in (str(Path(sys.executable).parent), env.get("PATH", "")) if x)
    home = env.get("PYTHONHOME")
    if home and (Path(home) / "pyvenv.cfg").exists():
        del env["PYTHONHOME"]
    return env


def ecos_binary() -> Path:
    """ecospy's `ecos` executable; a copy with the execute bit when the wheel lost it."""
    import ecospy

    packaged = Path(ecospy.__file__).resolve().parent / "binaries" / "ecos"
    if not packaged.exists():
        raise EcosError(f"ecospy has no ecos binary at {packaged}")
    if os.access(packaged, os.X_OK):
        return packaged
    # pip installs the wheel's binaries without the execute bit; do not touch
    # site-packages: run a private copy instead
    cache = Path(tempfile.gettempdir()) / f"supercav-ecos-{os.getuid()}"
    cache.mkdir(exist_ok=True)
    copy = cache / "ecos"
    if not copy.exists() or copy.stat().st_size != packaged.stat().st_size \
            or copy.stat().st_mtime < packaged.stat().st_mtime:
        partial = cache / f"ecos.{os.getpid()}.partial"
        shutil.copy2(packaged, partial)
        partial.chmod(partial.stat().st_mode | stat.S_IXUSR | stat.S_IXGRP | stat.S_IXOTH)
        os.replace(partial, copy)
    return copy


def ecos_unavailable_reason() -> str | None:
    """Why `run_in_ecos` cannot work here, or None."""
    if not sys.platform.startswith("linux"):
        return "the ecos cross-tool run is set up for Linux only"
    # TBB first: without it, importing ecospy itself fails (its library is loaded on import)
    try:
        ctypes.CDLL("libtbb.so.12")
    except OSError:
        return "ecos needs Intel TBB: apt-get install -y libtbb12"
    try:
        import ecospy  # noqa: F401
    except ImportError:
        return "ecospy is not installed (pip install ecospy==0.7.2)"
    except OSError as err:
        return f"ecospy's library does not load: {err}"
    if libpython_path() is None:
        return "this Python has no shared libpython for a non-Python host to preload"
    return None


def run_in_ecos(path: Path, stop: float, step: float, parameter_set: str | None = None,
                workdir: Path | None = None, timeout: float = 300.0,
                preload: bool | None = None) -> EcosRun:
    """Run an FMU or SSP in the `ecos` command line (a C++ process) from t = 0 to `stop`.

    Results are keyed "instance.variable" as ecos names them (a lone FMU's instance is
    "instance"), plus "time" and "iterations". ecos writes values with "%f", i.e. 6
    decimals: compare with an absolute tolerance of 1e-6. Without `workdir` ecos runs in
    a temporary folder that is removed afterwards (`csv_path` is then None). `preload`
    (default: only where this machine builds FMUs without the loader, i.e. without a C
    compiler) runs ecos with libpython in LD_PRELOAD, as pythonfmu's plain binary needs.
    """
    n = _steps(0.0, stop, step)
    if n < 10:
        # ecos's progress report divides by (number of steps / 10), whatever the log
        # level: it dies of SIGFPE below 10 steps (measured with ecospy 0.7.2)
        raise ValueError(f"ecos needs at least 10 steps, got {n}")
    reason = ecos_unavailable_reason()
    if reason:
        raise EcosError(reason)
    cwd = Path(tempfile.mkdtemp(prefix="supercav_ecos_")) if workdir is None else Path(workdir)
    cwd.mkdir(parents=True, exist_ok=True)
    # ecos accumulates time (t += h) and stops short of `stop` when the sum falls below
    # it (1.0 s in 0.01 s steps gives 99 steps): ask for half a step more
    command = [str(ecos_binary()), "simulate", "--path", str(Path(path).resolve()),
               "--stopTime", repr(stop + 0.5 * step), "--stepSize", repr(float(step)),
               "-l", "warn"]  # no progress lines
    if parameter_set:
        command += ["--parameterSet", parameter_set]
    if preload is None:
        from .loader import unavailable_reason

        preload = unavailable_reason() is not None
    env = ecos_environment(preload=preload)
    try:
        proc = subprocess.run(command, cwd=cwd, env=env, capture_output=True, text=True,
                              timeout=timeout, errors="replace")
        output = (proc.stdout + proc.stderr).strip()
        if proc.returncode != 0:
            how = (f"killed by signal {-proc.returncode}" if proc.returncode < 0
                   else f"exit status {proc.returncode}")
            raise EcosError(f"ecos {how}: {output[-800:] or 'no output'}")
        found = sorted(cwd.glob("*.csv"))
        if len(found) != 1:
            raise EcosError(f"ecos wrote {len(found)} CSV files in {cwd}: {output[-800:]}")
        results = read_ecos_csv(found[0])
    finally:
        if workdir is None:
            shutil.rmtree(cwd, ignore_errors=True)
    if len(results["time"]) != n + 1:
        raise EcosError(f"ecos gave {len(results['time']) - 1} steps instead of {n}")
    return EcosRun(found[0] if workdir is not None else None, results, command, env, output)


def read_ecos_csv(path: Path) -> dict[str, np.ndarray]:
    """ecos's CSV ("iterations, time, inst::var[REAL], ...") as arrays by "inst.var"."""
    with open(path, newline="") as f:
        rows = list(csv.reader(f, skipinitialspace=True))
    header, data = rows[0], [r for r in rows[1:] if r]
    out: dict[str, np.ndarray] = {}
    for i, name in enumerate(header):
        name = name.strip()
        # the type tag is the last bracket: "inst::station[1].radius[REAL]"
        key = (name.rsplit("[", 1)[0] if name.endswith("]") else name).replace("::", ".", 1)
        column = [r[i] for r in data]
        try:
            out[key] = np.array([float(x) for x in column])
        except ValueError:  # a String column
            out[key] = np.array(column, dtype=object)
    return out


# ----------------------------------------------------------------------------- fmutool
def fmutool_check(fmu_path: Path) -> list[str]:
    """fmu-manipulation-toolbox's checks (`fmutool -input X -check`): the error messages."""
    from fmu_manipulation_toolbox.checker import get_checkers
    from fmu_manipulation_toolbox.operations import FMU

    errors: list[str] = []

    class Collector(logging.Handler):
        def emit(self, record: logging.LogRecord) -> None:
            errors.append(record.getMessage())

    logger = logging.getLogger("fmu_manipulation_toolbox")
    handler = Collector(level=logging.ERROR)
    logger.addHandler(handler)
    try:
        fmu = FMU(str(fmu_path))
        with fmu:
            for checker in get_checkers():
                fmu.apply_operation(checker(), None)
    except Exception as err:  # an unreadable FMU is a failed check, not a crash
        errors.append(f"fmutool could not check {fmu_path}: {err}")
    finally:
        logger.removeHandler(handler)
    return errors
