"""The FMU base through real FMUs: description, input checks, parameters, state."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import pytest
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu

from cosim.slave import initialize, open_slave


@pytest.mark.parametrize("name", ["TestSource", "TestGain", "TestIntegrator"])
def test_model_description_validates(fmu_dir, name):
    assert validate_fmu(str(fmu_dir / f"{name}.fmu")) == []


def test_units_and_structure_written(fmu_dir):
    from fmpy import read_model_description

    md = read_model_description(str(fmu_dir / "TestSource.fmu"))
    assert {u.name for u in md.unitDefinitions} == {"1/s"}
    freq = next(v for v in md.modelVariables if v.name == "frequency")
    assert freq.unit == "1/s" and freq.min == "0" or float(freq.min) == 0.0
    assert [u.variable.name for u in md.initialUnknowns] == ["y"]
    assert [u.variable.name for u in md.outputs] == ["y"]


def test_nan_input_is_discarded_with_named_message(fmu_dir):
    s = open_slave(fmu_dir / "TestIntegrator.fmu")
    try:
        initialize(s, values={"x0": 1.0})
        s.set({"u": 2.0})
        s.fmu.doStep(0.0, 0.5)
        s.set({"u": math.nan})
        with pytest.raises(FMICallException) as err:
            s.fmu.doStep(0.5, 0.5)
        assert err.value.status == 2  # discard
        assert "input u = nan" in s.last_error()
        assert s.get("x") == pytest.approx(2.0)  # the refused step changed nothing
        s.set({"u": 1.0})
        s.fmu.doStep(0.5, 0.5)
        assert s.get("x") == pytest.approx(2.5)
    finally:
        s.free()


def test_fixed_parameter_refused_after_initialisation(fmu_dir):
    s = open_slave(fmu_dir / "TestIntegrator.fmu")
    try:
        initialize(s, values={"x0": 1.0})
        s.set({"x0": 5.0})
        assert s.get("x0") == 1.0
        assert any(status == "error" and "refused to set Real x0" in text
                   for status, text in s.messages)
    finally:
        s.free()


def test_fmu_state_restores_internal_state(fmu_dir):
    s = open_slave(fmu_dir / "TestIntegrator.fmu")
    try:
        initialize(s, values={"x0": 1.0})
        s.set({"u": 2.0})
        for k in range(5):
            s.fmu.doStep(0.1 * k, 0.1)
        state = s.fmu.getFMUstate()
        blob = s.fmu.serializeFMUstate(state)
        for k in range(5, 10):
            s.fmu.doStep(0.1 * k, 0.1)
        end = s.get("x")
        s.fmu.setFMUstate(state)
        assert s.get("x") == pytest.approx(2.0)
        for k in range(5, 10):
            s.fmu.doStep(0.1 * k, 0.1)
        assert s.get("x") == end
        s.fmu.setFMUstate(s.fmu.deSerializeFMUstate(blob))
        for k in range(5, 10):
            s.fmu.doStep(0.1 * k, 0.1)
        assert s.get("x") == end
        s.fmu.freeFMUstate(state)
    finally:
        s.free()


def test_two_fmus_share_a_process(fmu_dir):
    a = open_slave(fmu_dir / "TestGain.fmu", "a")
    b = open_slave(fmu_dir / "TestIntegrator.fmu", "b")
    try:
        initialize(a, values={"k": 3.0})
        initialize(b)
        a.set({"u": 2.0})
        b.set({"u": 1.0})
        a.fmu.doStep(0.0, 0.1)
        b.fmu.doStep(0.0, 0.1)
        assert a.get("y") == 6.0
        assert b.get("x") == pytest.approx(0.1)
    finally:
        a.free()
        b.free()


_REPO = Path(__file__).resolve().parents[3]

# Run in a fresh interpreter: the reference is taken once per process, and this session
# may have taken it already.
_PIN_PROBE = """
import sys
import scipy.optimize  # what the Cavity imports; it brings in uarray
from scipy._lib._uarray import _uarray
from cosim.slave import initialize, open_slave

error = _uarray.BackendNotImplementedError
before = sys.getrefcount(error)
slaves = [open_slave(sys.argv[1], f"cavity{i}") for i in range(2)]
for s in slaves:
    initialize(s)
    s.fmu.doStep(0.0, 1e-3)
held = sys.getrefcount(error) - before
for s in slaves:
    s.free()
print(held, sys.getrefcount(error) - before, _uarray._supercav_pinned)
"""


def _probe(code: str, *args: str) -> str:
    proc = subprocess.run([sys.executable, "-c", code, *args], cwd=_REPO,
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return proc.stdout.split("\n")[-2]


def test_uarray_error_gets_one_lasting_reference_per_process(fmu_dir):
    """Regression for the ecos SIGSEGV at exit (docs/compliance.md): in a C/C++ host,
    uarray's BackendNotImplementedError loses one reference too many when the
    interpreter is finalized. The base holds one that is never released: exactly one
    per process, however many instances, and still held after they are freed."""
    assert _probe(_PIN_PROBE, str(fmu_dir / "Cavity.fmu")) == "1 1 True"


def test_uarray_pin_imports_nothing():
    code = ("import sys\n"
            "from fmus.common.fmu_base import pin_uarray_error\n"
            "pin_uarray_error()\n"
            "print(any('uarray' in m for m in sys.modules))")
    assert _probe(code) == "False"


def test_a_state_that_does_not_fit_is_refused_and_changes_nothing(fmu_dir):
    import json

    import numpy as np

    from fmus.common.fmu_base import decode_state, encode_state

    s = open_slave(fmu_dir / "Cavity.fmu", instance_name="cavity")
    try:
        initialize(s)
        for k in range(5):
            s.fmu.doStep(1e-3 * k, 1e-3)
        names = ("cavity.length", "cavity.pressure", "cavity.gas_mass")
        before = [s.get(n) for n in names]
        saved = s.fmu.getFMUstate()
        state = json.loads(bytes(s.fmu.serializeFMUstate(saved)).decode())
        lo, n_open, marker = decode_state(state["model"]["slices.index"]).tolist()
        # one slice more counted open and a marker of -1: the shapes still add up
        state["model"]["slices.index"] = encode_state(
            np.array([lo, n_open + marker + 1, -1], dtype=np.int64))
        state["real"] = encode_state(np.zeros_like(decode_state(state["real"])))
        bad = s.fmu.deSerializeFMUstate(json.dumps(state).encode())
        s.fmu.setFMUstate(bad)  # refused in the log, not by a fatal status (see the base)
        assert any(status == "error" and "refused a state that does not fit" in text
                   and "does not fit this model" in text for status, text in s.messages)
        assert [s.get(n) for n in names] == before  # nothing of the bad state was taken
        with pytest.raises(FMICallException):  # and the instance says so at its next step
            s.fmu.doStep(5e-3, 1e-3)
        assert "refused a state" in s.last_error()
        s.fmu.freeFMUstate(bad)
        s.fmu.freeFMUstate(saved)
    finally:
        s.free()


@pytest.fixture
def integrator(fmu_dir):
    slave = open_slave(fmu_dir / "TestIntegrator.fmu")
    yield slave
    slave.free()


def test_bytes_that_are_no_fmu_state_are_refused(integrator):
    initialize(integrator, values={"x0": 1.0})
    integrator.set({"u": 2.0})
    integrator.fmu.doStep(0.0, 0.5)
    garbage = integrator.fmu.deSerializeFMUstate(b"\xff not a state")
    integrator.fmu.setFMUstate(garbage)
    assert any("not one this FMU wrote" in text for _, text in integrator.messages)
    assert integrator.get("x") == pytest.approx(2.0)
    with pytest.raises(FMICallException):
        integrator.fmu.doStep(0.5, 0.5)
    integrator.fmu.freeFMUstate(garbage)


def test_calls_out_of_state_and_unknown_references_are_refused_with_a_message(fmu_dir):
    s = open_slave(fmu_dir / "TestIntegrator.fmu")
    try:
        assert math.isnan(s.fmu.getReal([s.vr["x"]])[0])  # not before initialisation
        assert "fmi2GetReal is not permitted in state instantiated" in s.last_error()
        initialize(s, values={"x0": 1.0})
        value = s.fmu.getReal([2**32 - 1])
        assert math.isnan(value[0]) and "4294967295 (no variable" in s.last_error()
        s.fmu.setReal([10**6], [1.0])
        assert "fmi2SetReal refused value reference(s) 1000000" in s.last_error()
        s.fmu.terminate()
        with pytest.raises(FMICallException) as err:
            s.fmu.doStep(0.0, 0.5)
        assert err.value.status == 2
        assert "fmi2DoStep is not permitted in state terminated" in s.last_error()
        assert s.get("x") == 1.0
    finally:
        s.free(terminate=False)


def test_deeply_nested_state_bytes_are_refused(integrator):
    state = integrator.fmu.deSerializeFMUstate(b"[" * 100_000)
    integrator.fmu.setFMUstate(state)
    integrator.fmu.freeFMUstate(state)
    assert "nested too deeply" in integrator.last_error()
