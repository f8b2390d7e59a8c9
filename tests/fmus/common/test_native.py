"""Finding, building and refusing the compiled kernels (fmus/common/native.py)."""

from __future__ import annotations

import ctypes
from pathlib import Path

import pytest

from fmus.common import native

SOURCE = "double twice(double x) { return 2.0 * x; }\n"


@pytest.fixture
def sources(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    src = tmp_path / "src"
    src.mkdir()
    (src / "twice.c").write_text(SOURCE)
    monkeypatch.setenv(native.CACHE_ENV, str(tmp_path / "cache"))
    monkeypatch.delenv(native.MODE_ENV, raising=False)
    monkeypatch.setattr(native, "_loaded", {})
    return src


def _twice(lib: ctypes.CDLL) -> float:
    lib.twice.restype = ctypes.c_double
    lib.twice.argtypes = (ctypes.c_double,)
    return lib.twice(21.0)


@pytest.mark.skipif(native.compiler() is None, reason="no C compiler")
def test_compiled_once_into_the_cache_and_found_again(sources: Path) -> None:
    lib = native.load("demo", sources)
    assert lib is not None and _twice(lib) == 42.0
    cached = list((sources.parent / "cache").glob("_demo_*.so"))
    assert len(cached) == 1 and not list(sources.parent.glob("cache/*.partial"))
    native._loaded.clear()
    stamp = cached[0].stat().st_mtime_ns
    assert native.load("demo", sources) is not None
    assert cached[0].stat().st_mtime_ns == stamp  # loaded, not rebuilt


@pytest.mark.skipif(native.compiler() is None, reason="no C compiler")
def test_changed_source_gets_a_new_library(sources: Path) -> None:
    first = native.library_name("demo", sorted(sources.glob("*.c")))
    (sources / "twice.c").write_text(SOURCE.replace("2.0", "2.5"))
    assert native.library_name("demo", sorted(sources.glob("*.c"))) != first


@pytest.mark.skipif(native.compiler() is None, reason="no C compiler")
def test_a_library_beside_the_sources_is_preferred(sources: Path) -> None:
    bundled = native.bundle_library("demo", sources)
    assert bundled is not None and bundled.parent == sources
    lib = native.load("demo", sources)
    assert lib is not None and not (sources.parent / "cache").exists()


def test_numpy_mode_never_loads(sources: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(native.MODE_ENV, "numpy")
    assert native.load("demo", sources) is None
    assert native.reason("demo") == "SUPERCAV_KERNELS=numpy"


def test_without_a_compiler_auto_falls_back_and_compiled_refuses(
        sources: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("CC", "no-such-compiler-here")
    assert native.load("demo", sources) is None
    assert "no C compiler" in native.reason("demo")
    monkeypatch.setattr(native, "_loaded", {})
    monkeypatch.setenv(native.MODE_ENV, "compiled")
    with pytest.raises(native.KernelUnavailable, match="no C compiler"):
        native.load("demo", sources)


@pytest.mark.skipif(native.compiler() is None, reason="no C compiler")
def test_a_source_that_does_not_compile_is_reported(sources: Path) -> None:
    (sources / "twice.c").write_text("this is not C\n")
    assert native.load("demo", sources) is None
    assert "failed" in native.reason("demo")
    assert not list((sources.parent / "cache").glob("*"))  # no half-written library


def test_bad_mode_is_named(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(native.MODE_ENV, "fortran")
    with pytest.raises(ValueError, match="SUPERCAV_KERNELS"):
        native.mode()


@pytest.mark.skipif(native.compiler() is None, reason="no C compiler")
def test_a_reason_is_forgotten_once_the_library_loads(
        sources: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(native, "_reasons", {})
    monkeypatch.setenv(native.MODE_ENV, "numpy")
    assert native.load("demo", sources) is None and native.reason("demo")
    monkeypatch.setenv(native.MODE_ENV, "auto")
    assert native.load("demo", sources) is not None
    assert native.reason("demo") is None


def test_the_environment_can_require_compiled_code(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv(native.MODE_ENV, raising=False)
    assert native.required("compiled") and not native.required("auto")
    monkeypatch.setenv(native.MODE_ENV, "compiled")
    assert native.required("auto") and not native.required("numpy")


def test_a_hanging_compiler_is_given_up(sources: Path, tmp_path: Path,
                                        monkeypatch: pytest.MonkeyPatch) -> None:
    slow = tmp_path / "slow-cc"
    slow.write_text("#!/bin/sh\nexec sleep 30\n")
    slow.chmod(0o755)
    monkeypatch.setenv("CC", str(slow))
    monkeypatch.setattr(native, "COMPILE_TIMEOUT", 0.5)
    assert native.load("demo", sources) is None
    assert "took over 0.5 s" in native.reason("demo")


def test_cache_without_a_home(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv(native.CACHE_ENV, raising=False)
    monkeypatch.delenv("XDG_CACHE_HOME", raising=False)

    def no_home() -> Path:
        raise RuntimeError("Could not determine home directory.")

    monkeypatch.setattr(Path, "home", staticmethod(no_home))
    assert native.cache_dir().parts[-3:] == (".cache", "supercav", "kernels")
