"""numpy's own BLAS products, for compiled kernels that must round like numpy.

A product `a @ x` of a (m, n) matrix by an n-vector goes through the BLAS numpy was built
with (OpenBLAS in the numpy wheels), whose kernels have their own summation order and use
fused multiply-adds: no plain C loop gives the same bits. A kernel that calls the very
function numpy calls does. `numpy_gemv()` finds it in the library numpy loaded and
accepts it only after checking, on random products of the shapes the callers use, that
it gives exactly numpy's bits; anywhere else (another BLAS, another layout) it returns
None and the callers keep their numpy code.
"""

from __future__ import annotations

import ctypes
import glob
import os

import numpy as np

# cblas enums (cblas.h)
ROW_MAJOR, NO_TRANS = 101, 111

# (library file pattern beside numpy, symbol, integer type): the numpy wheels' OpenBLAS
# with 64-bit indices (ILP64) under its scipy_ prefix, then a 32-bit build
_CANDIDATES = (
    ("numpy.libs/*openblas*", "scipy_cblas_dgemv64_", ctypes.c_int64),
    ("numpy/.dylibs/*openblas*", "scipy_cblas_dgemv64_", ctypes.c_int64),
    ("numpy.libs/*openblas*", "scipy_cblas_dgemv", ctypes.c_int32),
    ("numpy/.dylibs/*openblas*", "scipy_cblas_dgemv", ctypes.c_int32),
)

_DDOT = {"scipy_cblas_dgemv64_": "scipy_cblas_ddot64_", "scipy_cblas_dgemv": "scipy_cblas_ddot"}

_found: dict[str, tuple[int, int, int] | None] = {}


def numpy_gemv() -> tuple[int, int] | None:
    """(address of cblas_dgemv, bytes of its integer type), or None. The function is
    cblas_dgemv(order, trans, m, n, alpha, a, lda, x, incx, beta, y, incy)."""
    found = numpy_blas()
    return None if found is None else (found[0], found[2])


def numpy_blas() -> tuple[int, int, int] | None:
    """(address of cblas_dgemv, address of cblas_ddot, bytes of their integer type), or
    None. numpy computes a 1-d dot product as 0.0 + cblas_ddot(n, x, incx, y, incy)."""
    if "blas" not in _found:
        _found["blas"] = _probe()
    return _found["blas"]


def _probe() -> tuple[int, int, int] | None:
    site = os.path.dirname(os.path.dirname(np.__file__))
    for pattern, symbol, int_type in _CANDIDATES:
        for path in sorted(glob.glob(os.path.join(site, pattern))):
            try:
                lib = ctypes.CDLL(path)  # already loaded by numpy: the same handle
                gemv = getattr(lib, symbol)
                ddot = getattr(lib, _DDOT[symbol])
            except (OSError, AttributeError):
                continue
            gemv.restype = None
            gemv.argtypes = (ctypes.c_int, ctypes.c_int, int_type, int_type, ctypes.c_double,
                             ctypes.c_void_p, int_type, ctypes.c_void_p, int_type,
                             ctypes.c_double, ctypes.c_void_p, int_type)
            ddot.restype = ctypes.c_double
            ddot.argtypes = (int_type, ctypes.c_void_p, int_type, ctypes.c_void_p, int_type)
            if _agrees_with_numpy(gemv) and _dot_agrees_with_numpy(ddot):
                return (ctypes.cast(gemv, ctypes.c_void_p).value,
                        ctypes.cast(ddot, ctypes.c_void_p).value, ctypes.sizeof(int_type))
    return None


def _dot_agrees_with_numpy(fn) -> bool:
    rng = np.random.default_rng(20261213)
    for n in (3, 4, 6):
        for _ in range(100):
            a = rng.standard_normal(n) * 10.0 ** rng.integers(-4, 5, size=n)
            b = rng.standard_normal(n) * 10.0 ** rng.integers(-4, 5, size=n)
            got = 0.0 + fn(n, a.ctypes.data, 1, b.ctypes.data, 1)
            if float(a @ b) != got or float(a.dot(b)) != got:
                return False
    return True


def _agrees_with_numpy(fn) -> bool:
    """The candidate gives numpy's bits for a @ x on the shapes the kernels use, with
    values spread over many magnitudes (a different summation order shows at once)."""
    rng = np.random.default_rng(20261212)
    for m, n in ((4, 36), (4, 6), (3, 3), (4, 100)):
        a = np.empty((m, n))
        x = np.empty(n)
        want = np.empty(m)
        got = np.empty(m)
        for _ in range(50):
            a[:] = rng.standard_normal((m, n)) * 10.0 ** rng.integers(-4, 5, size=(m, n))
            x[:] = rng.standard_normal(n) * 10.0 ** rng.integers(-4, 5, size=n)
            np.matmul(a, x, out=want)
            fn(ROW_MAJOR, NO_TRANS, m, n, 1.0, a.ctypes.data, n, x.ctypes.data, 1, 0.0,
               got.ctypes.data, 1)
            if not np.array_equal(want, got):
                return False
    return True
