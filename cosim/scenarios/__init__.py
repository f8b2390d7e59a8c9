"""Built-in scenarios: the paper's runs as system files shipped with the package.

Each `NAME.toml` in this folder is a system file (docs/master.md); `supercav run NAME`
runs it when NAME is not an existing file. FMU paths in them are relative to the FMU folder
(build/fmus by default, `--fmu-dir` or SUPERCAV_FMU_DIR otherwise).
"""

from __future__ import annotations

import sys
from importlib import resources
from pathlib import Path

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib


def _folder() -> Path:
    return Path(str(resources.files(__name__)))


def scenario_names() -> list[str]:
    return sorted(p.stem for p in _folder().glob("*.toml"))


def scenario_path(name: str) -> Path | None:
    """The file of the scenario `name`, or None."""
    if not name or "/" in name or "\\" in name:
        return None
    path = _folder() / f"{name.removesuffix('.toml')}.toml"
    return path if path.is_file() else None


def list_scenarios() -> list[tuple[str, str]]:
    """(name, description) of every built-in scenario."""
    out = []
    for name in scenario_names():
        path = scenario_path(name)
        try:
            with open(path, "rb") as handle:
                raw = tomllib.load(handle)
            description = str(raw.get("description", ""))
            expected = raw.get("expected", {})
            if isinstance(expected, dict) and expected.get("outcome", "ok") != "ok":
                description += (f" [expected to end in a {expected['outcome']}: "
                                f"{expected.get('reason', '')}]")
        except (OSError, tomllib.TOMLDecodeError) as err:
            description = f"(unreadable: {err})"
        out.append((name, " ".join(description.split())))
    return out
