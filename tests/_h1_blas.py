"""One OpenBLAS thread for the dense linear algebra of a test module.

The dense eigenproblems of the FE models (scipy.linalg.eigh in compute_modes, the Campbell
diagram's spectra) run on OpenBLAS, which starts a thread per core. The test session runs one
pytest-xdist worker per core, so the BLAS threads of each worker compete with the other worker
(and with anything else on the machine): measured on 2 busy cores, an 800 x 800 eigh took 2.4 s
with OpenBLAS' 2 threads against 0.14 s with one. :func:`single_blas_thread` sets every loaded
OpenBLAS (NumPy's and SciPy's each bundle one) to one thread and restores the counts after; a
no-op where the libraries are not found (another BLAS, another system). The numbers computed
do not depend on it beyond round-off, inside the tolerances of the tests that use it.
"""

from __future__ import annotations

import contextlib
import ctypes

#: (set, get) entry points of OpenBLAS' thread count, by build (ILP64 scipy-openblas, LP64
#: scipy-openblas, plain OpenBLAS)
_ENTRY_POINTS = (
    ("scipy_openblas_set_num_threads64_", "scipy_openblas_get_num_threads64_"),
    ("scipy_openblas_set_num_threads", "scipy_openblas_get_num_threads"),
    ("openblas_set_num_threads", "openblas_get_num_threads"),
)


def _openblas_libraries() -> list[tuple]:
    try:
        with open("/proc/self/maps") as f:
            maps = f.read()
    except OSError:
        return []
    paths = sorted(
        {
            line.split()[-1]
            for line in maps.splitlines()
            if "openblas" in line.lower() and line.split()[-1].startswith("/")
        }
    )
    out = []
    for path in paths:
        try:
            lib = ctypes.CDLL(path)
        except OSError:
            continue
        for set_name, get_name in _ENTRY_POINTS:
            if hasattr(lib, set_name) and hasattr(lib, get_name):
                out.append((getattr(lib, set_name), getattr(lib, get_name)))
                break
    return out


@contextlib.contextmanager
def single_blas_thread():
    """One OpenBLAS thread in every loaded OpenBLAS while the context is open (module
    docstring)."""
    import numpy  # noqa: F401  (both libraries loaded before they are looked up)
    import scipy.linalg  # noqa: F401

    libs = _openblas_libraries()
    before = [get() for _, get in libs]
    for set_, _ in libs:
        set_(1)
    try:
        yield
    finally:
        for (set_, _), n in zip(libs, before, strict=True):
            set_(n)
