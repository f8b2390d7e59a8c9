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
  serialized; a state that does not fit is refused whole;
- enforces the FMI 2.0 co-simulation state machine (`ALLOWED_STATES`): a call in a state
  that does not permit it changes nothing and is logged as an error naming the call and the
  state; an unknown value reference, or one of another type, is refused the same way;
- caps the internal work of one fmi2DoStep (`MAX_INTERNAL_STEPS`).

pythonfmu 0.7.0 turns any exception that leaves a slave method into fmi2Fatal, releases
the instance, and releases it again in fmi2FreeInstance (a crash of the host), and only
fmi2DoStep can report another status than fmi2OK (fmi2Discard, when `do_step` returns
False). So no exception leaves this class: a refused call other than fmi2DoStep returns
fmi2OK with an error-level log message (and NaN / 0 for the values a refused get cannot
give), a refused fmi2DoStep returns fmi2Discard with its message (docs/compliance.md).

Values live in flat storage: every Real in one numpy array (Reals are registered first,
so a Real's value reference is its index), everything else in a dict. Slaves read and
write blocks of that array through `view()`, which keeps per-step work to a few numpy
operations.
"""

from __future__ import annotations

import base64
import json
import math
import re
import sys
import traceback
import uuid
import warnings
from collections.abc import Callable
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
_FMI_NAME = {int: "Integer", bool: "Boolean", str: "String"}
_MISSING = object()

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
        if module is None or error is None or getattr(module, "_supercav_pinned", False):
            continue
        import ctypes

        ctypes.pythonapi.Py_IncRef(ctypes.py_object(error))
        vars(module)["_supercav_pinned"] = True


_InputCheck = tuple[np.ndarray, "slice | np.ndarray", list[tuple[float, float]],
                    list[tuple[np.ndarray, float, float, float]]]
"""SupercavSlave._input_check_plan: (the storage it is for, the scattered inputs' index,
their bounds, the runs of inputs with equal bounds as (view, lo, hi, bound on the sum of
squares))."""
_RUN = 8
_smallest, _largest = np.minimum.reduce, np.maximum.reduce
# a value beyond 1e154 overflows the sum of squares of _check_inputs: the exact test then
# refuses it with its message, and numpy's overflow warning would only add noise
warnings.filterwarnings("ignore", "overflow encountered in dot", RuntimeWarning,
                        module=re.escape(__name__))


def _real_index(vrs: list[int]) -> slice | np.ndarray:
    """Index of value references into the Real storage: a slice when they are consecutive."""
    n = len(vrs)
    if n and vrs[0] >= 0 and all(vr == vrs[0] + k for k, vr in enumerate(vrs)):
        return slice(vrs[0], vrs[0] + n)
    return np.array(vrs, dtype=np.intp)


UNREADABLE_STATE = "__unreadable__"

MODES = ("instantiated", "initialization", "stepping", "terminated")
MODE_NAMES = {
    "instantiated": "instantiated (before fmi2EnterInitializationMode)",
    "initialization": "initialization mode",
    "stepping": "step mode (after fmi2ExitInitializationMode)",
    "terminated": "terminated (after fmi2Terminate)",
}
ALLOWED_STATES: dict[str, tuple[str, ...]] = {
    "fmi2SetupExperiment": ("instantiated",),
    "fmi2EnterInitializationMode": ("instantiated",),
    "fmi2ExitInitializationMode": ("initialization",),
    "fmi2DoStep": ("stepping",),
    "fmi2Terminate": ("stepping",),
    "fmi2Get": ("initialization", "stepping", "terminated"),
    "fmi2Set": ("instantiated", "initialization", "stepping"),
}
"""FMI 2.0 co-simulation: the states in which each call is permitted (fmi2Get/fmi2Set stand
for every type; a set in instantiated or initialization mode also needs a parameter or an
input, see `_settable`). fmi2GetFMUstate, fmi2SetFMUstate, the serialization calls,
fmi2Reset and fmi2FreeInstance are permitted in every state."""

MAX_INTERNAL_STEPS = 100_000
"""Most internal steps (the model's own `params.dt`) one fmi2DoStep may take: a larger
communication step is refused with fmi2Discard before any work, so that one call cannot
keep the host busy for hours (100 000 steps of the Vehicle's 1e-4 s are 10 s of flight)."""

MAX_STATE_BYTES = 256 * 2**20
"""Largest serialized FMU state fmi2DeSerializeFMUstate reads."""

_STATE_KEYS = {"real", "other", "mode", "failure", "model"}
_NUMERIC_KINDS = "biufc"  # bool, int, uint, float, complex: what a model state may hold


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
    """Inverse of `encode_state`; raises ValueError for an array entry that `encode_state`
    cannot have written (a dtype other than bool/int/float/complex, a shape that does not
    fit the bytes)."""
    if isinstance(obj, dict):
        if "__ndarray__" in obj:
            if set(obj) != {"__ndarray__", "dtype", "shape"}:
                raise ValueError(f"an array entry with the keys {sorted(obj)}")
            dtype = np.dtype(obj["dtype"])
            if dtype.kind not in _NUMERIC_KINDS or dtype.hasobject:
                raise ValueError(f"an array of dtype {dtype.str!r}; a model state holds "
                                 "numbers only")
            shape = obj["shape"]
            if not (isinstance(shape, list) and all(type(d) is int and d >= 0 for d in shape)):
                raise ValueError(f"an array shape {shape!r}")
            raw = base64.b64decode(obj["__ndarray__"], validate=True)
            if len(raw) != math.prod(shape) * dtype.itemsize:
                raise ValueError(f"{len(raw)} bytes for an array of shape {shape} and dtype "
                                 f"{dtype.str}")
            return np.frombuffer(raw, dtype=dtype).reshape(shape).copy()
        return {k: decode_state(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [decode_state(v) for v in obj]
    return obj


def _check_layout(expected: Any, given: Any, where: str) -> None:
    """Raise ModelInputError unless `given` is laid out as `expected`: the same keys, arrays
    of the same dtype kind and dimension (sizes may differ: a cavity's slice count does),
    lists of the same length, scalars of the same type."""
    if isinstance(expected, dict):
        if not isinstance(given, dict) or set(given) != set(expected):
            raise ModelInputError(f"{where}: entries {sorted(given) if isinstance(given, dict) else type(given).__name__}"  # noqa: E501
                                  f", expected {sorted(expected)}")
        for key, value in expected.items():
            _check_layout(value, given[key], f"{where}.{key}")
    elif isinstance(expected, np.ndarray):
        if not (isinstance(given, np.ndarray) and given.dtype.kind == expected.dtype.kind
                and given.ndim == expected.ndim):
            raise ModelInputError(f"{where}: {getattr(given, 'dtype', type(given).__name__)} "
                                  f"{getattr(given, 'shape', '')}, expected {expected.dtype} "
                                  f"with {expected.ndim} dimension(s)")
    elif isinstance(expected, (list, tuple)):
        if not isinstance(given, list) or len(given) != len(expected):
            raise ModelInputError(f"{where}: not a list of {len(expected)}")
        for k, (a, b) in enumerate(zip(expected, given, strict=True)):
            _check_layout(a, b, f"{where}[{k}]")
    elif expected is not None and type(given) is not type(expected):
        if not (isinstance(expected, float) and type(given) is int):
            raise ModelInputError(f"{where}: {type(given).__name__}, expected "
                                  f"{type(expected).__name__}")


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
        self._init_complaint = ""
        self._internal_dt: float | None = None
        self._accepted_step: float | None = None  # the last step size do_step accepted
        self.model: Any = None
        self._describing = True  # pythonfmu reads the start values through the getters
        self._expand_table()
        self._describing = False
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
        getter: Callable[..., Any]
        if row.fmi_type == "Real":
            def getter(vr: int = vr) -> Any:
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
    _input_check: _InputCheck | None = None

    def get_real(self, vrs: list[int]) -> list[float]:
        if self._init_dirty:
            self._compute_initial_outputs()
        if vrs == self._get_key:
            return self.real[self._get_index].tolist()
        if not self._permitted("fmi2Get", "fmi2GetReal"):
            return [math.nan] * len(vrs)
        real, n = self.real, self.n_real
        out = []
        bad = []
        for vr in vrs:
            if 0 <= vr < n:
                out.append(float(real[vr]))
            else:
                bad.append(vr)
                out.append(math.nan)
        if bad:
            self._refuse_references("fmi2GetReal", bad, "Real", "NaN returned")
        else:
            self._get_key, self._get_index = list(vrs), _real_index(vrs)
        return out

    def set_real(self, vrs: list[int], values: list[float]) -> None:
        if vrs == self._set_key and len(values) == len(vrs):
            # every one of them an input or a tunable parameter: _settable would say yes
            mode = self._mode
            if mode == "stepping":
                self.real[self._set_index] = values
                return
            if mode == "initialization":
                self._init_dirty = True
                self.real[self._set_index] = values
                return
        if not self._permitted("fmi2Set", "fmi2SetReal"):
            return
        n = self.n_real
        bad = []
        for vr, value in zip(vrs, values, strict=True):
            if not 0 <= vr < n:
                bad.append(vr)
            elif self._settable(vr, "Real"):
                self.real[vr] = value
        if bad:
            self._refuse_references("fmi2SetReal", bad, "Real", "nothing set for them")
        elif len(set(vrs)) == len(vrs) and all(
                self.var_of[vr].causality != "output" and vr not in self._frozen_vrs
                for vr in vrs):
            self._set_key, self._set_index = list(vrs), _real_index(vrs)

    _BLANK: dict[type, Any] = {int: 0, bool: False, str: ""}

    def _get_other(self, vrs: list[int], kind: type) -> list[Any]:
        if self._init_dirty:
            self._compute_initial_outputs()
        call = f"fmi2Get{_FMI_NAME[kind]}"
        blank = self._BLANK[kind]
        if not self._permitted("fmi2Get", call):
            return [blank] * len(vrs)
        out = []
        bad = []
        for vr in vrs:
            value = self.other.get(vr, _MISSING)
            if type(value) is kind:
                out.append(value)
            else:
                bad.append(vr)
                out.append(blank)
        if bad:
            self._refuse_references(call, bad, _FMI_NAME[kind], f"{blank!r} returned")
        return out

    def _set_other(self, vrs: list[int], values: list[Any], kind: type) -> None:
        call = f"fmi2Set{_FMI_NAME[kind]}"
        if not self._permitted("fmi2Set", call):
            return
        bad = []
        for vr, value in zip(vrs, values, strict=True):
            if type(self.other.get(vr, _MISSING)) is not kind:
                bad.append(vr)
            elif self._settable(vr, _FMI_NAME[kind]):
                self.other[vr] = kind(value)
        if bad:
            self._refuse_references(call, bad, _FMI_NAME[kind], "nothing set for them")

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

    # ------------------------------------------------------------ refusals (no raise)
    def _permitted(self, group: str, call: str) -> bool:
        """Whether the FMI 2.0 state machine permits `call` now; a refusal is logged."""
        allowed = ALLOWED_STATES[group]
        if self._mode in allowed or self._describing:
            return True
        self.log(f"{self.modelName}: {call} is not permitted in state "
                 f"{MODE_NAMES.get(self._mode, self._mode)}; FMI 2.0 permits it in "
                 f"{', '.join(MODE_NAMES[m] for m in allowed)}. The call changed nothing",
                 Fmi2Status.error)
        return False

    def _refuse_references(self, call: str, vrs: list[int], kind: str, outcome: str) -> None:
        """Log one error for the value references of a call that are unknown or of another
        type. pythonfmu passes a reference as a C int, so 2**32-1 arrives as -1: it is
        shown as the unsigned number the importer sent."""
        parts = []
        for vr in vrs[:8]:
            shown = vr % 2**32
            row = self.var_of.get(vr)
            if row is None:
                parts.append(f"{shown} (no variable of this FMU has it)")
            else:
                parts.append(f"{shown} ({self._name_of(vr)} is {row.fmi_type}, not {kind})")
        more = f" and {len(vrs) - 8} more" if len(vrs) > 8 else ""
        self.log(f"{self.modelName}: {call} refused value reference(s) "
                 f"{', '.join(parts)}{more}; {outcome}", Fmi2Status.error)

    def _settable(self, vr: int, kind: str) -> bool:
        """Whether `vr` may be set now; a refusal is logged with status error.

        Raising here would make pythonfmu report fmi2Fatal and keep the instance alive in
        the exception's traceback, which crashes the host once the FMU's library is
        unloaded; so a refused set leaves the value as it was and says so in the log.
        """
        row = self.var_of[vr]
        if row.causality == "output":
            problem = "is an output and cannot be set"
        elif row.causality == "local":
            problem = "is a local variable and cannot be set"
        elif vr in self._frozen_vrs and self._mode not in ("instantiated", "initialization"):
            problem = (f"is a {row.fmi_variability} parameter: it can only be set before "
                       "initialisation ends; the value is unchanged")
        elif row.causality == "parameter" and row.fmi_variability != "tunable" and (
                self._mode not in ("instantiated", "initialization")):
            problem = "is a parameter that can only be set before initialisation ends"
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
    def setup_experiment(self, start_time: float, stop_time: float | None = None,
                         tolerance: float | None = None) -> None:
        self._permitted("fmi2SetupExperiment", "fmi2SetupExperiment")

    def enter_initialization_mode(self) -> None:
        if not self._permitted("fmi2EnterInitializationMode", "fmi2EnterInitializationMode"):
            return
        self._mode = "initialization"
        self._init_dirty = True

    def _compute_initial_outputs(self) -> None:
        """Outputs are initial unknowns: a master may read them in initialisation mode, so
        they are computed from the values set so far whenever one is read. A parameter that
        is wrong whatever the inputs is logged as an error now (so that a master blames this
        FMU, not the one it feeds); other errors are left for exit_initialization_mode,
        since inputs may still change."""
        self._init_dirty = False
        try:
            self._check_parameters()
            self.check_parameters()
        except ModelInputError as err:
            self.model = None
            message = f"{self.modelName}: initialisation will fail: {err}"
            if message != self._init_complaint:
                self._init_complaint = message
                self.log(message, Fmi2Status.error)
            return
        except Exception:
            self.model = None
            return
        try:
            self._build()
        except Exception:
            self.model = None

    def _build(self) -> None:
        self._check_parameters()
        self.check_parameters()
        self.model = self.create_model()
        pin_uarray_error()  # in case create_model imported scipy
        self.initialize_outputs()
        self._internal_dt = self.internal_step()
        self._accepted_step = None

    def exit_initialization_mode(self) -> None:
        if not self._permitted("fmi2ExitInitializationMode", "fmi2ExitInitializationMode"):
            return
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
        if self._permitted("fmi2Terminate", "fmi2Terminate"):
            self._mode = "terminated"

    def do_step(self, current_time: float, step_size: float) -> bool:
        if self._mode != "stepping":
            self._permitted("fmi2DoStep", "fmi2DoStep")
            return False
        if self._failure is not None:
            self.log(f"{self.modelName} stopped after an earlier error: {self._failure}",
                     Fmi2Status.error)
            return False
        try:
            self._check_inputs()
            if step_size != self._accepted_step:  # a master repeats the same step size
                self._check_step_size(step_size)
            self.step(current_time, step_size)
        except ModelInputError as err:
            self.log(f"{self.modelName} at t = {current_time:.6g} s: {err}", Fmi2Status.discard)
            return False
        except ModelValidityError as err:
            self._fail(f"at t = {current_time:.6g} s: {err}")
            return False
        except KeyboardInterrupt:
            # the host's Ctrl-C landed in this FMU's Python code: raised on, pythonfmu would
            # make it fmi2Fatal; the step is discarded and the host stops on its status
            self._fail(f"at t = {current_time:.6g} s: the step was interrupted (Ctrl-C in "
                       "the host); the model state may be part-way through the step")
            return False
        except Exception as err:  # a bug must not kill the host: report it and stop
            self._fail(f"at t = {current_time:.6g} s: internal error {err!r}\n"
                       + traceback.format_exc(limit=4))
            return False
        return True

    def _check_step_size(self, step_size: float) -> None:
        """ModelInputError unless one fmi2DoStep may take `step_size`; remembered when it may
        (nan is never equal to the one remembered, so it is checked every time)."""
        if not (math.isfinite(step_size) and step_size > 0.0):
            raise ModelInputError(f"communication step size must be positive and finite, "
                                  f"got {step_size!r}")
        internal = self._internal_dt
        if internal is not None and step_size > MAX_INTERNAL_STEPS * internal:
            raise ModelInputError(
                f"communication step size {step_size!r} s would take "
                f"{step_size / internal:.3g} internal steps of {internal!r} s; one "
                f"fmi2DoStep takes at most {MAX_INTERNAL_STEPS} (at most "
                f"{MAX_INTERNAL_STEPS * internal:.6g} s)")
        self._accepted_step = step_size

    def _fail(self, message: str) -> None:
        self._failure = message
        self.log(f"{self.modelName}: {message}", Fmi2Status.error)

    def _check_inputs(self) -> None:
        plan = self._input_check
        if plan is None or plan[0] is not self.real:
            plan = self._input_check = self._input_check_plan()
        _, scattered, bounds, runs = plan
        # every comparison is False for nan, and the bounds are finite, so one test per
        # value finds nan and +-inf too; np.minimum and np.maximum propagate nan
        for x, (a, b) in zip(self.real[scattered].tolist(), bounds):  # noqa: B905
            if not a <= x <= b:
                break
        else:
            for values, a, b, squares in runs:
                # a sum of squares within `squares` (a little under b^2, for bounds -b, b)
                # puts every value within the bounds: one dot product, cheaper than the
                # two reductions, which decide when it does not
                if not (values.dot(values) <= squares
                        or a <= _smallest(values) and _largest(values) <= b):
                    break
            else:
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

    def _input_check_plan(self) -> _InputCheck:
        """What _check_inputs needs, made once for the storage `real`: the Real inputs'
        bounds made finite, so that lo <= x <= hi fails for nan and +-inf too, exactly when
        the full check finds a problem. A run of at least `_RUN` consecutive inputs with the
        same bounds (the Vehicle's station block) is a view of the storage checked by its
        sum of squares or else its smallest and largest value; the other inputs are
        compared one by one as floats."""
        index = self._input_index.tolist()
        big = float(np.finfo(float).max)
        lo = np.maximum(self._input_lo, -big).tolist()
        hi = np.minimum(self._input_hi, big).tolist()
        scattered: list[int] = []
        bounds: list[tuple[float, float]] = []
        runs: list[tuple[np.ndarray, float, float, float]] = []
        first = 0
        for k in range(1, len(index) + 1):
            if (k < len(index) and index[k] == index[k - 1] + 1 and lo[k] == lo[first]
                    and hi[k] == hi[first]):
                continue
            if k - first >= _RUN:  # inputs first .. k-1: one run
                a, b = lo[first], hi[first]
                # |x| <= b for all x when the sum of their squares is at most b^2; the
                # margin covers the rounding of the sum, -1 (never) unless a = -b
                squares = b * b * (1.0 - 1e-9) if a == -b and b * b < big else -1.0
                runs.append((self.real[index[first]:index[k - 1] + 1], a, b, squares))
            else:
                scattered += index[first:k]
                bounds += zip(lo[first:k], hi[first:k], strict=True)
            first = k
        return self.real, _real_index(scattered), bounds, runs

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
    def check_parameters(self) -> None:
        """Raise ModelInputError for parameter values the model refuses whatever its inputs
        (beyond the declared ranges the base checks). Called whenever the initial outputs
        are computed and before `create_model`."""

    def internal_step(self) -> float | None:
        """The model's internal step, s, for the cap on one fmi2DoStep's work
        (`MAX_INTERNAL_STEPS`); default the model's `params.dt`, None for a model without
        one (one update per step)."""
        dt = getattr(getattr(self.model, "params", None), "dt", None)
        return float(dt) if isinstance(dt, (int, float)) and dt > 0 else None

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
                  self._mode, self.model, self._internal_dt)
        try:
            self._restore_fmu_state(state)
        except BaseException as err:  # RecursionError, MemoryError, a Ctrl-C: all refused
            (real, self.other, self._failure, self._init_dirty, self._mode,
             self.model, self._internal_dt) = before
            self.real[:] = real
            reason = str(err) or type(err).__name__
            self._fail(f"fmi2SetFMUstate refused a state that does not fit this FMU "
                       f"({reason}); the instance kept its own state and stops here")

    def _check_state_values(self, state: Any) -> tuple[np.ndarray, dict[int, Any]]:
        """The variable values of a state, checked against this FMU's table."""
        if not isinstance(state, dict):
            raise ModelInputError(f"a state is a JSON object, not {type(state).__name__}")
        if UNREADABLE_STATE in state:
            raise ModelInputError(str(state[UNREADABLE_STATE]))
        if set(state) != _STATE_KEYS:
            raise ModelInputError(f"a state has the entries {sorted(_STATE_KEYS)}, not "
                                  f"{sorted(map(str, state))}")
        try:
            real = decode_state(state["real"])
        except (ValueError, TypeError, KeyError) as err:
            raise ModelInputError(f"its Real values are unreadable: {err}") from None
        if not (isinstance(real, np.ndarray) and real.dtype == np.float64
                and real.shape == self.real.shape):
            raise ModelInputError(f"it holds {getattr(real, 'shape', '?')} Real values of "
                                  f"dtype {getattr(real, 'dtype', type(real).__name__)}, this "
                                  f"FMU {self.n_real} float64")
        given = state["other"]
        if not isinstance(given, dict) or set(given) != {str(vr) for vr in self.other}:
            raise ModelInputError("its Integer, Boolean and String values are not this FMU's")
        other: dict[int, Any] = {}
        for vr, current in self.other.items():
            value = given[str(vr)]
            if type(value) is not type(current):
                raise ModelInputError(f"{self._name_of(vr)} = {value!r} is not of type "
                                      f"{_FMI_NAME[type(current)]}")
            other[vr] = value
        if state["mode"] not in MODES:
            raise ModelInputError(f"its mode {state['mode']!r} is none of {MODES}")
        if not (state["failure"] is None or isinstance(state["failure"], str)):
            raise ModelInputError("its failure entry is neither null nor a message")
        return real, other

    def _restore_fmu_state(self, state: dict[str, Any]) -> None:
        real, other = self._check_state_values(state)
        try:
            model_state = decode_state(state["model"])
        except (ValueError, TypeError, KeyError) as err:
            raise ModelInputError(f"its model state is unreadable: {err}") from None

        def restore_values() -> None:
            self.real[:] = real
            self.other = dict(other)

        restore_values()
        self._failure = state["failure"]
        self._init_dirty = False
        if self.model is None and state["mode"] not in ("instantiated", "initialization"):
            # a state saved by an initialised instance, restored into one that never was
            # (deserialized into a fresh instance): build the model from the saved
            # parameters first, then put the saved values back over what that computed
            self._build()
            restore_values()
        if self.model is not None:
            expected = decode_state(encode_state(self.get_model_state()))
            _check_layout(expected, model_state, "model state")
        self._mode = state["mode"]
        self.set_model_state(model_state)

    @staticmethod
    def _fmu_state_to_bytes(state: dict[str, Any]) -> bytes:
        return json.dumps(state).encode("utf-8")

    @staticmethod
    def _fmu_state_from_bytes(state: bytes) -> dict[str, Any]:
        # bytes this FMU did not write become a state that _set_fmu_state refuses with the
        # reason (raising here would be fatal, see _set_fmu_state); RecursionError (deep
        # nesting) and MemoryError among what is caught
        try:
            if len(state) > MAX_STATE_BYTES:
                raise ValueError(f"{len(state)} bytes, more than the {MAX_STATE_BYTES} a "
                                 "state of this FMU can have")
            decoded = json.loads(state.decode("utf-8"))
        except BaseException as err:  # noqa: BLE001  (see above: nothing may leave here)
            reason = str(err) or type(err).__name__
            if isinstance(err, RecursionError):
                reason = "nested too deeply"
            return {UNREADABLE_STATE: f"the serialized FMU state is not one this FMU wrote "
                                      f"({reason})"}
        if not isinstance(decoded, dict):
            return {UNREADABLE_STATE: "the serialized FMU state is not one this FMU wrote "
                                      f"(a JSON {type(decoded).__name__}, not an object)"}
        return decoded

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
        self._describing = True
        try:
            root = super().to_xml(model_options or {})
        finally:
            self._describing = False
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
            vr = int(node.get("valueReference", ""))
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
        if structure is None:
            raise ValueError("modelDescription.xml has no ModelStructure")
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
