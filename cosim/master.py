"""The co-simulation master: fixed-step Gauss-Seidel or Jacobi over FMI 2.0 slaves.

All values that move between FMUs live in one flat float64 buffer: every needed output of
every component, every signal, and the constant inputs that are recorded have a slot. Per
component the plan holds, built once: the input value references, the buffer slots they
come from (one `ndarray.take` gathers them into a ctypes-shared array), and the output value
references with a ctypes array that *is* the component's slice of the buffer, so that
`fmi2GetReal` writes straight into it. The macro step then makes one set, one step and one
get per FMU, through FMPy's ctypes functions with arrays prepared once: no dictionaries, no
allocation, no Python-level FMI wrappers in the loop. Integer and Boolean outputs that feed
no input are read only when a sample is recorded (an output holds between its FMU's steps).

Time is `start + k*h` at every macro step, never an accumulated sum. A component with step
multiple m steps at every m-th macro step, over m*h (the last one cut at the stop time).
Gauss-Seidel steps the components in the declared order, each reading the newest outputs;
Jacobi sets every input from the previous macro step's outputs, then steps all, then reads
all.
"""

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
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from fmpy import extract
from fmpy.fmi1 import FMICallException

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


class _Plan:
    """Everything the loop needs for one component, in a tuple the loop unpacks."""

    def __init__(self, index: int, name: str, slave: Slave, system: System, layout: _Layout,
                 buf: np.ndarray) -> None:
        comp = system.components[name]
        fmu = slave.fmu
        f = fmu._functions  # FMPy's ctypes functions, argtypes set; status checked here
        self.name = name
        self.index = index
        self.handle = fmu.component
        self.every = comp.step_multiple
        self.dt = comp.step_multiple * system.step
        self.slave = slave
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
        real_in = typed_in["Real"]
        real_in_names = names_in["Real"]
        self.n_in = len(real_in)
        self.in_vr = (ctypes.c_uint * self.n_in)(*[vr for vr, _ in real_in])
        self.in_np = np.zeros(self.n_in)
        self.in_c = ((ctypes.c_double * self.n_in).from_buffer(self.in_np)
                     if self.n_in else None)
        self.src = np.array([slot for _, slot in real_in], dtype=np.intp)

        outs = layout.outputs[name]
        real_out = [n for n in outs if variables[n].type == "Real"]
        self.n_out = len(real_out)
        self.out_vr = (ctypes.c_uint * self.n_out)(
            *[variables[n].valueReference for n in real_out])
        lo = layout.slot[f"{name}.{real_out[0]}"] if real_out else 0
        self.out_c = ((ctypes.c_double * self.n_out).from_buffer(buf, lo * 8)
                      if self.n_out else None)

        if slave.fmi3:
            self.set_real, self.do_step, self.get_real = _fmi3_functions(f)
            others = [n for kind in ("Integer", "Boolean") for n in names_in[kind]]
            others += [n for n in outs if variables[n].type != "Real"]
            if others:
                raise ValueError(f"{name} ({slave.path.name}, FMI 3.0): only Float64 "
                                 f"variables can be connected or recorded, not "
                                 f"{', '.join(others)}")
        else:
            self.set_real, self.do_step, self.get_real = (
                f["fmi2SetReal"], f["fmi2DoStep"], f["fmi2GetReal"])
        self.extra_in = self._extra_in(typed_in, f, buf, index)
        # Integer and Boolean outputs: those that feed an input are read at every step, those
        # only recorded when a sample is taken (an output holds between the FMU's steps)
        sources = {c.source for c in system.connections}
        other_out = [n for n in outs if variables[n].type != "Real"]
        self.extra_out = self._extra_out([n for n in other_out if f"{name}.{n}" in sources],
                                         variables, name, layout, f, buf, index)
        self.record_out = self._extra_out(
            [n for n in other_out if f"{name}.{n}" not in sources], variables, name, layout,
            f, buf, index)
        # a mapped component's conversions (cosim.mapping): only its own set and get pay
        # for them, through the extra_in / extra_out hooks; the loop is unchanged
        self.loop_n_in, self.loop_n_out = self.n_in, self.n_out
        if comp.map is not None:
            self._convert(comp.map.arrays(real_in_names), comp.map.arrays(real_out), buf, lo)

    def _convert(self, in_maps: Any, out_maps: Any, buf: np.ndarray, lo: int) -> None:
        handle, index = self.handle, self.index
        if in_maps is not None and self.n_in:
            gains, offsets = (np.array(x) for x in in_maps)
            # FMU value = (role value - offset) / gain
            scale, shift = 1.0 / gains, -offsets / gains
            take, src, in_np, in_c = buf.take, self.src, self.in_np, self.in_c
            set_real, in_vr, n_in, extra = self.set_real, self.in_vr, self.n_in, self.extra_in
            multiply, add, shifted = np.multiply, np.add, bool(shift.any())

            def extra_in(k: int) -> None:
                take(src, None, in_np, "clip")
                multiply(in_np, scale, in_np)
                if shifted:
                    add(in_np, shift, in_np)
                status = set_real(handle, in_vr, n_in, in_c)
                if status > 1:
                    raise _StepFailure(index, "fmi2SetReal", status, k)
                if extra is not None:
                    extra(k)
            self.extra_in, self.loop_n_in = extra_in, 0
        if out_maps is not None and self.n_out:
            gains, offsets = (np.array(x) for x in out_maps)
            view = buf[lo:lo + self.n_out]
            get_real, out_vr, n_out, out_c = self.get_real, self.out_vr, self.n_out, self.out_c
            extra_o = self.extra_out
            multiply, add, shifted = np.multiply, np.add, bool(offsets.any())

            def extra_out(k: int) -> None:
                status = get_real(handle, out_vr, n_out, out_c)
                if status > 1:
                    raise _StepFailure(index, "fmi2GetReal", status, k)
                multiply(view, gains, view)
                if shifted:
                    add(view, offsets, view)
                if extra_o is not None:
                    extra_o(k)
            self.extra_out, self.loop_n_out = extra_out, 0

    def _extra_in(self, typed_in: dict[str, list[tuple[int, int]]], f: dict[str, Any],
                  buf: np.ndarray, index: int) -> Any:
        groups = []
        for kind in ("Integer", "Boolean"):
            pairs = typed_in[kind]
            if not pairs:
                continue
            n = len(pairs)
            arr = np.zeros(n, dtype=np.int32)
            groups.append((f[f"fmi2Set{kind}"], f"fmi2Set{kind}", kind == "Boolean",
                           (ctypes.c_uint * n)(*[vr for vr, _ in pairs]), n,
                           np.array([s for _, s in pairs], dtype=np.intp), np.zeros(n), arr,
                           (ctypes.c_int * n).from_buffer(arr)))
        if not groups:
            return None
        handle, take = self.handle, buf.take

        def extra_in(k: int) -> None:
            for fn, fname, boolean, vr, n, src, tmp, arr, arr_c in groups:
                take(src, None, tmp, "clip")
                if boolean:
                    arr[:] = tmp != 0.0
                else:
                    arr[:] = np.rint(tmp)
                status = fn(handle, vr, n, arr_c)
                if status > 1:
                    raise _StepFailure(index, fname, status, k)
        return extra_in

    def _extra_out(self, names: list[str], variables: dict[str, Any], comp: str,
                   layout: _Layout, f: dict[str, Any], buf: np.ndarray, index: int) -> Any:
        groups = []
        for kind in ("Integer", "Boolean"):
            chosen = [n for n in names if (variables[n].type == "Enumeration" and kind ==
                                           "Integer") or variables[n].type == kind]
            if not chosen:
                continue
            n = len(chosen)
            arr = np.zeros(n, dtype=np.int32)
            slots = np.array([layout.slot[f"{comp}.{x}"] for x in chosen], dtype=np.intp)
            groups.append((f[f"fmi2Get{kind}"], f"fmi2Get{kind}",
                           (ctypes.c_uint * n)(*[variables[x].valueReference for x in chosen]),
                           n, arr, (ctypes.c_int * n).from_buffer(arr), slots))
        if not groups:
            return None
        handle = self.handle

        def extra_out(k: int) -> None:
            for fn, fname, vr, n, arr, arr_c, slots in groups:
                status = fn(handle, vr, n, arr_c)
                if status > 1:
                    raise _StepFailure(index, fname, status, k)
                buf[slots] = arr
        return extra_out

    def row(self) -> tuple:
        return (self.index, self.every, self.dt, self.handle, self.set_real, self.do_step,
                self.get_real, self.src, self.in_np, self.in_vr, self.loop_n_in, self.in_c,
                self.out_vr, self.loop_n_out, self.out_c, self.extra_in, self.extra_out)

    def read_outputs(self, k: int) -> None:
        if self.loop_n_out:
            status = self.get_real(self.handle, self.out_vr, self.n_out, self.out_c)
            if status > 1:
                raise _StepFailure(self.index, "fmi2GetReal", status, k)
        if self.extra_out is not None:
            self.extra_out(k)
        if self.record_out is not None:
            self.record_out(k)


# ---------------------------------------------------------------------------- loops
def _loop_gauss_seidel(rows: list[tuple], buf: np.ndarray, k0: int, k1: int, n: int,
                       start: float, h: float, sig_lo: int, sig_hi: int,
                       sig_block: np.ndarray | None, rec: np.ndarray, rec_index: np.ndarray,
                       rec_every: int, row: int, rec_reads: list[Any] | None = None,
                       stop: list[int] | None = None) -> int:
    take = buf.take
    reads = rec_reads or ()
    stop = stop or [0]
    k = k0
    try:
        for k in range(k0, k1):
            if stop[0]:
                raise _Interrupted(k)
            t = start + k * h
            for (ci, every, dt, handle, set_real, do_step, get_real, src, in_np, in_vr,
                 n_in, in_c, out_vr, n_out, out_c, extra_in, extra_out) in rows:
                if every != 1:
                    if k % every:
                        continue
                    if k + every > n:
                        dt = (n - k) * h
                if n_in:
                    take(src, None, in_np, "clip")
                    status = set_real(handle, in_vr, n_in, in_c)
                    if status > 1:
                        raise _StepFailure(ci, "fmi2SetReal", status, k)
                if extra_in is not None:
                    extra_in(k)
                status = do_step(handle, t, dt, 1)
                if status > 1:
                    raise _StepFailure(ci, "fmi2DoStep", status, k)
                if n_out:
                    status = get_real(handle, out_vr, n_out, out_c)
                    if status > 1:
                        raise _StepFailure(ci, "fmi2GetReal", status, k)
                if extra_out is not None:
                    extra_out(k)
            if sig_block is not None:
                buf[sig_lo:sig_hi] = sig_block[k - k0]
            if (k + 1) % rec_every == 0:
                for read in reads:
                    read(k)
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


def _loop_jacobi(rows: list[tuple], buf: np.ndarray, k0: int, k1: int, n: int,
                 start: float, h: float, sig_lo: int, sig_hi: int,
                 sig_block: np.ndarray | None, rec: np.ndarray, rec_index: np.ndarray,
                 rec_every: int, row: int, rec_reads: list[Any] | None = None,
                 stop: list[int] | None = None) -> int:
    take = buf.take
    reads = rec_reads or ()
    stop = stop or [0]
    k = k0
    try:
        for k in range(k0, k1):
            if stop[0]:
                raise _Interrupted(k)
            t = start + k * h
            # every input from the previous macro step's outputs: set all before any get
            for (ci, every, _dt, handle, set_real, _ds, _gr, src, in_np, in_vr, n_in, in_c,
                 _ov, _no, _oc, extra_in, _xo) in rows:
                if every != 1 and k % every:
                    continue
                if n_in:
                    take(src, None, in_np, "clip")
                    status = set_real(handle, in_vr, n_in, in_c)
                    if status > 1:
                        raise _StepFailure(ci, "fmi2SetReal", status, k)
                if extra_in is not None:
                    extra_in(k)
            for (ci, every, dt, handle, _sr, do_step, _gr, _s, _i, _v, _n, _c, _ov, _no, _oc,
                 _xi, _xo) in rows:
                if every != 1:
                    if k % every:
                        continue
                    if k + every > n:
                        dt = (n - k) * h
                status = do_step(handle, t, dt, 1)
                if status > 1:
                    raise _StepFailure(ci, "fmi2DoStep", status, k)
            for (ci, every, _dt, handle, _sr, _ds, get_real, _s, _i, _v, _n, _c, out_vr,
                 n_out, out_c, _xi, extra_out) in rows:
                if every != 1 and k % every:
                    continue
                if n_out:
                    status = get_real(handle, out_vr, n_out, out_c)
                    if status > 1:
                        raise _StepFailure(ci, "fmi2GetReal", status, k)
                if extra_out is not None:
                    extra_out(k)
            if sig_block is not None:
                buf[sig_lo:sig_hi] = sig_block[k - k0]
            if (k + 1) % rec_every == 0:
                for read in reads:
                    read(k)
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
    """
    if not isinstance(system, System):
        system = load_system(system, **load_kwargs)
    elif load_kwargs:
        raise TypeError("load options apply to a system file, not to a loaded System")
    if progress is None:
        progress = sys.stderr.isatty()
    with stop_on_signals() as stop:
        return _simulate(system, progress, spool_dir, stop, instances)


def _simulate(system: System, progress: bool, spool_dir: str | Path | None,
              stop: list[int], instances: Any = None) -> Result:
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
                slaves[name] = open_slave(fmu_path, instance_name=name, unzip_dir=unzip)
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
            rows = [p.row() for p in plans]
            rec_reads = [p.record_out for p in plans if p.record_out is not None]
            loop = _loop_jacobi if system.algorithm == "jacobi" else _loop_gauss_seidel
            bar = _progress_bar(progress, n, system.name)
            try:
                for k0 in range(0, n, _CHUNK):
                    k1 = min(n, k0 + _CHUNK)
                    block = None
                    if layout.varying:
                        times = start + np.arange(k0 + 1, k1 + 1) * h
                        block = np.column_stack([s.evaluate(times) for s in layout.varying])
                    row = loop(rows, buf, k0, k1, n, start, h, layout.sig_lo, layout.sig_hi,
                               block, rec, rec_index, rec_every, row, rec_reads, stop)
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
