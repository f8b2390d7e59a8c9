"""One base for the numpy controllers: parameters, state, input checks and read-only views.

A controller is built from a frozen parameter dataclass with keyword overrides
(`Controller(params, kp=0.3)`), starts from `reset()`, and saves and restores its state as a
flat dict of numpy arrays (what the FMU wrappers put in an FMU state). A subclass declares

- `PARAMS`: its parameter dataclass (the default when none is given);
- `STATE`: the names of its float state, each held in the attribute `_<name>`;
- `FLAGS`: the names of its bool state (`_<name>`);
- `VECTORS`: state entries that pack several float attributes into one array
  (`{"v": ("v1", "v2")}`: `_v1`, `_v2` saved as `v`);
- `PARTS`: inner controllers saved as one entry each (`{"td": ("_td", "v")}`: the inner
  controller in `_td`, its vector `v` saved as `td`);

and implements `reset()` and `step()`. `_build()` is called once the parameters are known,
before the first `reset()`, for what depends only on them (inner filters, derived gains).
The state covers everything that changes while stepping, so a controller restored from
`get_state()` continues bit for bit; the published `signals()` are functions of it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import replace
from typing import Any, ClassVar

import numpy as np

from ..common.errors import ModelInputError


def check_step(owner: str, dt: float) -> float:
    """Return dt as float, or raise ModelInputError unless it is finite and > 0."""
    value = float(dt)
    if not (math.isfinite(value) and value > 0.0):
        raise ModelInputError(f"{owner}: step size dt = {value!r} s must be finite and > 0")
    return value


def check_finite(owner: str, name: str, value: float) -> float:
    """Return value as float, or raise ModelInputError naming the input if not finite."""
    out = float(value)
    if not math.isfinite(out):
        raise ModelInputError(f"{owner}: input {name} = {out!r} is not finite")
    return out


def check_state(owner: str, state: Mapping[str, np.ndarray], shapes: Mapping[str, tuple]) -> None:
    """Raise ValueError unless `state` has exactly the keys and shapes of `shapes`."""
    missing = set(shapes) - set(state)
    extra = set(state) - set(shapes)
    if missing or extra:
        raise ValueError(
            f"{owner}: state keys do not match (missing {sorted(missing)}, "
            f"unexpected {sorted(extra)})"
        )
    for key, shape in shapes.items():
        got = np.shape(state[key])
        if got != shape:
            raise ValueError(f"{owner}: state[{key!r}] has shape {got}, expected {shape}")


class Controller:
    """Base of the sampled controllers (see the module doc)."""

    _name: ClassVar[str] = "Controller"
    PARAMS: ClassVar[type | None] = None
    STATE: ClassVar[tuple[str, ...]] = ()
    FLAGS: ClassVar[tuple[str, ...]] = ()
    VECTORS: ClassVar[Mapping[str, tuple[str, ...]]] = {}
    PARTS: ClassVar[Mapping[str, tuple[str, str]]] = {}

    def __init__(self, params: Any = None, **overrides: Any) -> None:
        self.params = self._parameters(params, overrides)
        self._build()
        self.reset()

    @classmethod
    def _parameters(cls, params: Any, overrides: dict[str, Any]) -> Any:
        """The parameters: `params` (default `PARAMS()`) with the overrides replaced."""
        if cls.PARAMS is None:
            raise TypeError(f"{cls.__name__} declares no PARAMS")
        base = params if params is not None else cls.PARAMS()
        return replace(base, **overrides)

    def _build(self) -> None:
        """Set up what depends only on the parameters (called before the first reset)."""

    def reset(self) -> None:
        raise NotImplementedError

    # ---------------------------------------------------------------------- inputs
    def _inputs(self, **inputs: float) -> list[float]:
        """The inputs as floats, in the order given; ModelInputError naming the first that
        is not finite."""
        values = [float(v) for v in inputs.values()]
        if not all(map(math.isfinite, values)):  # the per-name checks only to say which
            for key, value in inputs.items():
                check_finite(self._name, key, value)
        return values

    def _checked(self, dt: float, **inputs: float) -> list[float]:
        """[dt, *inputs] as floats; ModelInputError unless dt is finite and > 0 (checked
        first) and every input finite."""
        return [check_step(self._name, dt), *self._inputs(**inputs)]

    # ----------------------------------------------------------------------- state
    def state_shapes(self) -> dict[str, tuple[int, ...]]:
        """Every state entry and its array shape."""
        shapes: dict[str, tuple[int, ...]] = dict.fromkeys(self.FLAGS, ())
        for key, (attribute, inner) in self.PARTS.items():
            shapes[key] = (len(getattr(self, attribute).VECTORS[inner]),)
        for key, names in self.VECTORS.items():
            shapes[key] = (len(names),)
        shapes.update(dict.fromkeys(self.STATE, ()))
        return shapes

    def get_state(self) -> dict[str, np.ndarray]:
        state = {key: np.array(getattr(self, "_" + key)) for key in self.FLAGS}
        for key, (attribute, inner) in self.PARTS.items():
            state[key] = getattr(self, attribute).get_state()[inner]
        for key, names in self.VECTORS.items():
            state[key] = np.array([getattr(self, "_" + n) for n in names])
        state.update({key: np.array(getattr(self, "_" + key)) for key in self.STATE})
        return state

    def set_state(self, state: Mapping[str, np.ndarray]) -> None:
        """Restore a state of `get_state()`; ValueError if its entries or shapes differ."""
        check_state(self._name, state, self.state_shapes())
        for key in self.FLAGS:
            setattr(self, "_" + key, bool(state[key]))
        for key, (attribute, inner) in self.PARTS.items():
            getattr(self, attribute).set_state({inner: state[key]})
        for key, names in self.VECTORS.items():
            values = np.asarray(state[key], dtype=float)
            for n, value in zip(names, values, strict=True):
                setattr(self, "_" + n, float(value))
        for key in self.STATE:
            setattr(self, "_" + key, float(state[key]))


def state_view(name: str, doc: str | None = None) -> property:
    """A read-only property showing the state attribute `_<name>`."""
    attribute = "_" + name

    def read(self: Any) -> Any:
        return getattr(self, attribute)

    return property(read, doc=doc)


def saturation_view(output: str, unlimited: str) -> property:
    """A read-only property: whether the limited `_<output>` differs from `_<unlimited>`."""
    out, raw = "_" + output, "_" + unlimited

    def read(self: Any) -> bool:
        return getattr(self, out) != getattr(self, raw)

    return property(read, doc=f"whether the limits hold {output} off its unlimited value")
