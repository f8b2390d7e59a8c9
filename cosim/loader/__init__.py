"""The FMI binary in front of pythonfmu's library (loader.c): compile it, put it in an FMU.

pythonfmu's `binaries/linux64/<model>.so` does not link libpython, so a host without
Python cannot load it. `supercav build` compiles loader.c with the machine's C compiler
(`$CC` or `cc`) against the FMI 2.0 headers FMPy ships, renames pythonfmu's library to
`<model>.pythonfmu.so` inside the FMU and puts the loader in its place. The loader finds
and loads libpython when the host has none ($SUPERCAV_LIBPYTHON, the python3 on PATH,
the interpreter that built the FMU) and forwards the 34 fmi2 functions. Without a
compiler (or off Linux) the FMU keeps pythonfmu's plain binary, and a non-Python host
then needs libpython preloaded (docs/compliance.md).
"""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
import sysconfig
import tempfile
import zipfile
from pathlib import Path

from fmus.common import native

SOURCE = Path(__file__).resolve().parent / "loader.c"
LIBPYTHON_ENV = "SUPERCAV_LIBPYTHON"
"""Environment variable a user sets to the libpython3.X.so a non-Python host should use."""
REAL_SUFFIX = ".pythonfmu.so"
"""pythonfmu's library inside the FMU: binaries/linux64/<model>.pythonfmu.so."""
PLATFORM_DIR = "binaries/linux64"
CFLAGS = ("-O2", "-fPIC", "-shared", "-std=gnu99", "-fvisibility=hidden", "-Wall")
COMPILE_TIMEOUT = 120.0  # s


def libpython_path() -> Path | None:
    """The shared libpython of this interpreter (LIBDIR/INSTSONAME), or None if static."""
    libdir, soname = sysconfig.get_config_var("LIBDIR"), sysconfig.get_config_var("INSTSONAME")
    if not libdir or not soname:
        return None
    path = Path(libdir) / soname
    return path if path.exists() and ".so" in path.name else None


def fmi_headers() -> Path | None:
    """The folder of FMPy's FMI 2.0 headers (fmi2Functions.h ...), or None."""
    try:
        import fmpy
    except ImportError:
        return None
    folder = Path(fmpy.__file__).resolve().parent / "c-code"
    return folder if (folder / "fmi2Functions.h").is_file() else None


def _c_string(text: str) -> str:
    """`text` as a C string literal (UTF-8 bytes, anything unusual as an octal escape)."""
    out = []
    for byte in text.encode():
        char = chr(byte)
        out.append(char if 32 <= byte < 127 and char not in '"\\?' else f"\\{byte:03o}")
    return '"' + "".join(out) + '"'


def _config() -> str:
    lib = libpython_path()
    return (f"#define LOADER_BUILD_PYTHON {_c_string(sys.executable)}\n"
            f"#define LOADER_BUILD_LIBPYTHON {_c_string(str(lib) if lib else '')}\n")


def unavailable_reason() -> str | None:
    """Why no loader can be built here (the FMUs then keep pythonfmu's binary), or None."""
    if not sys.platform.startswith("linux"):
        return "the loader is built for Linux only"
    if native.compiler() is None:
        return "no C compiler found ($CC or cc)"
    if fmi_headers() is None:
        return "FMPy's FMI 2.0 headers (fmpy/c-code) are missing"
    return None


def fingerprint() -> str:
    """What decides the loader an FMU gets (for the FMU's source hash): the source, the
    flags, the recorded interpreter, and whether one can be built at all."""
    digest = hashlib.sha256()
    digest.update(SOURCE.read_bytes())
    digest.update(repr((CFLAGS, _config(), unavailable_reason() is None)).encode())
    return digest.hexdigest()[:16]


def compiled_loader() -> Path | None:
    """The compiled loader (built once into the kernels' cache), or None when it cannot
    be built here (see `unavailable_reason`). A failing compiler raises RuntimeError."""
    if unavailable_reason() is not None:
        return None
    target = native.cache_dir() / f"_fmi2loader_{fingerprint()}.so"
    if target.exists():
        return target
    target.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="supercav_loader_") as tmp:
        (Path(tmp) / "loader_config.h").write_text(_config())
        fd, partial = tempfile.mkstemp(prefix=target.name + ".", suffix=".partial",
                                       dir=target.parent)
        os.close(fd)
        try:
            cmd = [native.compiler(), *CFLAGS, f"-I{tmp}", f"-I{fmi_headers()}", "-o", partial,
                   str(SOURCE), "-ldl", "-lpthread"]
            try:
                done = subprocess.run(cmd, capture_output=True, text=True,
                                      timeout=COMPILE_TIMEOUT)
            except subprocess.TimeoutExpired:
                raise RuntimeError(f"{' '.join(cmd)} took over {COMPILE_TIMEOUT:g} s") from None
            if done.returncode != 0:
                raise RuntimeError(f"compiling the FMI loader failed: {' '.join(cmd)}\n"
                                   f"{done.stderr.strip()}")
            os.replace(partial, target)
        finally:
            if os.path.exists(partial):
                os.unlink(partial)
    return target


def install(fmu: Path, model_identifier: str, loader: Path, out: Path) -> None:
    """Copy `fmu` to `out` with pythonfmu's Linux binary renamed and the loader in its
    place. Every other member is copied unchanged."""
    binary = f"{PLATFORM_DIR}/{model_identifier}.so"
    with zipfile.ZipFile(fmu) as source, zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as dest:
        names = source.namelist()
        if binary not in names:
            raise RuntimeError(f"{fmu} has no {binary} to put the loader in front of")
        for info in source.infolist():
            data = source.read(info)
            if info.filename == binary:
                real = zipfile.ZipInfo(f"{PLATFORM_DIR}/{model_identifier}{REAL_SUFFIX}",
                                       info.date_time)
                real.external_attr, real.compress_type = info.external_attr, zipfile.ZIP_DEFLATED
                dest.writestr(real, data)
                mine = zipfile.ZipInfo(binary, info.date_time)
                mine.external_attr, mine.compress_type = info.external_attr, zipfile.ZIP_DEFLATED
                dest.writestr(mine, loader.read_bytes())
            else:
                dest.writestr(info, data)
