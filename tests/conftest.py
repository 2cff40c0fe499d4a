"""Fixtures shared by the test modules.

The code cache of a test session: every test compiles into one folder of its own,
``drillopt-test-codegen-<uid>`` in the temporary directory (or ``$DRILLOPT_TEST_CACHE_DIR``),
never into the user's cache. The workers of pytest-xdist and the processes the tests start
share it (through ``DRILLOPT_CACHE_DIR``), so a kernel that several modules need is compiled
once per machine, not once per module; a fresh machine (CI) starts it empty. Tests of the cache
itself set ``DRILLOPT_CACHE_DIR`` to folders of their own.

The optimisation level of the C compiler: -O1 (``DRILLOPT_OPT_LEVEL``, or the level that
variable already holds when the session starts), which compiles the kernels in a third to a half
of -O3's time and gives the same bits (IEEE semantics at every level; -O0 and -O1 checked with
tests/test_lane_kernel.py and tests/test_dynamics_consistency.py), except in those two
modules (:data:`PRODUCTION_FLAGS`): they test the production compiled path bit for bit, with the
default flags.

The order of a session (pytest-xdist): whole modules go to the workers, the longest first
(:data:`LONGEST_FIRST`), so that the session ends on short modules, both workers busy to the end,
and a module's fixtures (its simulators, studies and compiled kernels) are built by one worker,
not by both. Only the order and the split among workers change, not what runs; ``--dist`` with
another mode than the default ``load`` keeps that mode.

One BLAS thread per process: the session runs one pytest-xdist worker per core, and OpenBLAS
(NumPy's and SciPy's) starts a thread per core in each, so the workers' dense eigenproblems
competed for the cores (measured on 2 busy cores: an 800 x 800 ``eigh`` 2.4 s with OpenBLAS' 2
threads, 0.14 s with one). ``OPENBLAS_NUM_THREADS``, ``OMP_NUM_THREADS`` and ``MKL_NUM_THREADS``
are set to 1 (unless already set) when this file is loaded, before the workers start, so the
workers and the processes the tests start read them; in the process of a ``-n 0`` session, where
NumPy was loaded first, ``threadpoolctl`` sets the loaded libraries to one thread. The numbers do
not depend on it beyond round-off.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import pytest
from threadpoolctl import threadpool_limits

from drillopt.dynamics.compile import find_compiler

#: The thread-count variables of the BLAS and OpenMP libraries (module docstring)
BLAS_THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")
for _name in BLAS_THREAD_VARIABLES:
    os.environ.setdefault(_name, "1")


def _test_cache() -> Path:
    user = str(os.getuid()) if hasattr(os, "getuid") else "user"
    default = Path(tempfile.gettempdir()) / f"drillopt-test-codegen-{user}"
    path = Path(os.environ.get("DRILLOPT_TEST_CACHE_DIR", default))
    path.mkdir(mode=0o700, parents=True, exist_ok=True)
    return path


#: The optimisation level of the session's compiled code (module docstring)
TEST_OPT_LEVEL = os.environ.get("DRILLOPT_OPT_LEVEL") or "-O1"
#: The modules that compile with the production flags (the default -O3)
PRODUCTION_FLAGS = ("test_lane_kernel.py", "test_dynamics_consistency.py")


@pytest.fixture(scope="module", autouse=True)
def optimisation_level(request):
    """``DRILLOPT_OPT_LEVEL`` for a module (module docstring): unset in the modules of
    :data:`PRODUCTION_FLAGS`, :data:`TEST_OPT_LEVEL` elsewhere; worker processes and CLI
    subprocesses inherit it."""
    with pytest.MonkeyPatch.context() as mp:
        if request.path.name in PRODUCTION_FLAGS:
            mp.delenv("DRILLOPT_OPT_LEVEL", raising=False)
        else:
            mp.setenv("DRILLOPT_OPT_LEVEL", TEST_OPT_LEVEL)
        yield


@pytest.fixture(scope="session", autouse=True)
def single_blas_thread():
    """One thread in every BLAS and OpenMP library this process has loaded (module
    docstring); the counts are restored at the end of the session."""
    with threadpool_limits(limits=1):
        yield


@pytest.fixture(scope="session", autouse=True)
def session_codegen_cache():
    """The session's code cache (module docstring), for every test."""
    with pytest.MonkeyPatch.context() as mp:
        path = _test_cache()
        mp.setenv("DRILLOPT_CACHE_DIR", str(path))
        yield path


@pytest.fixture(scope="module")
def private_codegen_cache(session_codegen_cache):
    """The session's code cache with compiling allowed (DRILLOPT_NO_COMPILE unset) for one
    module; worker processes and CLI subprocesses inherit it through the environment.
    Use with ``pytestmark = pytest.mark.usefixtures("private_codegen_cache")``."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("DRILLOPT_CACHE_DIR", str(session_codegen_cache))
        mp.delenv("DRILLOPT_NO_COMPILE", raising=False)
        yield session_codegen_cache


#: The machine's C compiler, found before any test sets DRILLOPT_NO_COMPILE (None without one,
#: or when the session runs with DRILLOPT_NO_COMPILE set)
MACHINE_COMPILER = find_compiler()


@pytest.fixture(scope="module")
def virtual_machine(session_codegen_cache):
    """CasADi's virtual machine for one module: ``DRILLOPT_NO_COMPILE=1``, which worker
    processes and CLI subprocesses inherit. For the modules that check plumbing (batches,
    workers, stores, resuming, the command line) on short runs, not the compiled code: its bits
    are the virtual machine's (tests/test_dynamics_consistency.py, tests/test_lane_kernel.py),
    and a run of 0.4 to 1 s there takes 0.1 to 1 s, where compiling its kernel takes 4 to 14 s.
    A test of such a module that compiles all the same passes ``compiler=machine_compiler``.
    Use with ``pytestmark = pytest.mark.usefixtures("virtual_machine")``."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("DRILLOPT_NO_COMPILE", "1")
        yield session_codegen_cache


@pytest.fixture(scope="session")
def machine_compiler():
    """The machine's C compiler (:data:`MACHINE_COMPILER`), for a compiled run in a module on
    the virtual machine; the test is skipped without one."""
    if MACHINE_COMPILER is None:
        pytest.skip("no C compiler")
    return MACHINE_COMPILER


#: The modules that take longest from an empty code cache, longest first (measured on 2 quiet
#: cores after this session's cuts and the single BLAS thread: 46 s down to 8 s of worker time
#: each; the others take less and keep their order). Only the balance of the workers depends on
#: this list: a stale one costs time, not results.
LONGEST_FIRST = (
    "test_optim_gradients.py",
    "test_montecarlo.py",
    "test_dynamics_consistency.py",
    "test_cli_nonlinear.py",
    "test_lane_kernel.py",
    "test_acceptance.py",
    "test_nonlinear_forces.py",
    "test_interrupts.py",
    "test_cli_optim.py",
    "test_nonlinear_dynamics.py",
    "test_dynamics_physics.py",
    "test_map.py",
    "test_parallel_optim.py",
    "test_optim_fatigue.py",
    "test_uncertain_inputs.py",
    "test_campbell.py",
    "test_cli_simulate.py",
    "test_optim_top_drive.py",
    "test_map_stresses.py",
    "test_optim_seed.py",
    "test_optim_lateral.py",
)


@pytest.hookimpl(trylast=True)
def pytest_collection_modifyitems(session, config, items):
    """The modules of LONGEST_FIRST first, in its order; the tests of a module, and the other
    modules, in the order pytest gives them (a stable sort)."""
    rank = {name: i for i, name in enumerate(LONGEST_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(LONGEST_FIRST)))


@pytest.hookimpl(tryfirst=True, optionalhook=True)
def pytest_xdist_make_scheduler(config, log):
    """pytest-xdist's default ``load`` mode by whole modules, in the collection's order (the
    module docstring): xdist's ``loadscope`` without its reordering by test count."""
    if config.getvalue("dist") != "load":
        return None
    from xdist.scheduler import LoadScopeScheduling

    config.option.loadscopereorder = False
    return LoadScopeScheduling(config, log)
