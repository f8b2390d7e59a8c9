"""Opening an FMU with FMPy, with its log messages collected.

Every importer in the project (master, validator, tests) opens FMUs through `open_slave`,
so that log messages are always captured with their status and a failed FMI call can be
reported with the FMU's own words rather than "fmi2DoStep failed with status 2".
"""

from __future__ import annotations

import shutil
import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from fmpy import (
    extract,
    platform,
    platform_tuple,
    read_model_description,
    sharedLibraryExtension,
)
from fmpy.fmi2 import (
    FMU2Slave,
    calloc,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
    free,
)
from fmpy.model_description import ModelDescription

FMI3_TYPES = {"Float64": "Real", "Float32": "Real", "Int8": "Integer", "UInt8": "Integer",
              "Int16": "Integer", "UInt16": "Integer", "Int32": "Integer",
              "UInt32": "Integer", "Int64": "Integer", "UInt64": "Integer"}
"""FMI 3.0 variable types as the FMI 2.0 type the rest of the project speaks of."""

STATUS_NAMES = {0: "ok", 1: "warning", 2: "discard", 3: "error", 4: "fatal", 5: "pending"}


@dataclass
class Slave:
    """An instantiated FMU: FMPy's slave, its description, value references and log."""

    path: Path
    description: ModelDescription
    fmu: FMU2Slave
    unzip_dir: Path
    vr: dict[str, int]
    messages: list[tuple[str, str]] = field(default_factory=list)
    _callbacks: Any = None
    _owns_unzip: bool = True
    _freed: bool = False

    def last_error(self) -> str:
        """The most recent message at warning level or worse, or ''."""
        for status, text in reversed(self.messages):
            if status != "ok":
                return text
        return ""

    def variable(self, name: str) -> Any:
        for v in self.description.modelVariables:
            if v.name == name:
                return v
        raise KeyError(f"{self.path.name} has no variable {name!r}")

    @property
    def fmi3(self) -> bool:
        return self.description.fmiVersion.startswith("3")

    def set(self, values: dict[str, Any]) -> None:
        """Set variables of any type by name (start values, parameters)."""
        if self.fmi3:
            self._set3(values)
            return
        groups: dict[str, tuple[list[int], list[Any]]] = {}
        for name, value in values.items():
            v = self.variable(name)
            refs, vals = groups.setdefault(v.type, ([], []))
            refs.append(v.valueReference)
            vals.append(value)
        setters = {"Real": self.fmu.setReal, "Integer": self.fmu.setInteger,
                   "Boolean": self.fmu.setBoolean, "String": self.fmu.setString}
        for kind, (refs, vals) in groups.items():
            if kind == "String":
                vals = [str(x) for x in vals]
            setters[kind](refs, vals)

    def _set3(self, values: dict[str, Any]) -> None:
        for name, value in values.items():
            v = self.variable(name)
            kind = v.type
            if kind in ("Float64", "Float32"):
                value = float(value)
            elif kind == "Boolean":
                value = bool(value)
            elif kind == "String":
                value = str(value)
            else:
                value = int(value)
            getattr(self.fmu, f"set{kind}")([v.valueReference], [value])

    def get(self, name: str) -> Any:
        v = self.variable(name)
        if self.fmi3:
            return getattr(self.fmu, f"get{v.type}")([v.valueReference])[0]
        getter = {"Real": self.fmu.getReal, "Integer": self.fmu.getInteger,
                  "Boolean": self.fmu.getBoolean, "String": self.fmu.getString}[v.type]
        return getter([v.valueReference])[0]

    def free(self, terminate: bool = True) -> None:
        """Terminate (best effort) and free the instance, then remove the unzipped copy."""
        if self._freed:
            return
        self._freed = True
        if terminate:
            try:
                self.fmu.terminate()
            except Exception:  # an FMU in error may refuse: freeing is what matters
                pass
        try:
            self.fmu.freeInstance()
        finally:
            if self._owns_unzip:
                shutil.rmtree(self.unzip_dir, ignore_errors=True)


class FMULoadError(RuntimeError):
    """An FMU's binary is damaged, or instantiating it failed; the message says why."""


def check_binary(library: Path) -> None:
    """Raise FMULoadError if the shared library cannot be mapped whole.

    The dynamic loader maps a library's segments without reading them: a truncated file
    loads, and the first access past its end kills the process with SIGBUS. So the ELF
    header, every loadable segment and the section table must lie within the file before
    it is handed to the loader. Other formats (PE, Mach-O) are left to the loader.
    """
    try:
        size = library.stat().st_size
        with open(library, "rb") as handle:
            head = handle.read(64)
            if head[:4] != b"\x7fELF":
                if sharedLibraryExtension == ".so":
                    raise FMULoadError(f"{library.name} is not an ELF shared library "
                                       f"({size} bytes, starting {head[:4]!r})")
                return
            if len(head) < 64 or head[4] != 2:
                raise FMULoadError(f"{library.name} is not a 64-bit ELF library ({size} bytes)")
            endian = "<" if head[5] == 1 else ">"
            (phoff, shoff) = struct.unpack_from(endian + "QQ", head, 32)
            (phentsize, phnum, shentsize, shnum) = struct.unpack_from(endian + "HHHH", head, 54)
            if phoff + phentsize * phnum > size or (shnum and shoff + shentsize * shnum > size):
                raise FMULoadError(f"{library.name} is truncated: its headers end past its "
                                   f"{size} bytes")
            handle.seek(phoff)
            table = handle.read(phentsize * phnum)
    except OSError as err:
        raise FMULoadError(f"cannot read {library.name}: {err}") from None
    for k in range(phnum):
        p_type, _flags, offset, _vaddr, _paddr, filesz = struct.unpack_from(
            endian + "IIQQQQ", table, k * phentsize)
        if p_type == 1 and offset + filesz > size:  # PT_LOAD
            raise FMULoadError(f"{library.name} is truncated: a segment ends at byte "
                               f"{offset + filesz}, the file has {size}")


def _binary_path(unzip: Path, md: ModelDescription) -> Path:
    folder = platform_tuple if md.fmiVersion.startswith("3") else platform
    return (unzip / "binaries" / folder
            / (md.coSimulation.modelIdentifier + sharedLibraryExtension))


def read_and_extract(path: str | Path, unzip_dir: str | Path | None
                     ) -> tuple[Path, ModelDescription, Path, bool]:
    """A co-simulation FMU's path, description and unzipped folder (extracted unless
    `unzip_dir` holds it already), and whether that folder is the caller's to remove."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"no FMU at {path}")
    md = read_model_description(str(path))
    if md.coSimulation is None:
        raise ValueError(f"{path.name} is not a co-simulation FMU")
    owns = unzip_dir is None
    unzip = Path(unzip_dir) if unzip_dir else Path(extract(str(path)))
    return path, md, unzip, owns


def open_slave(path: str | Path, instance_name: str | None = None,
               unzip_dir: str | Path | None = None, logging_on: bool = True) -> Slave:
    """Extract and instantiate an FMI 2.0 or 3.0 co-simulation FMU; the caller sets it
    up (`begin_initialization`)."""
    path, md, unzip, owns = read_and_extract(path, unzip_dir)
    library = _binary_path(unzip, md)
    try:
        if not library.is_file():
            raise FMULoadError(f"{path.name} has no binary for this platform "
                               f"(binaries/{library.parent.name}/{library.name})")
        # the library named by the model identifier, and any it brings along (a loader in
        # front of the real library, say)
        for binary in sorted(library.parent.glob("*" + sharedLibraryExtension)):
            check_binary(binary)
    except FMULoadError:
        if owns:
            shutil.rmtree(unzip, ignore_errors=True)
        raise
    slave = Slave(path=path, description=md, fmu=None, unzip_dir=unzip,
                  vr={v.name: v.valueReference for v in md.modelVariables}, _owns_unzip=owns)
    if md.fmiVersion.startswith("3"):
        return _instantiate3(slave, instance_name, logging_on, owns)

    def logger(_env, _instance, status, _category, message):
        slave.messages.append((STATUS_NAMES.get(status, str(status)),
                               message.decode("utf-8", errors="replace")))

    callbacks = fmi2CallbackFunctions()
    callbacks.logger = fmi2CallbackLoggerTYPE(logger)
    callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    slave._callbacks = callbacks  # keep the ctypes callbacks alive as long as the slave
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=str(unzip),
                    modelIdentifier=md.coSimulation.modelIdentifier,
                    instanceName=instance_name or md.modelName)
    try:
        fmu.instantiate(callbacks=callbacks, loggingOn=logging_on)
    except Exception as err:
        _instantiation_failed(slave, err, unzip, owns)
        raise
    slave.fmu = fmu
    return slave


def _instantiation_failed(slave: Slave, err: Exception, unzip: Path | str, owns: bool) -> None:
    """Clean up after a failed fmi2/fmi3Instantiate and raise with the FMU's own reason:
    FMPy says only "Failed to instantiate model", the FMU's log says why (returns when the
    log is empty, for the caller to re-raise `err`)."""
    if owns:
        shutil.rmtree(unzip, ignore_errors=True)
    said = [" ".join(text.split()) for _, text in slave.messages if text.strip()]
    if said:
        raise FMULoadError(f"{err}: {said[-1]}") from None


def _instantiate3(slave: Slave, instance_name: str | None, logging_on: bool,
                  owns: bool) -> Slave:
    from fmpy.fmi3 import FMU3Slave

    md = slave.description

    def logger(_env, status, _category, message):
        slave.messages.append((STATUS_NAMES.get(status, str(status)),
                               (message or b"").decode("utf-8", errors="replace")))

    slave._callbacks = logger  # FMPy keeps its ctypes wrapper on the FMU
    fmu = FMU3Slave(guid=md.guid, unzipDirectory=str(slave.unzip_dir),
                    modelIdentifier=md.coSimulation.modelIdentifier,
                    instanceName=instance_name or md.modelName)
    try:
        fmu.instantiate(loggingOn=logging_on, logMessage=logger)
    except Exception as err:
        _instantiation_failed(slave, err, slave.unzip_dir, owns)
        raise
    slave.fmu = fmu
    return slave


def as_fmi2_types(md: ModelDescription) -> ModelDescription:
    """An FMI 3.0 description with its numeric types named as FMI 2.0's (Float64 ->
    Real, Int32 -> Integer, ...), so that the system's checks and the master's plan read
    it like any other; the FMI version stays 3.0. An FMI 2.0 description is returned as it
    is."""
    if not md.fmiVersion.startswith("3"):
        return md
    import copy

    out = copy.deepcopy(md)
    for v in out.modelVariables:
        v.type = FMI3_TYPES.get(v.type, v.type)
    return out


def begin_initialization(slave: Slave, start_time: float, stop_time: float | None) -> None:
    """Enter initialisation mode with the experiment's times, in either FMI version."""
    if slave.fmi3:
        slave.fmu.enterInitializationMode(startTime=start_time, stopTime=stop_time)
    else:
        slave.fmu.setupExperiment(startTime=start_time, stopTime=stop_time)
        slave.fmu.enterInitializationMode()


def initialize(slave: Slave, start_time: float = 0.0, stop_time: float | None = None,
               values: dict[str, Any] | None = None) -> None:
    """setupExperiment, enter initialisation, set `values`, exit initialisation."""
    begin_initialization(slave, start_time, stop_time)
    if values:
        slave.set(values)
    slave.fmu.exitInitializationMode()
