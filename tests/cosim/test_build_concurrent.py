"""Concurrent builds into one folder (benchmarks/bench_concurrent_build.py runs 16 of
every FMU): each process writes under a name of its own and renames into place."""

from __future__ import annotations

import importlib.util
import zipfile
from pathlib import Path

from cosim.build import build_fmu
from cosim.catalog import spec
from cosim.loader import REAL_SUFFIX, unavailable_reason

_BENCH = Path(__file__).resolve().parents[2] / "benchmarks" / "bench_concurrent_build.py"
_spec = importlib.util.spec_from_file_location("bench_concurrent_build", _BENCH)
bench = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(bench)


def test_four_concurrent_forced_builds_all_succeed(tmp_path: Path) -> None:
    names = ["TestGain", "TestSource"]
    ok, failures = bench.concurrent_builds(tmp_path, 4, names)
    assert (ok, failures) == (4, [])
    assert bench.check_folder(tmp_path, names) == []
    assert sorted(p.name for p in tmp_path.iterdir()) == ["TestGain.fmu", "TestSource.fmu"]


def test_the_fmu_binary_is_the_loader_in_front_of_pythonfmu(tmp_path: Path) -> None:
    path = build_fmu(spec("TestGain"), tmp_path).path
    with zipfile.ZipFile(path) as archive:
        names = set(archive.namelist())
        binary = archive.read("binaries/linux64/TestGain.so")
    if unavailable_reason() is None:
        assert f"binaries/linux64/TestGain{REAL_SUFFIX}" in names
        assert b"SUPERCAV_LIBPYTHON" in binary  # the loader, not pythonfmu's library
    else:
        assert f"binaries/linux64/TestGain{REAL_SUFFIX}" not in names
    assert oct(path.stat().st_mode & 0o777) == "0o644"


def test_without_a_compiler_the_fmu_keeps_pythonfmus_binary(tmp_path: Path,
                                                            monkeypatch) -> None:
    import cosim.loader as loader

    monkeypatch.setattr(loader, "unavailable_reason", lambda: "no C compiler found ($CC or cc)")
    assert loader.compiled_loader() is None
    path = build_fmu(spec("TestGain"), tmp_path).path
    with zipfile.ZipFile(path) as archive:
        names = set(archive.namelist())
        binary = archive.read("binaries/linux64/TestGain.so")
    assert f"binaries/linux64/TestGain{REAL_SUFFIX}" not in names
    assert b"SUPERCAV_LIBPYTHON" not in binary and b"pythonfmu" in binary
