"""Single-threaded BLAS while SNGP computes.

SNGP's matrix products are small (a few rows of the head pool times n rows).
A threaded BLAS (numpy's OpenBLAS starts one thread per core) spends more on
waking and synchronising its threads than on the product, and on a shared
machine its spinning threads steal the cores other runs need. Measured on the
2-core development machine under load, a hopper fit (2000 rows, 4000
generations): 14.5 s of CPU with OpenBLAS's default threads, 1.7 s with one.

``single_threaded_blas()`` limits BLAS to one thread for the duration of a
block and restores the previous setting: through threadpoolctl when it is
installed, otherwise by calling OpenBLAS's own setter found among the loaded
libraries (Linux), otherwise not at all (then set OPENBLAS_NUM_THREADS=1).
"""

from __future__ import annotations

import contextlib
import ctypes

_SETTERS = ("openblas_set_num_threads", "scipy_openblas_set_num_threads64_", "openblas_set_num_threads64_",
            "scipy_openblas_set_num_threads")
_cache: list | None = None


def _openblas_handles() -> list:
    """(get, set) function pairs of every OpenBLAS loaded in this process."""
    global _cache
    if _cache is not None:
        return _cache
    found = []
    try:
        with open("/proc/self/maps") as f:
            paths = sorted({line.split()[-1] for line in f if "openblas" in line.lower() and "/" in line})
    except OSError:
        paths = []
    for path in paths:
        try:
            lib = ctypes.CDLL(path)
        except OSError:
            continue
        for name in _SETTERS:
            getter = name.replace("_set_", "_get_")
            if hasattr(lib, name) and hasattr(lib, getter):
                get, set_ = getattr(lib, getter), getattr(lib, name)
                get.restype, set_.argtypes = ctypes.c_int, [ctypes.c_int]
                found.append((get, set_))
                break
    _cache = found
    return found


@contextlib.contextmanager
def single_threaded_blas():
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:
        threadpool_limits = None
    if threadpool_limits is not None:
        with threadpool_limits(limits=1, user_api="blas"):
            yield
        return
    handles = _openblas_handles()
    before = [get() for get, _ in handles]
    for _, set_ in handles:
        set_(1)
    try:
        yield
    finally:
        for (_, set_), n in zip(handles, before):
            set_(n)
