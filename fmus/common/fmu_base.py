"""The one FMI 2.0 co-simulation base that every supercav FMU derives from.

A slave class declares `VARIABLES` (a table of `Var`) and implements `create_model()`
and `step(time, dt)`; the base does the FMI plumbing that pythonfmu leaves out:

- registers every variable with its causality, variability and start value;
- writes UnitDefinitions, `unit`/`min`/`max` attributes and ModelStructure
  (Outputs and InitialUnknowns) so that `fmpy.validation.validate_fmu` finds no problem;
- checks inputs at every step (finite, within the declared range) and reports a bad value
  as fmi2Discard with a message that names the variable and the value, before any state
  changes;
- refuses to set a fixed or constant parameter outside initialisation;
- saves and restores the model's internal numpy state with the FMU state, in memory and
  serialized.

Values live in flat storage: every Real in one numpy array (Reals are registered first,
so a Real's value reference is its index), everything else in a dict. Slaves read and
write blocks of that array through `view()`, which keeps per-step work to a few numpy
operations.
"""

from __future__ import annotations

import base64
import json
import math
import sys
import traceback
import uuid
from pathlib import Path
from typing import Any
from xml.etree.ElementTree import Element, SubElement

import numpy as np
from pythonfmu import Boolean as FmiBoolean
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability
from pythonfmu import Integer as FmiInteger
from pythonfmu import Real as FmiReal
from pythonfmu import String as FmiString
from pythonfmu.enums import Fmi2Status

from .errors import ModelInputError, ModelValidityError
from .variables import DIMENSIONLESS, UNITS, Var

BUILD_STAMP_FILE = "supercav_build.json"
"""Written into each FMU's resources by build_fmus.py: source hash and version."""

_FMI_CLASSES = {"Real": FmiReal, "Integer": FmiInteger, "Boolean": FmiBoolean,
                "String": FmiString}
_TYPE_ORDER = ("Real", "Integer", "Boolean", "String")

_UARRAY_MODULES = ("scipy._lib._uarray._uarray", "uarray._uarray")
"""Where scipy (vendored) and the standalone uarray package keep uarray's C++ core."""


def pin_uarray_error() -> None:
    """Hold one reference to uarray's BackendNotImplementedError that is never released.

    uarray (imported by scipy.optimize, which the Cavity uses) keeps that type in a C++
    static whose destructor drops its reference without forgetting it, and its module's
    m_free drops the same reference again. In a Python host m_free runs first, inside
    Py_Finalize, and the destructor then finds nothing. In a C/C++ host (ecos) the
    interpreter belongs to pythonfmu, which finalizes it when exit() destroys pythonfmu's
    own static state, and exit() destroys statics in reverse order of creation: uarray's,
    created later, goes first. The type is then released twice, freed while module dicts
    still hold it, and the final garbage collection writes into freed memory (an
    intermittent SIGSEGV at exit, see docs/compliance.md). This reference pays for the
    extra release; in a Python host it only keeps one type object alive at exit. Once per
    process (the module is marked); nothing happens while uarray is not imported.
    """
    for name in _UARRAY_MODULES:
        module = sys.modules.get(name)
        error = getattr(module, "BackendNotImplementedError", None)
        if error is None or getattr(module, "_supercav_pinned", False):
            continue
        import ctypes

        ctypes.pythonapi.Py_IncRef(ctypes.py_object(error))
        module._supercav_pinned = True


def _real_index(vrs: list[int]) -> slice | np.ndarray:
    """Index of value references into the Real storage: a slice when they are consecutive."""
    n = len(vrs)
    if n and vrs[0] >= 0 and all(vr == vrs[0] + k for k, vr in enumerate(vrs)):
        return slice(vrs[0], vrs[0] + n)
    return np.array(vrs, dtype=np.intp)


UNREADABLE_STATE = "__unreadable__"


def encode_state(obj: Any) -> Any:
    """Make a model state JSON-able without losing a bit (arrays as base64 bytes)."""
    if isinstance(obj, np.ndarray):
        arr = obj.copy(order="C")
        return {"__ndarray__": base64.b64encode(arr.tobytes()).decode("ascii"),
                "dtype": arr.dtype.str, "shape": list(arr.shape)}
    if isinstance(obj, np.generic):
        return encode_state(np.asarray(obj))
    if isinstance(obj, dict):
        return {str(k): encode_state(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [encode_state(v) for v in obj]
    return obj


def decode_state(obj: Any) -> Any:
    """Inverse of `encode_state`."""
    if isinstance(obj, dict):
        if "__ndarray__" in obj:
            raw = base64.b64decode(obj["__ndarray__"])
            return np.frombuffer(raw, dtype=np.dtype(obj["dtype"])).reshape(obj["shape"]).copy()
        return {k: decode_state(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [decode_state(v) for v in obj]
    return obj


class SupercavSlave(Fmi2Slave):
    """Base of every supercav FMU. Subclasses set the class attributes below."""

    VARIABLES: tuple[Var, ...] = ()
    MODEL_NAME: str = ""
    DESCRIPTION: str = ""
    STEP_SIZE: float = 1e-3
    """The default experiment's communication step, s."""

    author = "supercav"
    license = "MIT"

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.modelName = self.MODEL_NAME or type(self).__name__
        self.description = self.DESCRIPTION
        self.version = self._read_build_stamp().get("version", "dev")
        self.guid = self._stable_guid()
        self._mode = "instantiated"
        self._init_dirty = False
        self._failure: str | None = None
        self.model: Any = None
        self._expand_table()
        self._initial_real = self.real.copy()
        self._initial_other = dict(self.other)
        pin_uarray_error()

    # ----------------------------------------------------------------- variable table
    def _expand_table(self) -> None:
        rows = sorted(self.VARIABLES, key=lambda v: _TYPE_ORDER.index(v.fmi_type))
        self.vr: dict[str, int] = {}
        self.var_of: dict[int, Var] = {}
        self.blocks: dict[str, slice] = {}
        real_starts: list[float] = []
        self.other: dict[int, Any] = {}
        for row in rows:
            first = len(self.vr)
            for name, start in zip(row.names(), row.starts, strict=True):
                vr = len(self.vr)
                if name in self.vr:
                    raise ValueError(f"{self.modelName}: variable {name} declared twice")
                self.vr[name] = vr
                self.var_of[vr] = row
                if row.fmi_type == "Real":
                    real_starts.append(float(start))
                else:
                    self.other[vr] = start
                self._register(row, name, vr, start)
            self.blocks[row.name] = slice(first, len(self.vr))
        self.n_real = len(real_starts)
        self.real = np.array(real_starts, dtype=float)
        self._input_index = np.array(
            [vr for vr, row in self.var_of.items()
             if row.causality == "input" and row.fmi_type == "Real"], dtype=np.intp)
        rows_in = [self.var_of[int(vr)] for vr in self._input_index]
        self._input_lo = np.array([-math.inf if r.min is None else r.min for r in rows_in])
        self._input_hi = np.array([math.inf if r.max is None else r.max for r in rows_in])
        self._frozen_vrs = {vr for vr, row in self.var_of.items()
                            if row.causality == "parameter"
                            and row.fmi_variability in ("fixed", "constant")}

    def _register(self, row: Var, name: str, vr: int, start: Any) -> None:
        cls = _FMI_CLASSES[row.fmi_type]
        causality = Fmi2Causality[row.causality]
        variability = Fmi2Variability[row.fmi_variability]
        if row.fmi_type == "Real":
            def getter(vr: int = vr) -> float:
                return float(self.real[vr])
        else:
            def getter(vr: int = vr) -> Any:
                return self.other[vr]
        var = cls(name, causality=causality, variability=variability,
                  description=row.description or None, getter=getter, setter=None)
        if row.causality in ("parameter", "input"):
            var.start = start
        self.register_variable(var, nested=False)
        if var.value_reference != vr:  # the flat storage relies on this
            raise AssertionError(f"{name}: value reference {var.value_reference} != {vr}")

    def view(self, name: str) -> np.ndarray:
        """A writable view of a Real row of the table (all its scalars), by row name."""
        block = self.blocks[name]
        if block.stop > self.n_real:
            raise TypeError(f"{name} is not a Real variable")
        return self.real[block]

    def index(self, name: str) -> int:
        """Value reference of one scalar, by its full name."""
        return self.vr[name]

    def value(self, name: str) -> Any:
        """Current value of one scalar, by its full name (any type)."""
        vr = self.vr[name]
        return float(self.real[vr]) if vr < self.n_real else self.other[vr]

    def params(self) -> dict[str, Any]:
        """All parameters, by name."""
        return {name: self.value(name) for name, vr in self.vr.items()
                if self.var_of[vr].causality == "parameter"}

    # ------------------------------------------------------------------ get / set
    # A master gets and sets the same value references at every step: the last list of each
    # (compared by value, so any list works) keeps its index into `real`, checked once.
    _get_key: list[int] | None = None
    _get_index: slice | np.ndarray | None = None
    _set_key: list[int] | None = None
    _set_index: slice | np.ndarray | None = None
    _input_check: tuple | None = None

    def get_real(self, vrs: list[int]) -> list[float]:
        if self._init_dirty:
            self._compute_initial_outputs()
        if vrs == self._get_key:
            return self.real[self._get_index].tolist()
        real, n = self.real, self.n_real
        out = []
        for vr in vrs:
            if vr >= n:
                raise TypeError(f"Variable with valueReference={vr} is not of type Real!")
            out.append(float(real[vr]))
        self._get_key, self._get_index = list(vrs), _real_index(vrs)
        return out

    def set_real(self, vrs: list[int], values: list[float]) -> None:
        if vrs == self._set_key and len(values) == len(vrs):
            # every one of them an input or a tunable parameter: _settable would say yes
            if vrs and self._mode == "initialization":
                self._init_dirty = True
            self.real[self._set_index] = values
            return
        n = self.n_real
        for vr, value in zip(vrs, values, strict=True):
            if vr < n and self._settable(vr, "Real"):
                self.real[vr] = value
        if len(set(vrs)) == len(vrs) and all(
                0 <= vr < n and self.var_of[vr].causality != "output"
                and vr not in self._frozen_vrs for vr in vrs):
            self._set_key, self._set_index = list(vrs), _real_index(vrs)

    def _get_other(self, vrs: list[int], kind: type) -> list[Any]:
        if self._init_dirty:
            self._compute_initial_outputs()
        out = []
        for vr in vrs:
            if vr not in self.other or type(self.other[vr]) is not kind:
                raise TypeError(f"Variable with valueReference={vr} is not of type "
                                f"{kind.__name__}")
            out.append(self.other[vr])
        return out

    def _set_other(self, vrs: list[int], values: list[Any], kind: type) -> None:
        for vr, value in zip(vrs, values, strict=True):
            if vr in self.other and type(self.other[vr]) is kind and self._settable(
                    vr, kind.__name__):
                self.other[vr] = kind(value)

    def get_integer(self, vrs: list[int]) -> list[int]:
        return self._get_other(vrs, int)

    def get_boolean(self, vrs: list[int]) -> list[bool]:
        return self._get_other(vrs, bool)

    def get_string(self, vrs: list[int]) -> list[str]:
        return self._get_other(vrs, str)

    def set_integer(self, vrs: list[int], values: list[int]) -> None:
        self._set_other(vrs, values, int)

    def set_boolean(self, vrs: list[int], values: list[bool]) -> None:
        self._set_other(vrs, values, bool)

    def set_string(self, vrs: list[int], values: list[str]) -> None:
        self._set_other(vrs, values, str)

    def _settable(self, vr: int, kind: str) -> bool:
        """Whether `vr` may be set now; a refusal is logged with status error.

        Raising here would make pythonfmu report fmi2Fatal and keep the instance alive in
        the exception's traceback, which crashes the host once the FMU's library is
        unloaded; so a refused set leaves the value as it was and says so in the log.
        """
        row = self.var_of[vr]
        if row.causality == "output":
            problem = "is an output and cannot be set"
        elif vr in self._frozen_vrs and self._mode not in ("instantiated", "initialization"):
            problem = (f"is a {row.fmi_variability} parameter: it can only be set before "
                       "initialisation ends; the value is unchanged")
        else:
            if self._mode == "initialization":
                self._init_dirty = True
            return True
        self.log(f"{self.modelName}: refused to set {kind} {self._name_of(vr)}: it {problem}",
                 Fmi2Status.error)
        return False

    def _name_of(self, vr: int) -> str:
        return next(name for name, v in self.vr.items() if v == vr)

    # ------------------------------------------------------------------ life cycle
    def enter_initialization_mode(self) -> None:
        self._mode = "initialization"
        self._init_dirty = True

    def _compute_initial_outputs(self) -> None:
        """Outputs are initial unknowns: a master may read them in initialisation mode, so
        they are computed from the values set so far whenever one is read. Errors are left
        for exit_initialization_mode to report."""
        self._init_dirty = False
        try:
            self._build()
        except Exception:
            self.model = None

    def _build(self) -> None:
        self._check_parameters()
        self.model = self.create_model()
        pin_uarray_error()  # in case create_model imported scipy
        self.initialize_outputs()

    def exit_initialization_mode(self) -> None:
        dirty = self._init_dirty or self.model is None
        self._init_dirty = False
        self._mode = "stepping"
        if not dirty:
            return
        try:
            self._build()
        except (ModelInputError, ModelValidityError) as err:
            # pythonfmu turns an exception into fmi2Fatal; the failure is reported by the
            # log now and by fmi2Discard at every do_step
            self._fail(f"initialisation failed: {err}")
        except Exception as err:
            self._fail(f"initialisation failed: internal error {err!r}\n"
                       + traceback.format_exc(limit=4))

    def terminate(self) -> None:
        self._mode = "terminated"

    def do_step(self, current_time: float, step_size: float) -> bool:
        if self._failure is not None:
            self.log(f"{self.modelName} stopped after an earlier error: {self._failure}",
                     Fmi2Status.error)
            return False
        try:
            self._check_inputs()
            if not (math.isfinite(step_size) and step_size > 0.0):
                raise ModelInputError(f"communication step size must be positive and finite, "
                                      f"got {step_size!r}")
            self.step(current_time, step_size)
        except ModelInputError as err:
            self.log(f"{self.modelName} at t = {current_time:.6g} s: {err}", Fmi2Status.discard)
            return False
        except ModelValidityError as err:
            self._fail(f"at t = {current_time:.6g} s: {err}")
            return False
        except Exception as err:  # a bug must not kill the host: report it and stop
            self._fail(f"at t = {current_time:.6g} s: internal error {err!r}\n"
                       + traceback.format_exc(limit=4))
            return False
        return True

    def _fail(self, message: str) -> None:
        self._failure = message
        self.log(f"{self.modelName}: {message}", Fmi2Status.error)

    def _check_inputs(self) -> None:
        plan = self._input_check
        if plan is None:
            plan = self._input_check = self._input_check_plan()
        part, bounds, lo, hi, above, below = plan
        real = self.real
        if bounds is not None:  # a few inputs: compared as floats
            for x, (a, b) in zip(real[part].tolist(), bounds):  # noqa: B905
                if not a <= x <= b:
                    break
            else:
                return
        else:
            x = real[part]
            np.greater_equal(x, lo, above)
            np.less_equal(x, hi, below)
            np.logical_and(above, below, above)
            if np.logical_and.reduce(above):
                return
        # something is out of range: find the first offender for the message
        x = self.real[self._input_index]
        bad = ~np.isfinite(x) | (x < self._input_lo) | (x > self._input_hi)
        if bad.any():
            k = int(np.flatnonzero(bad)[0])
            vr = int(self._input_index[k])
            row = self.var_of[vr]
            unit = "" if row.unit == DIMENSIONLESS else f" {row.unit}"
            raise ModelInputError(
                f"input {self._name_of(vr)} = {float(x[k])!r}{unit} is outside its valid range "
                f"[{self._input_lo[k]:g}, {self._input_hi[k]:g}]"
                + (f" ({row.description})" if row.description else ""))

    def _input_check_plan(self) -> tuple:
        """What _check_inputs needs, made once: the index of the Real inputs (a slice when
        consecutive) and their bounds made finite, so that lo <= x <= hi fails for nan and
        +-inf too, exactly when the full check finds a problem; up to 16 inputs as floats,
        more with three ufuncs into preallocated buffers."""
        index = self._input_index
        n = int(index.size)
        big = float(np.finfo(float).max)
        lo = np.maximum(self._input_lo, -big)
        hi = np.minimum(self._input_hi, big)
        part = _real_index(index.tolist()) if n else slice(0, 0)
        if n <= 16:
            return part, list(zip(lo.tolist(), hi.tolist(), strict=True)), None, None, None, None
        return part, None, lo, hi, np.empty(n, dtype=bool), np.empty(n, dtype=bool)

    def _check_parameters(self) -> None:
        for name, vr in self.vr.items():
            row = self.var_of[vr]
            if row.causality != "parameter" or row.fmi_type not in ("Real", "Integer"):
                continue
            value = self.value(name)
            lo = -math.inf if row.min is None else row.min
            hi = math.inf if row.max is None else row.max
            if not (math.isfinite(value) and lo <= value <= hi):
                unit = "" if row.unit == DIMENSIONLESS else f" {row.unit}"
                raise ModelInputError(f"parameter {name} = {value!r}{unit} is outside its "
                                      f"valid range [{lo:g}, {hi:g}]")

    # ------------------------------------------------------------- subclass hooks
    def create_model(self) -> Any:
        """Build the numpy model from the parameters and the initial inputs."""
        return None

    def initialize_outputs(self) -> None:
        """Compute the outputs at the start time (after `create_model`)."""

    def step(self, time: float, dt: float) -> None:
        """Advance the model over [time, time + dt] and write the outputs."""
        raise NotImplementedError

    def get_model_state(self) -> Any:
        """Internal state beyond the variable values; default: the model's own state."""
        if self.model is None or not hasattr(self.model, "get_state"):
            return None
        return self.model.get_state()

    def set_model_state(self, state: Any) -> None:
        if state is not None:
            self.model.set_state(state)

    # ------------------------------------------------------------------- FMU state
    def _get_fmu_state(self) -> dict[str, Any]:
        return {"real": encode_state(self.real), "other": {str(k): v for k, v in
                                                             self.other.items()},
                "mode": self._mode, "failure": self._failure,
                "model": encode_state(self.get_model_state())}

    def _set_fmu_state(self, state: dict[str, Any]) -> None:
        # All or nothing: a state that does not fit (a corrupt or foreign blob) leaves the
        # instance as it was. No exception may leave here: pythonfmu 0.7.0 answers one by
        # releasing the instance and reporting fmi2Fatal, and then releases it again when
        # the importer frees it (a crash). The refusal is logged as an error, and the
        # instance fails its next call, since its importer believes the state was set.
        before = (self.real.copy(), dict(self.other), self._failure, self._init_dirty,
                  self._mode, self.model)
        try:
            self._restore_fmu_state(state)
        except Exception as err:
            (real, self.other, self._failure, self._init_dirty, self._mode,
             self.model) = before
            self.real[:] = real
            self._fail(f"fmi2SetFMUstate refused a state that does not fit this FMU "
                       f"({err}); the instance kept its own state and stops here")

    def _restore_fmu_state(self, state: dict[str, Any]) -> None:
        if UNREADABLE_STATE in state:
            raise ModelInputError(state[UNREADABLE_STATE])

        def restore_values() -> None:
            self.real[:] = decode_state(state["real"])
            self.other = {int(k): v for k, v in state["other"].items()}

        restore_values()
        self._failure = state["failure"]
        self._init_dirty = False
        if self.model is None and state["mode"] not in ("instantiated", "initialization"):
            # a state saved by an initialised instance, restored into one that never was
            # (deserialized into a fresh instance): build the model from the saved
            # parameters first, then put the saved values back over what that computed
            try:
                self._build()
            except Exception as err:
                self._fail(f"restoring the FMU state failed: {err!r}")
                return
            restore_values()
        self._mode = state["mode"]
        self.set_model_state(decode_state(state["model"]))

    @staticmethod
    def _fmu_state_to_bytes(state: dict[str, Any]) -> bytes:
        return json.dumps(state).encode("utf-8")

    @staticmethod
    def _fmu_state_from_bytes(state: bytes) -> dict[str, Any]:
        # bytes this FMU did not write become a state that _set_fmu_state refuses with the
        # reason (raising here would be fatal, see _set_fmu_state)
        try:
            return json.loads(state.decode("utf-8"))
        except ValueError as err:  # UnicodeDecodeError and JSONDecodeError among them
            return {UNREADABLE_STATE: f"the serialized FMU state is not one this FMU wrote "
                                      f"({err})"}

    # -------------------------------------------------------------- description
    def _read_build_stamp(self) -> dict[str, Any]:
        if not self.resources:
            return {}
        path = Path(self.resources) / BUILD_STAMP_FILE
        try:
            return json.loads(path.read_text())
        except (OSError, ValueError):
            return {}

    def _stable_guid(self) -> uuid.UUID:
        """The same sources give the same GUID, so a rebuild is the same FMU."""
        stamp = self._read_build_stamp().get("source_hash", "unbuilt")
        return uuid.uuid5(uuid.NAMESPACE_URL, f"supercav/{type(self).__name__}/{stamp}")

    def to_xml(self, model_options: dict[str, str] | None = None) -> Element:
        from pythonfmu import DefaultExperiment

        self.default_experiment = DefaultExperiment(start_time=0.0, step_size=self.STEP_SIZE)
        root = super().to_xml(model_options or {})
        self._add_units(root)
        self._add_model_structure(root)
        return root

    def _add_units(self, root: Element) -> None:
        used = sorted({row.unit for row in self.VARIABLES
                       if row.fmi_type == "Real" and row.unit != DIMENSIONLESS})
        if used:
            unit_defs = Element("UnitDefinitions")
            for unit in used:
                node = SubElement(unit_defs, "Unit", name=unit)
                SubElement(node, "BaseUnit", {k: str(v) for k, v in UNITS[unit].items()})
            # UnitDefinitions goes right after CoSimulation (schema order)
            children = list(root)
            position = next(i for i, c in enumerate(children) if c.tag == "CoSimulation") + 1
            root.insert(position, unit_defs)
        for node in root.iter("ScalarVariable"):
            vr = int(node.get("valueReference"))
            row = self.var_of[vr]
            typed = node[0]
            if row.fmi_type == "Real" and row.unit != DIMENSIONLESS:
                typed.set("unit", row.unit)
            if row.fmi_type in ("Real", "Integer"):
                fmt = (lambda x: f"{x:.16g}") if row.fmi_type == "Real" else (
                    lambda x: str(int(x)))
                if row.min is not None:
                    typed.set("min", fmt(row.min))
                if row.max is not None:
                    typed.set("max", fmt(row.max))

    def _add_model_structure(self, root: Element) -> None:
        structure = root.find("ModelStructure")
        for child in list(structure):
            structure.remove(child)
        outputs = [vr for vr, row in sorted(self.var_of.items()) if row.causality == "output"]
        if outputs:
            out_node = SubElement(structure, "Outputs")
            for vr in outputs:
                # outputs change only inside do_step: no direct feedthrough from inputs
                SubElement(out_node, "Unknown", index=str(vr + 1), dependencies="")
            init_node = SubElement(structure, "InitialUnknowns")
            for vr in outputs:
                SubElement(init_node, "Unknown", index=str(vr + 1))
