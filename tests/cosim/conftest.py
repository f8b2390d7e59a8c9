"""Fixtures of the master's tests: systems written into tmp_path, extra FMUs."""

from __future__ import annotations

import textwrap
from pathlib import Path

import pytest

from .fakes import CONTRACT, build_logic_fmu, write_description_fmu

CHAIN = """
name = "chain"
description = "source -> gain -> integrator"

[components.source]
fmu = "TestSource.fmu"
parameters = {{ offset = 1.0, amplitude = 2.0, frequency = 0.5 }}

[components.gain]
fmu = "TestGain.fmu"
parameters = {{ k = 3.0 }}

[components.integ]
fmu = "TestIntegrator.fmu"

[connections]
"source.y" = "gain.u"
"gain.y" = "integ.u"

[experiment]
stop_time = {stop}
step = {step}

[algorithm]
method = "{method}"
order = ["source", "gain", "integ"]

[record]
variables = ["source.y", "gain.u", "gain.y", "integ.x"]
"""


def write_system(folder: Path, text: str, name: str = "system.toml") -> Path:
    path = folder / name
    path.write_text(textwrap.dedent(text))
    return path


@pytest.fixture
def chain(tmp_path: Path):
    """A function writing the source -> gain -> integrator system; returns its path."""
    def make(method: str = "gauss-seidel", stop: float = 1.0, step: float = 0.01,
             extra: str = "") -> Path:
        return write_system(tmp_path, CHAIN.format(method=method, stop=stop, step=step)
                            + textwrap.dedent(extra))
    return make


@pytest.fixture(scope="session")
def contract_dir(fmu_dir: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Every FMU the scenarios name: the built one when it exists, else a description-only
    stand-in written from the interface contract (enough for the system checks)."""
    out = tmp_path_factory.mktemp("contract_fmus")
    for name, variables in CONTRACT.items():
        real = fmu_dir / name
        if real.is_file():
            (out / name).symlink_to(real)
        else:
            write_description_fmu(out / name, name.removesuffix(".fmu"), variables())
    return out


@pytest.fixture(scope="session")
def logic_fmu(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return build_logic_fmu(tmp_path_factory.mktemp("logic_fmu"))
