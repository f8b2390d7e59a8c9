"""Shared fixtures: the FMUs are built once per test session into a temporary folder."""

from __future__ import annotations

from pathlib import Path

import pytest

from cosim.build import build_all


@pytest.fixture(scope="session")
def fmu_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("fmus")
    build_all(out, include_testing=True)
    return out
