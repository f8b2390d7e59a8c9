"""supercav's co-simulation master and tools (docs/master.md).

The library API, imported lazily so that `import cosim` (and the CLI) stays light:
`load_system`, `simulate`, `Result`, `read_results`, `SystemFileError`, `export_ssp`.
"""

from __future__ import annotations

from typing import Any

_EXPORTS = {
    "load_system": "system", "System": "system", "SystemFileError": "system",
    "simulate": "master", "Result": "results", "read_results": "results",
    "export_ssp": "ssp", "list_scenarios": "scenarios",
}
__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        from importlib import import_module

        return getattr(import_module(f".{_EXPORTS[name]}", __name__), name)
    raise AttributeError(f"module 'cosim' has no attribute {name!r}")
