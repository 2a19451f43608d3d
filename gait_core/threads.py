"""One measurement, one core: keep the math libraries' worker threads out of its way.

A measurement is sequential work on one core, but numpy, scipy and OpenCV keep thread pools
of their own (each with a copy of OpenBLAS, whose idle workers spin).  With one measurement
per core those spinning workers take the other measurements' cores, and the products a
measurement makes gain nothing from a second thread.  :func:`single_threaded` limits OpenBLAS
and OpenCV to one thread while a measurement runs and restores what was set before.
What it saves: ``docs/method_notes.md`` (*gait_core.threads*) and BENCHMARKS.md.
"""
from __future__ import annotations

import ctypes
import glob
import os
import sys
import threading
from contextlib import contextmanager

import cv2

__all__ = ["single_threaded", "blas_thread_counts"]

# (get, set) entry points of the OpenBLAS builds in the PyPI wheels: numpy's 64-bit-index
# build (suffix 64_), scipy's (prefix scipy_), and the plain names (OpenCV's, older wheels).
_OPENBLAS_ENTRY_POINTS = (
    ("openblas_get_num_threads64_", "openblas_set_num_threads64_"),
    ("scipy_openblas_get_num_threads64_", "scipy_openblas_set_num_threads64_"),
    ("scipy_openblas_get_num_threads", "scipy_openblas_set_num_threads"),
    ("openblas_get_num_threads", "openblas_set_num_threads"),
)

_lock = threading.Lock()
_depth = 0
_saved: list = []          # (setter, count) of each library, and OpenCV's, while limited
_libraries: list | None = None
_libraries_modules = -1    # len(sys.modules) when _libraries was found


def _loaded_library_paths() -> list[str]:
    """Paths of the OpenBLAS libraries loaded in this process."""
    paths: set[str] = set()
    try:
        with open("/proc/self/maps", encoding="utf-8", errors="replace") as maps:
            for line in maps:
                path = line.rstrip("\n").split(maxsplit=5)[-1] if "/" in line else ""
                if "openblas" in os.path.basename(path).lower():
                    paths.add(path)
    except OSError:
        # Not Linux: the wheels keep their libraries beside the packages.
        import numpy

        site = os.path.dirname(os.path.dirname(numpy.__file__))
        for pattern in ("*.libs/*openblas*", "*/.dylibs/*openblas*"):
            paths.update(glob.glob(os.path.join(site, pattern)))
    return sorted(paths)


def _openblas_libraries() -> list:
    """``(path, get, set)`` ctypes functions of every OpenBLAS loaded in this process.

    Found again only when modules were imported since the last search: scanning the
    process's mappings costs ~2 ms, and a library comes with the import of the package
    that brings it (cvxpy's solvers bring their own copy on first use).
    """
    global _libraries, _libraries_modules
    if _libraries is None or _libraries_modules != len(sys.modules):
        _libraries_modules = len(sys.modules)
        found = []
        for path in _loaded_library_paths():
            try:
                library = ctypes.CDLL(path)
            except OSError:
                continue
            for get_name, set_name in _OPENBLAS_ENTRY_POINTS:
                getter, setter = getattr(library, get_name, None), getattr(library, set_name, None)
                if getter is not None and setter is not None:
                    getter.restype, getter.argtypes = ctypes.c_int, []
                    setter.restype, setter.argtypes = None, [ctypes.c_int]
                    found.append((path, getter, setter))
                    break
        _libraries = found
    return _libraries


def blas_thread_counts() -> dict[str, int]:
    """Threads each loaded OpenBLAS may use now.

    Returns
    -------
    dict of str to int
        By library file name; empty if none is found.
    """
    return {os.path.basename(path): int(getter()) for path, getter, _ in _openblas_libraries()}


@contextmanager
def single_threaded():
    """Run the enclosed code with OpenBLAS and OpenCV limited to one thread each.

    The limits are process-wide (the libraries have no other kind) and nest: they are set
    on the first entry and the previous thread counts restored on the last exit, also
    when measurements run in several threads at once.  Where no OpenBLAS is found (another
    BLAS, another platform) only OpenCV is limited.

    Examples
    --------
    >>> import cv2
    >>> from gait_core.threads import single_threaded
    >>> before = cv2.getNumThreads()
    >>> with single_threaded():
    ...     cv2.getNumThreads()
    1
    >>> cv2.getNumThreads() == before
    True
    """
    global _depth
    with _lock:
        if _depth == 0:
            _saved.clear()
            for _, getter, setter in _openblas_libraries():
                _saved.append((setter, int(getter())))
                setter(1)
            _saved.append((cv2.setNumThreads, cv2.getNumThreads()))
            cv2.setNumThreads(1)
        _depth += 1
    try:
        yield
    finally:
        with _lock:
            _depth -= 1
            if _depth == 0:
                for setter, count in _saved:
                    setter(count)
                _saved.clear()
