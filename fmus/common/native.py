"""Optional compiled kernels: C sources of the package built into a shared library and
loaded with ctypes.

The numpy code stays the reference: a model's kernel is plain C of the same equations,
with the C library's maths, and its tests hold it to the reference within a stated
tolerance (rounding level), not bit for bit. The library is a way to pay Python's and
numpy's per-call price once per step instead of dozens of times.

Where the library comes from, first found:
1. beside the sources, as `_<name>_<hash>.so`: what `supercav build` puts into each FMU;
2. the user's cache, `$SUPERCAV_CACHE_DIR` or `~/.cache/supercav/kernels`, compiled there
   on first use with `$CC` or `cc` (an atomic rename: concurrent processes are safe).
The hash covers the sources, the flags and the machine, so a stale library is never
loaded. Without a compiler, or with SUPERCAV_KERNELS=numpy, the numpy code runs;
SUPERCAV_KERNELS=compiled makes a missing library an error instead.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import platform
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

MODE_ENV = "SUPERCAV_KERNELS"
CACHE_ENV = "SUPERCAV_CACHE_DIR"
MODES = ("auto", "numpy", "compiled")
# Plain IEEE double arithmetic: no fast-math (which may drop NaN and infinity checks),
# no contraction into fused multiply-adds (the same rounding on every target), -O2.
CFLAGS = ("-O2", "-fPIC", "-shared", "-std=c99", "-ffp-contract=off", "-fno-fast-math",
          "-fno-strict-aliasing")
_SUFFIX = ".dll" if sys.platform == "win32" else ".so"

_loaded: dict[tuple[str, str], ctypes.CDLL | None] = {}
COMPILE_TIMEOUT = 300.0  # s: a compiler that hangs must not hang a model's constructor
_reasons: dict[str, str] = {}


class KernelUnavailable(RuntimeError):
    """SUPERCAV_KERNELS=compiled and the library cannot be built or loaded."""


def mode() -> str:
    value = os.environ.get(MODE_ENV, "auto").strip().lower() or "auto"
    if value not in MODES:
        raise ValueError(f"{MODE_ENV}={value!r} (expected one of {', '.join(MODES)})")
    return value


def source_digest(sources: list[Path]) -> str:
    digest = hashlib.sha256()
    digest.update(repr((CFLAGS, platform.machine(), sys.platform)).encode())
    for path in sources:
        digest.update(path.name.encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


def library_name(name: str, sources: list[Path]) -> str:
    return f"_{name}_{source_digest(sources)}{_SUFFIX}"


def compiler() -> str | None:
    cc = os.environ.get("CC") or "cc"
    return shutil.which(cc)


def compile_library(sources: list[Path], target: Path) -> None:
    """Compile `sources` into the shared library `target` (written atomically)."""
    cc = compiler()
    if cc is None:
        raise KernelUnavailable("no C compiler found ($CC or cc)")
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=target.name + ".", suffix=".partial", dir=target.parent)
    os.close(fd)
    try:
        cmd = [cc, *CFLAGS, "-o", tmp, *(str(s) for s in sources), "-lm"]
        try:
            done = subprocess.run(cmd, capture_output=True, text=True, timeout=COMPILE_TIMEOUT)
        except subprocess.TimeoutExpired:
            raise KernelUnavailable(f"{' '.join(cmd)} took over {COMPILE_TIMEOUT:g} s") from None
        if done.returncode != 0:
            raise KernelUnavailable(f"{' '.join(cmd)} failed:\n{done.stderr.strip()}")
        os.replace(tmp, target)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def cache_dir() -> Path:
    base = os.environ.get(CACHE_ENV)
    if base:
        return Path(base)
    xdg = os.environ.get("XDG_CACHE_HOME")
    if xdg:
        return Path(xdg) / "supercav" / "kernels"
    try:
        home = Path.home()
    except RuntimeError:  # no HOME and no passwd entry (some containers)
        home = Path(tempfile.gettempdir())
    return home / ".cache" / "supercav" / "kernels"


def load(name: str, source_dir: Path) -> ctypes.CDLL | None:
    """The library of the C sources in `source_dir`, or None (numpy code) when the mode
    is numpy or it cannot be had; the reason is kept for `reason(name)`."""
    selected = mode()
    if selected == "numpy":
        _reasons[name] = f"{MODE_ENV}=numpy"
        return None
    key = (name, str(source_dir))
    if key not in _loaded:
        _loaded[key] = _find_or_build(name, source_dir)
    lib = _loaded[key]
    if lib is not None:
        _reasons.pop(name, None)  # an earlier refusal no longer holds
    if lib is None and selected == "compiled":
        raise KernelUnavailable(f"compiled kernels '{name}' unavailable: {_reasons.get(name)}")
    return lib


KERNEL_CHOICES = ("auto", "numpy", "compiled")


def library(name: str, source_dir: Path, kernels: str = "auto") -> ctypes.CDLL | None:
    """What a model asks for: kernels "auto" takes the library when it can be had
    (SUPERCAV_KERNELS decides first), "numpy" never does, "compiled" raises when it
    cannot."""
    if kernels not in KERNEL_CHOICES:
        raise ValueError(f"kernels = {kernels!r} (expected one of {', '.join(KERNEL_CHOICES)})")
    if kernels == "numpy":
        return None
    lib = load(name, source_dir)
    if lib is None and kernels == "compiled":
        raise KernelUnavailable(f"the compiled kernels '{name}' are unavailable: "
                                f"{reason(name)}")
    return lib


def refuse(name: str, why: str, kernels: str) -> None:
    """A model's own check turned the loaded library down: the numpy code runs (the
    reason kept for `reason(name)`), or KernelUnavailable when compiled code is required."""
    _reasons[name] = why
    if required(kernels):
        raise KernelUnavailable(f"the compiled kernels '{name}' are refused: {why}")


def required(kernels: str) -> bool:
    """Whether a model asking for `kernels` must run compiled code (the argument, or
    SUPERCAV_KERNELS=compiled when the argument is "auto")."""
    return kernels == "compiled" or (kernels == "auto" and mode() == "compiled")


def pointer(array) -> int:
    """Address of a C-contiguous numpy array's data (the arrays passed are preallocated
    and never reallocated, so the address is taken once)."""
    if not array.flags.c_contiguous:
        raise ValueError("kernel arrays must be C-contiguous")
    return array.ctypes.data


def reason(name: str) -> str | None:
    """Why the kernels `name` are not in use (None when they are, or were not asked for)."""
    return _reasons.get(name)


def _find_or_build(name: str, source_dir: Path) -> ctypes.CDLL | None:
    sources = sorted(source_dir.glob("*.c"))
    if not sources:
        _reasons[name] = f"no C sources in {source_dir}"
        return None
    lib_name = library_name(name, sources)
    candidates = [source_dir / lib_name, cache_dir() / lib_name]
    for path in candidates:
        if path.exists():
            try:
                return ctypes.CDLL(str(path))
            except OSError as exc:
                _reasons[name] = f"{path}: {exc}"
    try:
        compile_library(sources, candidates[-1])
        return ctypes.CDLL(str(candidates[-1]))
    except (KernelUnavailable, OSError) as exc:
        _reasons[name] = str(exc)
        return None


def bundle_library(name: str, source_dir: Path) -> Path | None:
    """Compile the library of `source_dir` beside its sources (for an FMU's bundle);
    None when no compiler is available (the FMU then runs the numpy code)."""
    sources = sorted(source_dir.glob("*.c"))
    if not sources or compiler() is None:
        return None
    target = source_dir / library_name(name, sources)
    compile_library(sources, target)
    return target
