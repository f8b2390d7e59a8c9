"""An FMU's own pythonfmu slave class run in this process: the in-process component kind.

A pythonfmu FMU carries its Python code in resources/: an entry script (named in
resources/slavemodule.txt) that exposes the slave class, the Fmi2Slave subclass of fmus/
that the build bundled (cosim/build.py), and whatever files the model reads. Over FMI its
C library embeds the interpreter and calls that class's methods. Here the class is
instantiated directly, as that library does (the same keyword arguments, the FMU's own
resources folder), and called the way the library calls it:

- set_real / set_integer / set_boolean / set_string with lists of Python values,
  get_* returning lists; do_step's False is fmi2Discard; every call's logged messages
  (the slave's `log_queue`) go to the Slave's log with their status;
- an exception that leaves a slave method is fmi2Fatal with its message, as pythonfmu
  makes it.

So the model's guards (range checks, the state machine, the collapse stop...) are the
slave's own, and the numbers are those of the FMU run: the same Python code runs, from the
same bundle (the FMU's, not the source tree's: an FMU built from older sources runs its
own code here too). What is left out is the FMI plumbing: ctypes, the C wrapper and its
conversions. `PythonFMU` answers the FMPy `FMU2Slave` calls the project's importers make
(setupExperiment, setReal, doStep, ...) and, through `loop_calls`, the master's loop.
"""

from __future__ import annotations

import importlib.util
import shutil
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from fmpy.fmi1 import FMICallException

from .slave import STATUS_NAMES, FMULoadError, Slave, read_and_extract

_CASTS = {"Real": float, "Integer": int, "Boolean": bool, "String": str}
"""The Python type of each FMI 2.0 type, as pythonfmu's library hands values over."""

SLAVE_MODULE_FILE = "slavemodule.txt"
"""pythonfmu's file in resources/ that names the module of the slave class."""


def slave_class(resources: Path, model_identifier: str) -> type:
    """The slave class of an extracted pythonfmu FMU: its entry script, from its resources
    folder, imported once per process (an FMU of the same build instantiated over FMI in
    this process imports the same module, and so runs the same objects)."""
    from pythonfmu import Fmi2Slave

    marker = resources / SLAVE_MODULE_FILE
    if not marker.is_file():
        raise FMULoadError(f"{model_identifier}: not a Python FMU (no resources/"
                           f"{SLAVE_MODULE_FILE}): it can only run over FMI")
    module_name = marker.read_text().strip()
    module = sys.modules.get(module_name)
    if module is None:
        script = resources / f"{module_name}.py"
        spec = importlib.util.spec_from_file_location(module_name, script)
        if spec is None or spec.loader is None or not script.is_file():
            raise FMULoadError(f"{model_identifier}: resources/{SLAVE_MODULE_FILE} names "
                               f"{module_name}, which is not in resources/")
        module = importlib.util.module_from_spec(spec)
        sys.modules[module_name] = module
        try:
            spec.loader.exec_module(module)
        except BaseException:
            del sys.modules[module_name]
            raise
    cls = getattr(module, model_identifier, None)
    if not (isinstance(cls, type) and issubclass(cls, Fmi2Slave)):
        raise FMULoadError(f"{model_identifier}: {module_name} has no Fmi2Slave subclass "
                           f"named {model_identifier}")
    return cls


class PythonFMU:
    """A pythonfmu slave instance behind the FMPy FMU2Slave calls and the loop's calls."""

    in_process = True

    def __init__(self, cls: type, instance_name: str, resources: Path | None,
                 messages: list[tuple[str, str]] | None = None) -> None:
        self.messages = [] if messages is None else messages
        # the keyword arguments pythonfmu's library passes (no resources folder: a slave
        # class of the source tree, run without an FMU)
        self.component = cls(instance_name=instance_name,
                             resources=None if resources is None else str(resources),
                             logger=None, visible=0)
        self._queue: list[Any] = self.component.log_queue
        self._freed = False
        self._drain()

    # ------------------------------------------------------------------ the log
    def _drain(self) -> None:
        queue = self._queue
        for msg in queue:
            self.messages.append((STATUS_NAMES.get(int(msg.status), str(msg.status)),
                                  str(msg.msg)))
        queue.clear()

    def _fatal(self, function: str, err: BaseException) -> int:
        self._drain()
        self.messages.append(("fatal", f"{function}: {type(err).__name__}: {err}"))
        return 4

    def _call(self, function: str, method: Callable[..., Any], *args: Any) -> Any:
        """A slave method as FMPy's calls make it: FMICallException for fmi2Fatal."""
        try:
            value = method(*args)
        except Exception as err:  # pythonfmu: any exception is fmi2Fatal
            raise FMICallException(function, self._fatal(function, err)) from None
        if self._queue:
            self._drain()
        return value

    # ------------------------------------------------------ FMPy's FMU2Slave calls
    def setupExperiment(self, tolerance: float | None = None, startTime: float = 0.0,
                        stopTime: float | None = None) -> None:
        self._call("fmi2SetupExperiment", self.component.setup_experiment, startTime,
                   stopTime, tolerance)

    def enterInitializationMode(self) -> None:
        self._call("fmi2EnterInitializationMode", self.component.enter_initialization_mode)

    def exitInitializationMode(self) -> None:
        self._call("fmi2ExitInitializationMode", self.component.exit_initialization_mode)

    def terminate(self) -> None:
        self._call("fmi2Terminate", self.component.terminate)

    def freeInstance(self) -> None:
        self._freed = True

    def doStep(self, currentCommunicationPoint: float, communicationStepSize: float,
               noSetFMUStatePriorToCurrentPoint: bool = True) -> int:
        ok = self._call("fmi2DoStep", self.component.do_step, currentCommunicationPoint,
                        communicationStepSize)
        if not ok:
            raise FMICallException("fmi2DoStep", 2)
        return 0

    def _get(self, kind: str, vr: list[int]) -> list[Any]:
        cast = _CASTS[kind]
        values = self._call(f"fmi2Get{kind}", getattr(self.component, f"get_{kind.lower()}"),
                            list(vr))
        return [cast(x) for x in values]

    def _set(self, kind: str, vr: list[int], value: list[Any]) -> None:
        cast = _CASTS[kind]
        self._call(f"fmi2Set{kind}", getattr(self.component, f"set_{kind.lower()}"),
                   list(vr), [cast(x) for x in value])

    def getReal(self, vr: list[int]) -> list[float]:
        return self._get("Real", vr)

    def getInteger(self, vr: list[int]) -> list[int]:
        return self._get("Integer", vr)

    def getBoolean(self, vr: list[int]) -> list[bool]:
        return self._get("Boolean", vr)

    def getString(self, vr: list[int]) -> list[str]:
        return self._get("String", vr)

    def setReal(self, vr: list[int], value: list[float]) -> None:
        self._set("Real", vr, value)

    def setInteger(self, vr: list[int], value: list[int]) -> None:
        self._set("Integer", vr, value)

    def setBoolean(self, vr: list[int], value: list[bool]) -> None:
        self._set("Boolean", vr, value)

    def setString(self, vr: list[int], value: list[str]) -> None:
        self._set("String", vr, value)

    # ------------------------------------------------------------------- by name
    def references(self) -> dict[str, tuple[int, str]]:
        """Every variable's (value reference, FMI type) by name, from the slave's own
        registration."""
        return {v.name: (vr, type(v).__name__) for vr, v in self.component.vars.items()}

    def set_values(self, values: dict[str, Any]) -> None:
        """Set variables of any type by name (parameters, start values, inputs)."""
        refs = self.references()
        groups: dict[str, tuple[list[int], list[Any]]] = {}
        for name, value in values.items():
            if name not in refs:
                raise KeyError(f"{self.component.modelName} has no variable {name!r}")
            vr, kind = refs[name]
            group = groups.setdefault(kind, ([], []))
            group[0].append(vr)
            group[1].append(value)
        for kind, (vrs, vals) in groups.items():
            self._set(kind, vrs, vals)

    # ------------------------------------------------------------- the loop's calls
    def loop_calls(self) -> dict[str, Callable[..., int]]:
        """The master loop's calls, with the signatures of the FMI functions it calls
        through ctypes (`fmi2SetReal(handle, vr, n, values)`, `fmi2DoStep(handle, t, h,
        no_prior)`, ...) and their status, on plain containers: `vr` a list of value
        references, `values` a numpy array (float64, or int32 for Integer and Boolean)
        that a get writes in place."""
        slave, queue, drain, fatal = self.component, self._queue, self._drain, self._fatal
        set_real, get_real, step = slave.set_real, slave.get_real, slave.do_step

        def fmi2SetReal(_handle: Any, vr: list[int], _n: int, values: np.ndarray) -> int:
            try:
                set_real(vr, values.tolist())
            except Exception as err:
                return fatal("fmi2SetReal", err)
            if queue:
                drain()
            return 0

        def fmi2DoStep(_handle: Any, t: float, h: float, _no_prior: int) -> int:
            try:
                ok = step(t, h)
            except Exception as err:
                return fatal("fmi2DoStep", err)
            if queue:
                drain()
            return 0 if ok else 2

        def fmi2GetReal(_handle: Any, vr: list[int], _n: int, values: np.ndarray) -> int:
            try:
                values[:] = get_real(vr)
            except Exception as err:
                return fatal("fmi2GetReal", err)
            if queue:
                drain()
            return 0

        def typed(function: str, method: Callable[..., Any], cast: type,
                  setter: bool) -> Callable[..., int]:
            def call(_handle: Any, vr: list[int], _n: int, values: np.ndarray) -> int:
                try:
                    if setter:
                        method(vr, [cast(x) for x in values.tolist()])
                    else:
                        values[:] = method(vr)
                except Exception as err:
                    return fatal(function, err)
                if queue:
                    drain()
                return 0
            return call

        return {"fmi2SetReal": fmi2SetReal, "fmi2DoStep": fmi2DoStep,
                "fmi2GetReal": fmi2GetReal,
                "fmi2SetInteger": typed("fmi2SetInteger", slave.set_integer, int, True),
                "fmi2GetInteger": typed("fmi2GetInteger", slave.get_integer, int, False),
                "fmi2SetBoolean": typed("fmi2SetBoolean", slave.set_boolean, bool, True),
                "fmi2GetBoolean": typed("fmi2GetBoolean", slave.get_boolean, bool, False)}


def open_python_slave(path: str | Path, instance_name: str | None = None,
                      unzip_dir: str | Path | None = None) -> Slave:
    """Extract a pythonfmu FMU (unless `unzip_dir` holds it already) and instantiate its
    slave class in this process; the caller sets it up (`begin_initialization`), as with
    `open_slave`."""
    path, md, unzip, owns = read_and_extract(path, unzip_dir)
    messages: list[tuple[str, str]] = []
    identifier = md.coSimulation.modelIdentifier
    try:
        if not md.fmiVersion.startswith("2"):
            raise FMULoadError(f"{path.name} is an FMI {md.fmiVersion} FMU: only "
                               "pythonfmu's FMI 2.0 FMUs run in-process")
        cls = slave_class(unzip / "resources", identifier)
        try:
            fmu = PythonFMU(cls, instance_name or md.modelName, unzip / "resources",
                            messages)
        except Exception as err:
            raise FMULoadError(f"{path.name}: instantiating {identifier} in-process failed: "
                               f"{type(err).__name__}: {err}") from None
    except BaseException:
        if owns:
            shutil.rmtree(unzip, ignore_errors=True)
        raise
    return Slave(path=path, description=md, fmu=fmu, unzip_dir=unzip,
                 vr={v.name: v.valueReference for v in md.modelVariables},
                 messages=messages, _owns_unzip=owns)
