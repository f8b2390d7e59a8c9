"""Copies and pickles of a model made from its state, not from its attributes.

A model running compiled kernels holds ctypes pointers into its own arrays; a copy of
those attributes would point into the original's memory (and ctypes refuses to pickle
them). Going through get_state/set_state, which reproduce a run bit for bit, gives the
same copy whichever code the model runs.
"""

from __future__ import annotations

from typing import Any


class CopiedByState:
    """Mixin for models with `params`, `kernels` ("compiled" or "numpy"), `get_state()`
    and `set_state()`, and a constructor `cls(params, kernels=...)`."""

    params: Any

    @property
    def kernels(self) -> str:  # pragma: no cover - every model defines it
        raise NotImplementedError

    def get_state(self) -> dict[str, Any]:  # pragma: no cover - every model defines it
        raise NotImplementedError

    def __reduce__(self) -> tuple[Any, tuple[Any, ...]]:
        return (rebuilt, (type(self), self.params, self.kernels, self.get_state()))


def rebuilt(cls: type, params: Any, kernels: str, state: dict[str, Any]) -> Any:
    model = cls(params, kernels=kernels)
    model.set_state(state)
    return model
