"""The co-simulation master: fixed-step Gauss-Seidel or Jacobi over FMI 2.0 slaves.

All values that move between FMUs live in one flat float64 buffer: every needed output of
every component, every signal, and the constant inputs that are recorded have a slot. Per
component the plan holds, built once, three actions: set its inputs (one `ndarray.take`
gathers their slots into a ctypes-shared array for `fmi2SetReal`), step it, get its
outputs (`fmi2GetReal` writes straight into a ctypes array that *is* the component's slice
of the buffer), each through FMPy's ctypes functions with arrays prepared once, checking
the status itself: no dictionaries, no allocation, no Python-level FMI wrappers in the
loop. Integer and Boolean outputs that feed no input are read only when a sample is
recorded (an output holds between its FMU's steps).

One loop runs every macro step through a schedule of those actions; the algorithm is the
schedule's order. Gauss-Seidel: per component in the declared order, set, step, get, each
reading the newest outputs; Jacobi: every input from the previous macro step's outputs,
all the sets, then all the steps, then all the gets. Time is `start + k*h` at every macro
step, never an accumulated sum. A component with step multiple m steps at every m-th
macro step, over m*h (the last one cut at the stop time).

An in-process component (`simulate(in_process=...)`, cosim.inprocess) is its FMU's own
pythonfmu slave class called directly, with the same call signatures: the same plan, loop
and recording run it."""

from __future__ import annotations

import contextlib
import ctypes
import math
import shutil
import signal
import sys
import tempfile
import threading
import time as _time
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
from fmpy import extract
from fmpy.fmi1 import FMICallException

from .inprocess import open_python_slave
from .results import Result, SampleSpool
from .slave import Slave, begin_initialization, open_slave
from .system import System, load_system, start_value

_CHUNK = 2048  # macro steps per block of precomputed signal values / progress update
_STATUS_LABEL = {2: "discard", 3: "error", 4: "error"}


class _StepFailure(Exception):
    def __init__(self, index: int, function: str, status: int, k: int) -> None:
        super().__init__(function, status)
        self.index, self.function, self.status, self.k = index, function, status, k
        self.row = 0


class _Interrupted(Exception):
    def __init__(self, k: int) -> None:
        super().__init__(k)
        self.k = k
        self.row = 0


@dataclass
class _Failure:
    status: str
    component: str | None
    message: str


def _as_type(kind: str, value: Any) -> Any:
    if kind == "Real":
        return float(value)
    if kind in ("Integer", "Enumeration"):
        return int(round(float(value)))
    if kind == "Boolean":
        return bool(value) if isinstance(value, bool) else float(value) != 0.0
    return value


class _Layout:
    """Slots of the flat buffer and what every recorded name reads."""

    def __init__(self, system: System) -> None:
        self.system = system
        sources = {c.source for c in system.connections}
        recorded = set(system.record)
        self.outputs: dict[str, list[str]] = {}  # comp -> needed output names, by type order
        self.slot: dict[str, int] = {}
        n = 0
        for name in system.order:
            comp = system.components[name]
            needed = [v for v in comp.description.modelVariables if v.causality == "output"
                      and v.type in ("Real", "Integer", "Enumeration", "Boolean")
                      and (f"{name}.{v.name}" in sources or f"{name}.{v.name}" in recorded)]
            # Reals first, so the Real slots of a component are one contiguous slice
            needed.sort(key=lambda v: v.type != "Real")
            self.outputs[name] = [v.name for v in needed]
            for v in needed:
                self.slot[f"{name}.{v.name}"] = n
                n += 1
        self.varying = [s for s in system.signals.values() if not s.is_constant]
        self.constant = [s for s in system.signals.values() if s.is_constant]
        self.sig_lo = n
        for s in self.varying:
            self.slot[s.name] = n
            n += 1
        self.sig_hi = n
        for s in self.constant:
            self.slot[s.name] = n
            n += 1
        self.constants: dict[int, float] = {}
        for rec in system.record:
            if rec in self.slot:
                continue
            driver = system.driver_of(rec)
            if driver is not None:
                self.slot[rec] = self.slot[driver[1]]
                continue
            # an undriven input (or a parameter) holds its start value the whole run
            value = system.start_value(rec)
            self.slot[rec] = n
            self.constants[n] = float(value) if value is not None else math.nan
            n += 1
        self.size = n
        self.record_index = np.array([self.slot[r] for r in system.record], dtype=np.intp)


class _Calls(NamedTuple):
    """How the loop reaches one FMU: its handle, its FMI functions (the FMI 2.0 C
    signatures, `fmi2SetReal(handle, vr, n, values)` ..., returning the status), and how
    value references and value arrays are handed to them."""

    handle: Any
    functions: dict[str, Any]
    refs: Any  # list of value references -> what the functions take
    values: Any  # numpy array (float64, int32) -> what the functions read or write
    count: Any  # number of values -> what the functions take


def _c_refs(vrs: list[int]) -> Any:
    return (ctypes.c_uint * len(vrs))(*vrs)


def _c_values(array: np.ndarray) -> Any:
    kind = ctypes.c_double if array.dtype == np.float64 else ctypes.c_int
    return (kind * len(array)).from_buffer(array)


def _calls_of(slave: Slave) -> _Calls:
    fmu = slave.fmu
    if getattr(fmu, "in_process", False):  # cosim.inprocess: the slave class's own methods
        return _Calls(fmu.component, fmu.loop_calls(), list, lambda array: array, int)
    functions = fmu._functions  # FMPy's ctypes functions, argtypes set; status checked here
    if slave.fmi3:
        set_real, do_step, get_real = _fmi3_functions(functions)
        functions = {"fmi2SetReal": set_real, "fmi2DoStep": do_step, "fmi2GetReal": get_real}
        return _Calls(fmu.component, functions, _c_refs, _c_values, int)
    # FMI 2.0: the get and set functions again without argtypes, called on ctypes objects
    # made once (the handle as c_void_p, the arrays, the count as c_size_t), so that ctypes
    # converts nothing per call; fmi2DoStep keeps its argtypes (its times may be numpy
    # floats, which only a c_double argtype takes)
    functions = {**functions, **{name: fmu.dll[functions[name].__name__]
                                 for name in _VALUE_FUNCTIONS if name in functions}}
    return _Calls(ctypes.c_void_p(fmu.component), functions, _c_refs, _c_values,
                  ctypes.c_size_t)


_VALUE_FUNCTIONS = ("fmi2SetReal", "fmi2GetReal", "fmi2SetInteger", "fmi2SetBoolean",
                    "fmi2GetInteger", "fmi2GetBoolean")
"""The FMI 2.0 functions of values the loop calls (each returns fmi2Status, ctypes'
default int)."""


# The actions of a macro step: each is called as action(k, t, dt) and raises _StepFailure
# when its FMI call fails. Built once per component, with everything they need bound.
def _set_action(calls: _Calls, index: int, vrs: list[int], slots: np.ndarray,
                buf: np.ndarray, conversion: tuple[np.ndarray, np.ndarray | None] | None,
                then: Any) -> Any:
    """fmi2SetReal of the connected Real inputs from their slots of the buffer (gathered by
    one `take`; for a mapped component converted to the FMU's units, value * scale +
    shift), then `then` (the Integer and Boolean inputs)."""
    n = len(vrs)
    if not n:
        return then
    handle, set_real, take = calls.handle, calls.functions["fmi2SetReal"], buf.take
    vr, values, count = calls.refs(vrs), np.zeros(n), calls.count(n)
    c_values = calls.values(values)
    if conversion is None and then is None:
        def set_inputs(k: int, t: float, dt: float) -> None:
            take(slots, None, values, "clip")
            status = set_real(handle, vr, count, c_values)
            if status > 1:
                raise _StepFailure(index, "fmi2SetReal", status, k)
        return set_inputs
    scale, shift = conversion if conversion is not None else (None, None)
    multiply, add = np.multiply, np.add

    def set_converted(k: int, t: float, dt: float) -> None:
        take(slots, None, values, "clip")
        if scale is not None:
            multiply(values, scale, values)
            if shift is not None:
                add(values, shift, values)
        status = set_real(handle, vr, count, c_values)
        if status > 1:
            raise _StepFailure(index, "fmi2SetReal", status, k)
        if then is not None:
            then(k, t, dt)
    return set_converted


def _step_action(calls: _Calls, index: int) -> Any:
    handle, do_step = calls.handle, calls.functions["fmi2DoStep"]

    def step(k: int, t: float, dt: float) -> None:
        status = do_step(handle, t, dt, 1)
        if status > 1:
            raise _StepFailure(index, "fmi2DoStep", status, k)
    return step


def _get_action(calls: _Calls, index: int, vrs: list[int], out: np.ndarray,
                conversion: tuple[np.ndarray, np.ndarray | None] | None, then: Any) -> Any:
    """fmi2GetReal of the needed Real outputs straight into their slice `out` of the buffer
    (for a mapped component then converted to the roles' units, value * gain + offset),
    then `then` (the Integer and Boolean outputs that feed inputs)."""
    n = len(vrs)
    if not n:
        return then
    handle, get_real = calls.handle, calls.functions["fmi2GetReal"]
    vr, c_out, count = calls.refs(vrs), calls.values(out), calls.count(n)
    if conversion is None and then is None:
        def get_outputs(k: int, t: float, dt: float) -> None:
            status = get_real(handle, vr, count, c_out)
            if status > 1:
                raise _StepFailure(index, "fmi2GetReal", status, k)
        return get_outputs
    gains, offsets = conversion if conversion is not None else (None, None)
    multiply, add = np.multiply, np.add

    def get_converted(k: int, t: float, dt: float) -> None:
        status = get_real(handle, vr, count, c_out)
        if status > 1:
            raise _StepFailure(index, "fmi2GetReal", status, k)
        if gains is not None:
            multiply(out, gains, out)
            if offsets is not None:
                add(out, offsets, out)
        if then is not None:
            then(k, t, dt)
    return get_converted


def _typed_set_action(calls: _Calls, index: int, typed_in: dict[str, list[tuple[int, int]]],
                      buf: np.ndarray) -> Any:
    """fmi2SetInteger / fmi2SetBoolean of the connected inputs of those types (a Boolean is
    a buffer value other than 0, an Integer the nearest whole number)."""
    groups = []
    for kind in ("Integer", "Boolean"):
        pairs = typed_in[kind]
        if not pairs:
            continue
        n = len(pairs)
        arr = np.zeros(n, dtype=np.int32)
        groups.append((calls.functions[f"fmi2Set{kind}"], f"fmi2Set{kind}", kind == "Boolean",
                       calls.refs([vr for vr, _ in pairs]), calls.count(n),
                       np.array([s for _, s in pairs], dtype=np.intp), np.zeros(n), arr,
                       calls.values(arr)))
    if not groups:
        return None
    handle, take = calls.handle, buf.take

    def set_typed(k: int, t: float, dt: float) -> None:
        for fn, fname, boolean, vr, n, src, tmp, arr, arr_c in groups:
            take(src, None, tmp, "clip")
            if boolean:
                arr[:] = tmp != 0.0
            else:
                arr[:] = np.rint(tmp)
            status = fn(handle, vr, n, arr_c)
            if status > 1:
                raise _StepFailure(index, fname, status, k)
    return set_typed


def _typed_get_action(calls: _Calls, index: int, names: list[str], variables: dict[str, Any],
                      comp: str, layout: _Layout, buf: np.ndarray) -> Any:
    """fmi2GetInteger / fmi2GetBoolean of the named outputs into their slots."""
    groups = []
    for kind in ("Integer", "Boolean"):
        chosen = [n for n in names if (variables[n].type == "Enumeration" and kind ==
                                       "Integer") or variables[n].type == kind]
        if not chosen:
            continue
        n = len(chosen)
        arr = np.zeros(n, dtype=np.int32)
        slots = np.array([layout.slot[f"{comp}.{x}"] for x in chosen], dtype=np.intp)
        groups.append((calls.functions[f"fmi2Get{kind}"], f"fmi2Get{kind}",
                       calls.refs([variables[x].valueReference for x in chosen]),
                       calls.count(n), arr,
                       calls.values(arr), slots))
    if not groups:
        return None
    handle = calls.handle

    def get_typed(k: int, t: float, dt: float) -> None:
        for fn, fname, vr, n, arr, arr_c, slots in groups:
            status = fn(handle, vr, n, arr_c)
            if status > 1:
                raise _StepFailure(index, fname, status, k)
            buf[slots] = arr
    return get_typed


def _input_conversion(maps: Any) -> tuple[np.ndarray, np.ndarray | None] | None:
    """A mapped component's role values -> FMU values: (value - offset) / gain."""
    if maps is None:
        return None
    gains, offsets = (np.array(x) for x in maps)
    shift = -offsets / gains
    return 1.0 / gains, (shift if shift.any() else None)


def _output_conversion(maps: Any) -> tuple[np.ndarray, np.ndarray | None] | None:
    """A mapped component's FMU values -> role values: value * gain + offset."""
    if maps is None:
        return None
    gains, offsets = (np.array(x) for x in maps)
    return gains, (offsets if offsets.any() else None)


class _Plan:
    """One component's part of the macro step, made once.

    Three actions, each called as `action(k, t, dt)` (None when there is nothing to do):
    `set_inputs` sets the connected inputs from the buffer, `step` steps the FMU over
    [t, t + dt], `get_outputs` reads the outputs that feed inputs or are recorded into the
    buffer; `record_out` reads the Integer and Boolean outputs that are only recorded,
    when a sample is taken (an output holds between the FMU's steps). A mapped component's
    conversions (cosim.mapping) are part of its own set and get.
    """

    ACTIONS = ("set_inputs", "step", "get_outputs")

    def __init__(self, index: int, name: str, slave: Slave, system: System, layout: _Layout,
                 buf: np.ndarray) -> None:
        comp = system.components[name]
        self.name = name
        self.index = index
        self.every = comp.step_multiple
        self.dt = comp.step_multiple * system.step
        self.slave = slave
        calls = _calls_of(slave)
        variables = comp.variables

        typed_in: dict[str, list[tuple[int, int]]] = {"Real": [], "Integer": [], "Boolean": []}
        names_in: dict[str, list[str]] = {"Real": [], "Integer": [], "Boolean": []}
        for v in comp.description.modelVariables:
            if v.causality != "input":
                continue
            driver = system.driver_of(f"{name}.{v.name}")
            if driver is None:
                continue
            kind = "Integer" if v.type == "Enumeration" else v.type
            typed_in[kind].append((v.valueReference, layout.slot[driver[1]]))
            names_in[kind].append(v.name)
        outs = layout.outputs[name]
        real_out = [n for n in outs if variables[n].type == "Real"]
        other_out = [n for n in outs if variables[n].type != "Real"]
        if slave.fmi3:
            others = [n for kind in ("Integer", "Boolean") for n in names_in[kind]]
            if others + other_out:
                raise ValueError(f"{name} ({slave.path.name}, FMI 3.0): only Float64 "
                                 f"variables can be connected or recorded, not "
                                 f"{', '.join(others + other_out)}")
        in_maps = out_maps = None
        if comp.map is not None:
            in_maps, out_maps = comp.map.arrays(names_in["Real"]), comp.map.arrays(real_out)

        real_in = typed_in["Real"]
        self.set_inputs = _set_action(
            calls, index, [vr for vr, _ in real_in],
            np.array([slot for _, slot in real_in], dtype=np.intp), buf,
            _input_conversion(in_maps), _typed_set_action(calls, index, typed_in, buf))
        self.step = _step_action(calls, index)
        # the Real outputs are one contiguous slice of the buffer (_Layout puts them first)
        lo = layout.slot[f"{name}.{real_out[0]}"] if real_out else 0
        sources = {c.source for c in system.connections}
        fed = [n for n in other_out if f"{name}.{n}" in sources]
        self.get_outputs = _get_action(
            calls, index, [variables[n].valueReference for n in real_out],
            buf[lo:lo + len(real_out)], _output_conversion(out_maps),
            _typed_get_action(calls, index, fed, variables, name, layout, buf))
        self.record_out = _typed_get_action(
            calls, index, [n for n in other_out if n not in fed], variables, name, layout,
            buf)

    def read_outputs(self, k: int) -> None:
        for action in (self.get_outputs, self.record_out):
            if action is not None:
                action(k, 0.0, 0.0)


# ---------------------------------------------------------------------------- the loop
def _schedule(plans: list[_Plan], algorithm: str,
              timers: dict[str, list[float]] | None = None) -> list[tuple[int, float, Any]]:
    """The macro step as a list of (step multiple, step size, action), in calling order.

    Gauss-Seidel: per component in the declared order, set its inputs, step it, get its
    outputs, so that each reads the newest outputs of those before it. Jacobi: every
    input from the previous macro step's outputs: all the sets, then all the steps, then
    all the gets. With `timers`, every action is wrapped in a clock (see `simulate`)."""
    entries = [(plan, j, getattr(plan, what)) for plan in plans
               for j, what in enumerate(_Plan.ACTIONS)]
    if algorithm == "jacobi":
        entries = [e for j in range(len(_Plan.ACTIONS)) for e in entries if e[1] == j]
    return [(plan.every, plan.dt, action if timers is None
             else _timed(action, timers.setdefault(plan.name, [0.0] * 8), j))
            for plan, j, action in entries if action is not None]


def _timed(action: Any, totals: list[float], j: int) -> Any:
    """`action` with its wall time added to totals[j] and its calls counted in totals[j+4]."""
    clock = _time.perf_counter

    def timed(k: int, t: float, dt: float) -> None:
        start = clock()
        try:
            action(k, t, dt)
        finally:
            totals[j] += clock() - start
            totals[j + 4] += 1
    return timed


def _loop(schedule: list[tuple[int, float, Any]], buf: np.ndarray, k0: int, k1: int, n: int,
          start: float, h: float, sig_lo: int, sig_hi: int, sig_block: np.ndarray | None,
          rec: np.ndarray, rec_index: np.ndarray, rec_every: int, row: int,
          rec_reads: list[Any] | None = None, stop: list[int] | None = None) -> int:
    """Macro steps k0 .. k1-1 (of n): the schedule's actions at t = start + k h, a
    component with step multiple m at every m-th step over m h (the last one cut at the
    stop time); then the signals' values for the next step and, every rec_every steps, a
    sample into rec[row]. Returns the next row."""
    take = buf.take
    reads = rec_reads or ()
    stop = stop or [0]
    k = k0
    try:
        for k in range(k0, k1):
            if stop[0]:
                raise _Interrupted(k)
            t = start + k * h
            for every, dt, action in schedule:
                if every != 1:
                    if k % every:
                        continue
                    if k + every > n:
                        dt = (n - k) * h
                action(k, t, dt)
            if sig_block is not None:
                buf[sig_lo:sig_hi] = sig_block[k - k0]
            if (k + 1) % rec_every == 0:
                for read in reads:
                    read(k, t, h)
                take(rec_index, None, rec[row], "clip")
                row += 1
    except (_StepFailure, _Interrupted) as failure:
        failure.row = row
        raise
    except KeyboardInterrupt:
        interrupted = _Interrupted(k)
        interrupted.row = row
        raise interrupted from None
    return row


# ---------------------------------------------------------------------------- signals
STOP_SIGNALS = tuple(getattr(signal, name) for name in ("SIGINT", "SIGTERM", "SIGHUP")
                     if hasattr(signal, name))
"""The signals that stop a run at the next step boundary instead of killing the process."""

_stop_request = [0]  # the signal number that asked to stop, 0 while none did
_handlers_depth = [0]


def _request_stop(signum: int, _frame: Any) -> None:
    # only a flag: the handler runs wherever the main thread is, FMU code included, and an
    # exception raised there would be fmi2Fatal to the FMU (pythonfmu)
    if not _stop_request[0]:
        _stop_request[0] = signum


@contextlib.contextmanager
def stop_on_signals(redeliver: bool = True) -> Iterator[list[int]]:
    """While active, SIGINT, SIGTERM and SIGHUP only ask the running simulation to stop.

    `simulate` stops at the next step boundary, frees every FMU and returns what it
    recorded with status "interrupted" (`Result.stop_signal` says which signal). Nested
    uses share one request; the previous handlers come back when the outermost ends.
    Then, with `redeliver`, a SIGTERM or SIGHUP whose previous handler was the default
    one is raised again, so that the process still ends as its sender meant, only after
    its FMUs are freed and its temporary files removed (a pool terminating its workers
    relies on that); the CLI passes False, writes the partial results and exits with
    128 + the signal itself. SIGINT is never raised again: the Result says it. Off the
    main thread (where Python cannot install handlers) nothing changes.
    """
    if threading.current_thread() is not threading.main_thread():
        yield [0]  # no handler, so nothing will ever ask this run to stop
        return
    outermost = _handlers_depth[0] == 0
    if outermost:
        _stop_request[0] = 0
        previous = {sig: signal.signal(sig, _request_stop) for sig in STOP_SIGNALS}
    _handlers_depth[0] += 1
    try:
        yield _stop_request
    finally:
        _handlers_depth[0] -= 1
        if outermost:
            for sig, handler in previous.items():
                signal.signal(sig, handler)
            received = _stop_request[0]
            if (redeliver and received and received != signal.SIGINT
                    and previous.get(received) == signal.SIG_DFL):
                signal.raise_signal(received)


def exit_status_of_signal(signum: int) -> int:
    """The shell's exit status for a process stopped by `signum`: 128 + its number."""
    return 128 + int(signum)


# ---------------------------------------------------------------------------- simulate
def _format_time(t: float) -> str:
    return f"{t:.10g}"


def simulate(system: System | str | Path, *, progress: bool | None = None,
             spool_dir: str | Path | None = None, instances: Any = None,
             in_process: bool | Iterable[str] = False,
             timings: dict[str, dict[str, float]] | None = None,
             **load_kwargs: Any) -> Result:
    """Run a system (or load one first with `load_system(system, **load_kwargs)`).

    Never raises for a failure of an FMU: the run stops, every FMU is terminated and freed,
    and the Result holds the samples up to the failure with `status` "discard at t=..." or
    "error at t=...", the failing component and its logged message. SIGINT, SIGTERM and
    SIGHUP stop it the same way at the next step boundary, with status "interrupted" (see
    `stop_on_signals`). The samples are spooled to a file in `spool_dir` (default: the
    temporary folder) in blocks, so memory does not grow with the run; the FMUs are
    extracted into one temporary folder, removed on every way out. `progress` shows a
    progress bar (default: when stderr is a terminal).

    `instances` (optional) supplies the FMU instances instead: an object with
    `acquire(name, fmu_path) -> Slave` (an instantiated slave, not yet set up) and
    `release(name, slave, reusable)`, which takes each one back at the end instead of its
    being freed (`reusable` is False after a failure). An ensemble keeps its FMUs loaded
    between runs this way (cosim/ensemble/pool.py).

    `in_process` runs components in this process instead of over FMI: True for every
    component, or the names of some. Such a component is its FMU's own pythonfmu slave
    class instantiated directly (cosim.inprocess), called by the same loop through the
    same set / step / get, with the same guards (the slave's) and the same recording: the
    same numbers as over FMI, without the FMI calls' cost. Only pythonfmu FMUs (the
    project's) can run so.

    `timings`, a dict, is filled with each component's wall time in its calls:
    `timings[name] = {"set": s, "step": s, "get": s, "record": s, "steps": n}`: seconds
    in total over the run in its sets, steps, gets and the reads of outputs that are only
    recorded (at the samples), and the steps it took. The clock around every call makes
    the run a little slower.
    """
    if instances is not None and in_process:
        raise TypeError("in_process and instances cannot be combined: the instances "
                        "come from `instances`")
    if not isinstance(system, System):
        system = load_system(system, **load_kwargs)
    elif load_kwargs:
        raise TypeError("load options apply to a system file, not to a loaded System")
    if progress is None:
        progress = sys.stderr.isatty()
    if in_process is True:
        local = set(system.order)
    else:
        local = set(in_process or ())
        unknown = sorted(local - set(system.order))
        if unknown:
            raise ValueError(f"in_process names {', '.join(unknown)}, not components of "
                             f"{system.name} ({', '.join(system.order)})")
    with stop_on_signals() as stop:
        return _simulate(system, progress, spool_dir, stop, instances, local, timings)


def _simulate(system: System, progress: bool, spool_dir: str | Path | None,
              stop: list[int], instances: Any = None, in_process: set[str] | None = None,
              timings: dict[str, dict[str, float]] | None = None) -> Result:
    n, h, start = system.n_steps, system.step, system.start_time
    rec_every = system.output_every
    layout = _Layout(system)
    buf = np.zeros(layout.size)
    for slot, value in layout.constants.items():
        buf[slot] = value
    for s in layout.constant:
        buf[layout.slot[s.name]] = s.value_at(start)
    for s in layout.varying:
        buf[layout.slot[s.name]] = s.value_at(start)
    # one block of samples in memory (at most one per macro step of a chunk, plus t=start),
    # column 0 the time, written at each flush; the blocks go to the spool file
    spool = SampleSpool(len(system.record), _CHUNK + 1, start, rec_every * h, spool_dir)
    rec = spool.values
    row = 0
    failure: _Failure | None = None
    slaves: dict[str, Slave] = {}
    plans: list[_Plan] = []
    timers: dict[str, list[float]] | None = None  # with `timings`: per component, _timed's
    clock = _time.perf_counter()
    k_reached = 0
    work = Path(tempfile.mkdtemp(prefix="supercav-run-"))
    try:
        for name in system.order:
            if stop[0]:
                raise _Interrupted(0)
            fmu_path = system.components[name].fmu
            try:
                if instances is not None:
                    slaves[name] = instances.acquire(name, fmu_path)
                    continue
                unzip = work / name
                extract(str(fmu_path), unzipdir=str(unzip))
                opener = open_python_slave if name in (in_process or ()) else open_slave
                slaves[name] = opener(fmu_path, instance_name=name, unzip_dir=unzip)
            except Exception as err:  # FMPy raises plain exceptions for a bad binary
                failure = _Failure(f"error at t={_format_time(start)}", name,
                                   f"could not instantiate {fmu_path.name}: {err}")
                break
        if failure is None:
            for index, name in enumerate(system.order):
                plans.append(_Plan(index, name, slaves[name], system, layout, buf))
            failure = _initialize(system, slaves, plans, layout, buf)
        if failure is None and stop[0]:
            raise _Interrupted(0)
        if failure is None:
            rec_index = layout.record_index
            buf.take(rec_index, None, rec[0], "clip")
            row = 1
            timers = None if timings is None else {}
            schedule = _schedule(plans, system.algorithm, timers)
            rec_reads = [p.record_out if timers is None else
                         _timed(p.record_out, timers.setdefault(p.name, [0.0] * 8), 3)
                         for p in plans if p.record_out is not None]
            bar = _progress_bar(progress, n, system.name)
            try:
                for k0 in range(0, n, _CHUNK):
                    k1 = min(n, k0 + _CHUNK)
                    block = None
                    if layout.varying:
                        times = start + np.arange(k0 + 1, k1 + 1) * h
                        block = np.column_stack([s.evaluate(times) for s in layout.varying])
                    row = _loop(schedule, buf, k0, k1, n, start, h, layout.sig_lo,
                                layout.sig_hi, block, rec, rec_index, rec_every, row,
                                rec_reads, stop)
                    spool.flush(row)
                    row = 0
                    k_reached = k1
                    if bar is not None:
                        bar.update(k1 - k0)
            finally:
                if bar is not None:
                    bar.close()
    except _StepFailure as err:
        row = err.row
        name = system.order[err.index]
        t = start + err.k * h
        label = _STATUS_LABEL.get(err.status, "error")
        message = slaves[name].last_error() or f"{err.function} returned status {err.status}"
        failure = _Failure(f"{label} at t={_format_time(t)}", name, message)
    except _Interrupted as err:
        row = err.row
        k_reached = err.k
        failure = _interrupted(stop[0], start + err.k * h)
    except BaseException:
        spool.discard()
        failure = _Failure("exception", None, "")
        raise
    finally:
        for name, slave in slaves.items():
            try:
                if instances is not None:
                    instances.release(name, slave, failure is None)
                    continue
                slave.free()
            except Exception:  # one FMU failing to free must not keep the others alive
                pass
        shutil.rmtree(work, ignore_errors=True)
    wall = _time.perf_counter() - clock
    if timings is not None:
        for name, totals in (timers or {}).items():
            timings[name] = {"set": totals[0], "step": totals[1], "get": totals[2],
                             "record": totals[3], "steps": int(totals[5])}
    spool.flush(row)
    times, values = spool.finish(system.record)
    units = {name: system.unit_of(name) for name in system.record}
    return Result(time=times, values=values, units=units,
                  status="ok" if failure is None else failure.status,
                  message="" if failure is None else failure.message,
                  failed_component=None if failure is None else failure.component,
                  name=system.name, roles=dict(system.roles),
                  metric_options=dict(system.metric_options), wall_time=wall,
                  steps=n if failure is None else (
                      k_reached if failure.status == "interrupted" else None),
                  stop_signal=(stop[0] or None) if failure is not None
                  and failure.status == "interrupted" else None)


def _interrupted(signum: int, t: float) -> _Failure:
    try:
        what = signal.Signals(signum).name if signum else "the user (KeyboardInterrupt)"
    except ValueError:
        what = f"signal {signum}"
    return _Failure("interrupted", None, f"interrupted by {what} at t={_format_time(t)} s: "
                                         "the samples up to there are kept")


def _progress_bar(enabled: bool, total: int, name: str) -> Any:
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=total, unit="step", desc=name, file=sys.stderr, mininterval=0.5,
                leave=False)


def _fmi3_functions(f: dict[str, Any]) -> tuple[Any, Any, Any]:
    """fmi3SetFloat64, fmi3DoStep and fmi3GetFloat64 with the FMI 2.0 calls' arguments,
    for the loop's (handle, vr, n, values) and (handle, t, h, no_prior)."""
    set64, step3, get64 = f["fmi3SetFloat64"], f["fmi3DoStep"], f["fmi3GetFloat64"]
    event, terminate, early = ctypes.c_bool(), ctypes.c_bool(), ctypes.c_bool()
    last = ctypes.c_double()
    refs = (ctypes.byref(event), ctypes.byref(terminate), ctypes.byref(early),
            ctypes.byref(last))

    def set_real(handle: Any, vr: Any, n: int, values: Any) -> int:
        return set64(handle, vr, n, values, n)

    def do_step(handle: Any, t: float, h: float, no_prior: int) -> int:
        return step3(handle, t, h, bool(no_prior), *refs)

    def get_real(handle: Any, vr: Any, n: int, values: Any) -> int:
        return get64(handle, vr, n, values, n)
    return set_real, do_step, get_real


def _fmu_values(comp: Any, values: dict[str, Any]) -> dict[str, Any]:
    """Values by role name -> by the FMU's own names, in its units (a mapped component)."""
    if comp.map is None:
        return values
    return dict(comp.map.to_fmu(name, value) for name, value in values.items())


INIT_SWEEPS = 8
"""Most Gauss-Seidel sweeps over the components in initialisation mode."""


def _initialize(system: System, slaves: dict[str, Slave], plans: list[_Plan],
                layout: _Layout, buf: np.ndarray) -> _Failure | None:
    """Initialise every FMU with the others' initial outputs, loops included.

    All FMUs enter initialisation mode with their parameters and input start values; then
    sweeps in the declared order set each FMU's connected inputs from the current outputs
    (read in initialisation mode, where FMI 2.0 allows them as initial unknowns) until no
    output changes, so that, say, the Cavity builds its initial cavity where the Vehicle's
    cavitator really is. An FMU whose outputs are not available before initialisation ends
    simply passes its start values on. Then every FMU leaves initialisation mode.
    """
    start = system.start_time
    t_label = f"error at t={_format_time(start)}"

    def failed(name: str, err: Exception | None = None) -> _Failure | None:
        slave = slaves[name]
        bad = [text for status, text in slave.messages if status in ("error", "fatal")]
        if err is None and not bad:
            return None
        return _Failure(t_label, name, (bad[-1] if bad else "") or slave.last_error()
                        or str(err))

    inputs: dict[str, list[tuple[str, str, str]]] = {}
    for plan in plans:
        name = plan.name
        comp = system.components[name]
        slave = slaves[name]
        values = dict(comp.parameters)
        inputs[name] = []
        for v in comp.description.modelVariables:
            if v.causality != "input":
                continue
            driver = system.driver_of(f"{name}.{v.name}")
            if driver is not None:
                inputs[name].append((v.name, v.type, driver[1]))
            elif v.name not in values and start_value(v) is not None:
                values[v.name] = start_value(v)
        try:
            begin_initialization(slave, start, system.stop_time)
            if values:
                slave.set(_fmu_values(comp, values))
        except FMICallException as err:
            return failed(name, err)
        if (failure := failed(name)) is not None:
            return failure

    # the first outputs come from each FMU's own start values, so that no FMU is handed the
    # zeros of a buffer that nobody has written yet
    for plan in plans:
        try:
            plan.read_outputs(0)
        except _StepFailure as err:
            return failed(plan.name, err)
        # an FMU that knows it cannot initialise (a parameter out of its range) says so
        # when its outputs are first read: it, not the FMU it feeds, is the one to blame
        if (failure := failed(plan.name)) is not None:
            return failure
    previous = buf.copy()
    for _ in range(INIT_SWEEPS):
        for plan in plans:
            name = plan.name
            try:
                slaves[name].set(_fmu_values(system.components[name], {
                    var: _as_type(kind, buf[layout.slot[source]])
                    for var, kind, source in inputs[name]}))
                plan.read_outputs(0)
            except (FMICallException, _StepFailure) as err:
                return failed(name, err)
            if (failure := failed(name)) is not None:
                return failure
        if np.array_equal(buf, previous, equal_nan=True):
            break
        previous = buf.copy()

    for plan in plans:
        name = plan.name
        try:
            slaves[name].fmu.exitInitializationMode()
            plan.read_outputs(0)
        except (FMICallException, _StepFailure) as err:
            return failed(name, err)
        if (failure := failed(name)) is not None:
            return failure
    return None
