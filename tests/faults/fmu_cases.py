"""FMU-level fault cases: each runs alone in a child process (`python -m tests.faults.fmu_cases
CASE FMU_DIR`) through FMPy, the way a host calls an FMU.

A case does something a host should not do (or something an attacker would) and prints one
line `RESULT name {json}` with what came back: the statuses of the calls, the messages the FMU
logged, and whether the values it returned are the right ones or clearly marked as no
value (NaN). Then the child frees the FMU and exits normally, so that a crash at exit (a
double release in pythonfmu, say) is seen by the harness as a crash of the host.
"""

from __future__ import annotations

import json
import math
import os
import signal
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from fmpy.fmi1 import FMICallException

from cosim.slave import Slave, initialize, open_slave

CASES: dict[str, Callable[[Path], dict[str, Any]]] = {}


def case(fn: Callable[[Path], dict[str, Any]]) -> Callable[[Path], dict[str, Any]]:
    CASES[fn.__name__.removeprefix("case_")] = fn
    return fn


ALONE = {"ctrl_c_during_steps"}
"""Cases that need a process of their own (this one signals its process)."""


class Calls:
    """Calls on one slave with their statuses kept (an FMICallException is a status)."""

    def __init__(self, slave: Slave) -> None:
        self.slave = slave
        self.statuses: list[int] = []

    def __call__(self, fn: Callable[..., Any], *args: Any) -> Any:
        try:
            value = fn(*args)
        except FMICallException as err:
            self.statuses.append(err.status)
            return None
        self.statuses.append(0)
        return value


def _report(slave: Slave, calls: Calls, *, values_ok: bool, expect: str,
            refusal: bool = True) -> dict[str, Any]:
    return {"statuses": calls.statuses, "messages": [list(m) for m in slave.messages],
            "values_ok": values_ok, "expect": expect, "refusal": refusal}


def _open(fmu_dir: Path, name: str) -> tuple[Slave, Calls]:
    slave = open_slave(fmu_dir / f"{name}.fmu")
    return slave, Calls(slave)


def _started(fmu_dir: Path, name: str, values: dict[str, Any] | None = None
             ) -> tuple[Slave, Calls]:
    slave, calls = _open(fmu_dir, name)
    initialize(slave, values=values)
    return slave, calls


# ------------------------------------------------------------------- serialized states
def _deserialize_and_set(slave: Slave, calls: Calls, blob: bytes) -> None:
    state = calls(slave.fmu.deSerializeFMUstate, blob)
    if state is not None:
        calls(slave.fmu.setFMUstate, state)
        calls(slave.fmu.freeFMUstate, state)


def _after_refused_state(slave: Slave, calls: Calls, x_before: float) -> bool:
    """A refused state leaves the values as they were, and the next step fails (the
    importer believes the state was set)."""
    unchanged = slave.get("x") == x_before
    calls(slave.fmu.doStep, 0.1, 0.1)
    return unchanged and calls.statuses[-1] >= 2


@case
def case_deserialize_deeply_nested_json(fmu_dir: Path) -> dict[str, Any]:
    slave, calls = _started(fmu_dir, "TestIntegrator", {"x0": 1.0})
    try:
        _deserialize_and_set(slave, calls, b"[" * 200_000 + b"]" * 200_000)
        ok = _after_refused_state(slave, calls, 1.0)
        return _report(slave, calls, values_ok=ok, expect="not one this FMU wrote")
    finally:
        slave.free()


@case
def case_deserialize_deeply_nested_object(fmu_dir: Path) -> dict[str, Any]:
    slave, calls = _started(fmu_dir, "TestIntegrator", {"x0": 1.0})
    try:
        _deserialize_and_set(slave, calls, b'{"a":' * 100_000 + b"1" + b"}" * 100_000)
        ok = _after_refused_state(slave, calls, 1.0)
        return _report(slave, calls, values_ok=ok, expect="not one this FMU wrote")
    finally:
        slave.free()


@case
def case_deserialize_random_bytes(fmu_dir: Path) -> dict[str, Any]:
    slave, calls = _started(fmu_dir, "TestIntegrator", {"x0": 1.0})
    try:
        _deserialize_and_set(slave, calls, bytes(range(256)) * 50)
        ok = _after_refused_state(slave, calls, 1.0)
        return _report(slave, calls, values_ok=ok, expect="not one this FMU wrote")
    finally:
        slave.free()


@case
def case_deserialize_a_json_list(fmu_dir: Path) -> dict[str, Any]:
    slave, calls = _started(fmu_dir, "TestIntegrator", {"x0": 1.0})
    try:
        _deserialize_and_set(slave, calls, b"[1, 2, 3]")
        ok = _after_refused_state(slave, calls, 1.0)
        return _report(slave, calls, values_ok=ok, expect="refused a state")
    finally:
        slave.free()


def _crafted(slave: Slave, calls: Calls, edit: Callable[[dict[str, Any]], None]) -> None:
    """Serialize the slave's own state, edit it, and set it back."""
    state = slave.fmu.getFMUstate()
    blob = json.loads(slave.fmu.serializeFMUstate(state))
    slave.fmu.freeFMUstate(state)
    edit(blob)
    _deserialize_and_set(slave, calls, json.dumps(blob).encode())


@case
def case_state_with_a_datetime_model_array(fmu_dir: Path) -> dict[str, Any]:
    slave, calls = _started(fmu_dir, "TestIntegrator", {"x0": 1.0})
    try:
        def edit(blob: dict[str, Any]) -> None:
            blob["model"]["x"]["dtype"] = "<M8[s]"
        _crafted(slave, calls, edit)
        ok = _after_refused_state(slave, calls, 1.0)
        return _report(slave, calls, values_ok=ok, expect="dtype")
    finally:
        slave.free()


@case
def case_state_with_a_wrong_model_shape(fmu_dir: Path) -> dict[str, Any]:
    slave, calls = _started(fmu_dir, "TestIntegrator", {"x0": 1.0})
    try:
        def edit(blob: dict[str, Any]) -> None:
            import base64
            blob["model"]["x"] = {"__ndarray__": base64.b64encode(bytes(24)).decode(),
                                  "dtype": "<f8", "shape": [3]}
        _crafted(slave, calls, edit)
        ok = _after_refused_state(slave, calls, 1.0)
        return _report(slave, calls, values_ok=ok, expect="model state")
    finally:
        slave.free()


@case
def case_state_with_too_few_reals(fmu_dir: Path) -> dict[str, Any]:
    slave, calls = _started(fmu_dir, "TestIntegrator", {"x0": 1.0})
    try:
        def edit(blob: dict[str, Any]) -> None:
            import base64
            blob["real"] = {"__ndarray__": base64.b64encode(bytes(8)).decode(),
                            "dtype": "<f8", "shape": [1]}
        _crafted(slave, calls, edit)
        ok = _after_refused_state(slave, calls, 1.0)
        return _report(slave, calls, values_ok=ok, expect="Real values")
    finally:
        slave.free()


def _wrong_type_state(fmu_dir: Path, name: str, variable: str, wrong: Any
                      ) -> dict[str, Any]:
    slave, calls = _started(fmu_dir, name)
    try:
        vr = slave.vr[variable]
        before = slave.get(variable)

        def edit(blob: dict[str, Any]) -> None:
            blob["other"][str(vr)] = wrong
        _crafted(slave, calls, edit)
        unchanged = slave.get(variable) == before
        calls(slave.fmu.doStep, 0.0, 1e-3)
        ok = unchanged and calls.statuses[-1] >= 2
        return _report(slave, calls, values_ok=ok, expect="is not of type")
    finally:
        slave.free()


@case
def case_state_with_a_string_for_an_integer(fmu_dir: Path) -> dict[str, Any]:
    return _wrong_type_state(fmu_dir, "Cavity", "cavity.regime", "three")


@case
def case_state_with_an_integer_for_a_boolean(fmu_dir: Path) -> dict[str, Any]:
    return _wrong_type_state(fmu_dir, "Cavity", "cavity.collapsed", 7)


@case
def case_state_with_a_float_for_a_string(fmu_dir: Path) -> dict[str, Any]:
    return _wrong_type_state(fmu_dir, "Vehicle", "planing_law", 1.5)


# ---------------------------------------------------------------- value references
def _nan_all(values: list[float] | None) -> bool:
    return values is not None and all(math.isnan(v) for v in values)


@case
def case_get_real_unknown_reference(fmu_dir: Path) -> dict[str, Any]:
    slave, calls = _started(fmu_dir, "PitchADRC")
    try:
        values = calls(slave.fmu.getReal, [10**6])
        return _report(slave, calls, values_ok=_nan_all(values), expect="1000000")
    finally:
        slave.free()


@case
def case_get_real_reference_2_32_minus_1(fmu_dir: Path) -> dict[str, Any]:
    slave, calls = _started(fmu_dir, "PitchADRC")
    try:
        values = calls(slave.fmu.getReal, [2**32 - 1])
        return _report(slave, calls, values_ok=_nan_all(values), expect="4294967295")
    finally:
        slave.free()


@case
def case_get_real_mixed_good_and_unknown(fmu_dir: Path) -> dict[str, Any]:
    slave, calls = _started(fmu_dir, "TestIntegrator", {"x0": 2.5})
    try:
        values = calls(slave.fmu.getReal, [slave.vr["x"], 77])
        ok = values is not None and values[0] == 2.5 and math.isnan(values[1])
        # the refused list must not become the cached fast path
        again = calls(slave.fmu.getReal, [slave.vr["x"], 77])
        ok = ok and again is not None and math.isnan(again[1])
        return _report(slave, calls, values_ok=ok, expect="77")
    finally:
        slave.free()


@case
def case_set_real_unknown_reference(fmu_dir: Path) -> dict[str, Any]:
    slave, calls = _started(fmu_dir, "TestIntegrator", {"x0": 1.0})
    try:
        calls(slave.fmu.setReal, [10**6], [3.0])
        ok = slave.get("x") == 1.0
        return _report(slave, calls, values_ok=ok, expect="1000000")
    finally:
        slave.free()


@case
def case_get_integer_of_a_real(fmu_dir: Path) -> dict[str, Any]:
    slave, calls = _started(fmu_dir, "TestIntegrator")
    try:
        values = calls(slave.fmu.getInteger, [slave.vr["x"]])
        return _report(slave, calls, values_ok=values == [0], expect="is Real, not Integer")
    finally:
        slave.free()


@case
def case_set_boolean_unknown_reference(fmu_dir: Path) -> dict[str, Any]:
    slave, calls = _started(fmu_dir, "TestIntegrator")
    try:
        calls(slave.fmu.setBoolean, [4242], [True])
        return _report(slave, calls, values_ok=True, expect="4242")
    finally:
        slave.free()


@case
def case_get_string_unknown_reference(fmu_dir: Path) -> dict[str, Any]:
    slave, calls = _started(fmu_dir, "TestIntegrator")
    try:
        values = calls(slave.fmu.getString, [999])
        return _report(slave, calls, values_ok=values in ([""], [b""]), expect="999")
    finally:
        slave.free()


# ---------------------------------------------------------------------- state machine
@case
def case_do_step_after_terminate(fmu_dir: Path) -> dict[str, Any]:
    slave, calls = _started(fmu_dir, "TestIntegrator", {"x0": 1.0})
    try:
        slave.set({"u": 1.0})
        slave.fmu.terminate()
        calls(slave.fmu.doStep, 0.0, 0.5)
        ok = slave.get("x") == 1.0 and calls.statuses[-1] >= 2
        return _report(slave, calls, values_ok=ok, expect="fmi2DoStep is not permitted in "
                                                          "state terminated")
    finally:
        slave.free(terminate=False)


@case
def case_do_step_before_initialisation(fmu_dir: Path) -> dict[str, Any]:
    slave, calls = _open(fmu_dir, "TestIntegrator")
    try:
        calls(slave.fmu.doStep, 0.0, 0.5)
        return _report(slave, calls, values_ok=calls.statuses[-1] >= 2,
                       expect="fmi2DoStep is not permitted in state instantiated")
    finally:
        slave.free(terminate=False)


@case
def case_do_step_in_initialization_mode(fmu_dir: Path) -> dict[str, Any]:
    slave, calls = _open(fmu_dir, "TestIntegrator")
    try:
        slave.fmu.setupExperiment(startTime=0.0)
        slave.fmu.enterInitializationMode()
        calls(slave.fmu.doStep, 0.0, 0.5)
        return _report(slave, calls, values_ok=calls.statuses[-1] >= 2,
                       expect="fmi2DoStep is not permitted in state initialization mode")
    finally:
        slave.free(terminate=False)


@case
def case_exit_initialization_without_enter(fmu_dir: Path) -> dict[str, Any]:
    slave, calls = _open(fmu_dir, "TestIntegrator")
    try:
        calls(slave.fmu.exitInitializationMode)
        calls(slave.fmu.doStep, 0.0, 0.5)  # still not initialised: refused too
        return _report(slave, calls, values_ok=calls.statuses[-1] >= 2,
                       expect="fmi2ExitInitializationMode is not permitted")
    finally:
        slave.free(terminate=False)


@case
def case_enter_initialization_twice(fmu_dir: Path) -> dict[str, Any]:
    slave, calls = _open(fmu_dir, "TestIntegrator")
    try:
        slave.fmu.setupExperiment(startTime=0.0)
        slave.fmu.enterInitializationMode()
        calls(slave.fmu.enterInitializationMode)
        slave.fmu.exitInitializationMode()
        calls(slave.fmu.doStep, 0.0, 0.5)
        ok = calls.statuses[-1] == 0  # the refused call changed nothing
        return _report(slave, calls, values_ok=ok,
                       expect="fmi2EnterInitializationMode is not permitted")
    finally:
        slave.free()


@case
def case_setup_experiment_after_initialisation(fmu_dir: Path) -> dict[str, Any]:
    slave, calls = _started(fmu_dir, "TestIntegrator")
    try:
        calls(slave.fmu.setupExperiment, None, 5.0)
        return _report(slave, calls, values_ok=True,
                       expect="fmi2SetupExperiment is not permitted")
    finally:
        slave.free()


@case
def case_set_real_after_terminate(fmu_dir: Path) -> dict[str, Any]:
    slave, calls = _started(fmu_dir, "TestIntegrator", {"x0": 1.0})
    try:
        slave.set({"u": 1.0})
        slave.fmu.getReal([slave.vr["u"]])
        slave.fmu.terminate()
        calls(slave.fmu.setReal, [slave.vr["u"]], [5.0])
        ok = slave.get("u") == 1.0
        return _report(slave, calls, values_ok=ok,
                       expect="fmi2SetReal is not permitted in state terminated")
    finally:
        slave.free(terminate=False)


@case
def case_get_real_before_initialisation(fmu_dir: Path) -> dict[str, Any]:
    slave, calls = _open(fmu_dir, "TestIntegrator")
    try:
        values = calls(slave.fmu.getReal, [slave.vr["x"]])
        return _report(slave, calls, values_ok=_nan_all(values),
                       expect="fmi2GetReal is not permitted in state instantiated")
    finally:
        slave.free(terminate=False)


@case
def case_fixed_parameter_after_initialisation(fmu_dir: Path) -> dict[str, Any]:
    slave, calls = _started(fmu_dir, "TestIntegrator", {"x0": 1.0})
    try:
        calls(slave.fmu.setReal, [slave.vr["x0"]], [9.0])
        return _report(slave, calls, values_ok=slave.get("x0") == 1.0, expect="refused to set")
    finally:
        slave.free()


# ------------------------------------------------------------------------- steps
def _huge_step(fmu_dir: Path, name: str) -> dict[str, Any]:
    slave, calls = _started(fmu_dir, name)
    try:
        clock = time.perf_counter()
        calls(slave.fmu.doStep, 0.0, 1e6)
        quick = time.perf_counter() - clock < 5.0
        ok = quick and calls.statuses[-1] == 2
        calls(slave.fmu.doStep, 0.0, 1e-3)  # a discard leaves the FMU usable
        ok = ok and calls.statuses[-1] == 0
        return _report(slave, calls, values_ok=ok, expect="internal steps")
    finally:
        slave.free()


@case
def case_huge_step_cavity(fmu_dir: Path) -> dict[str, Any]:
    return _huge_step(fmu_dir, "Cavity")


@case
def case_huge_step_vehicle(fmu_dir: Path) -> dict[str, Any]:
    return _huge_step(fmu_dir, "Vehicle")


@case
def case_negative_step(fmu_dir: Path) -> dict[str, Any]:
    slave, calls = _started(fmu_dir, "TestIntegrator")
    try:
        calls(slave.fmu.doStep, 0.0, -1.0)
        return _report(slave, calls, values_ok=calls.statuses[-1] == 2,
                       expect="step size must be positive")
    finally:
        slave.free()


@case
def case_nan_input(fmu_dir: Path) -> dict[str, Any]:
    slave, calls = _started(fmu_dir, "TestIntegrator", {"x0": 1.0})
    try:
        slave.set({"u": math.nan})
        calls(slave.fmu.doStep, 0.0, 0.5)
        ok = calls.statuses[-1] == 2 and slave.get("x") == 1.0
        return _report(slave, calls, values_ok=ok, expect="input u = nan")
    finally:
        slave.free()


@case
def case_ctrl_c_during_steps(fmu_dir: Path) -> dict[str, Any]:
    """SIGINT with Python's default handler while the host steps the Cavity: the
    KeyboardInterrupt lands in the FMU's Python code or in the host's; either way it must
    not become fmi2Fatal."""
    slave, calls = _started(fmu_dir, "Cavity")
    interrupted_in_host = False
    try:
        threading.Timer(0.5, os.kill, (os.getpid(), signal.SIGINT)).start()
        deadline = time.perf_counter() + 10.0
        t = 0.0
        try:
            while time.perf_counter() < deadline:
                calls(slave.fmu.doStep, t, 1e-3)
                if calls.statuses[-1] != 0:
                    break
                t += 1e-3
        except KeyboardInterrupt:
            interrupted_in_host = True
        stopped = interrupted_in_host or calls.statuses[-1] == 2
        steps = len(calls.statuses)
        # the statuses of the last few steps are what matters
        calls.statuses = calls.statuses[-3:]
        report = _report(slave, calls, values_ok=stopped,
                         expect="" if interrupted_in_host else "interrupted")
        report["refusal"] = not interrupted_in_host
        report["note"] = (f"KeyboardInterrupt in the host after {steps} steps"
                          if interrupted_in_host else f"discarded at step {steps}")
        return report
    finally:
        slave.free()


def main() -> None:
    """Run the comma-separated cases of argv[1], one RESULT line each, then exit normally
    (the interpreter's teardown runs, where double releases crash)."""
    names, fmu_dir = sys.argv[1].split(","), Path(sys.argv[2])
    for name in names:
        result = CASES[name](fmu_dir)
        print(f"RESULT {name} " + json.dumps(result), flush=True)


if __name__ == "__main__":
    main()
