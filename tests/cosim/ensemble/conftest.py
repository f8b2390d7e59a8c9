"""Fixtures of the ensemble tests: a fast chain system and specs over it, a cluster."""

from __future__ import annotations

import textwrap
from pathlib import Path

import pytest

CHAIN = """
name = "chain"

[components.source]
fmu = "TestSource.fmu"
parameters = { offset = 1.0, amplitude = 2.0, frequency = 0.5 }

[components.gain]
fmu = "TestGain.fmu"
parameters = { k = 3.0 }

[components.integ]
fmu = "TestIntegrator.fmu"

[connections]
"source.y" = "gain.u"
"gain.y" = "integ.u"

[experiment]
stop_time = STOP
step = 1e-3

[record]
interval = 1e-2
variables = ["source.y", "gain.y", "integ.x"]
"""

SPEC = """
[ensemble]
name = "chain-mc"
seed = 11
metrics = ["final(integ.x)", "max(gain.y)"]

[[system]]
label = "chain"
source = "chain.toml"

[parameters.gain]
targets = ["gain.k"]
distribution = "uniform"
low = 0.8
high = 1.2
relative = true

[parameters.amplitude]
targets = ["source.amplitude"]
distribution = "choice"
values = [1.0, 2.0, 4.0]

[parameters.offset]
targets = ["source.offset"]
distribution = "truncnormal"
mean = 1.0
std = 0.5
low = 0.0
high = 2.0

[success]
"final(integ.x)" = { max = 40.0 }
"""


def write_chain_spec(folder: Path, stop: float = 1.0, extra: str = "") -> Path:
    (folder / "chain.toml").write_text(CHAIN.replace("STOP", repr(stop)))
    spec = folder / "spec.toml"
    spec.write_text(textwrap.dedent(SPEC) + extra)
    return spec


@pytest.fixture
def chain_spec(tmp_path: Path) -> Path:
    return write_chain_spec(tmp_path)
