"""Fixtures shared by the test modules.

The code cache of a test session: every test compiles into one folder of its own,
``drillopt-test-codegen-<uid>`` in the temporary directory (or ``$DRILLOPT_TEST_CACHE_DIR``),
never into the user's cache. The workers of pytest-xdist and the processes the tests start
share it (through ``DRILLOPT_CACHE_DIR``), so a kernel that several modules need is compiled
once per machine, not once per module; a fresh machine (CI) starts it empty. Tests of the cache
itself set ``DRILLOPT_CACHE_DIR`` to folders of their own.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import pytest


def _test_cache() -> Path:
    user = str(os.getuid()) if hasattr(os, "getuid") else "user"
    default = Path(tempfile.gettempdir()) / f"drillopt-test-codegen-{user}"
    path = Path(os.environ.get("DRILLOPT_TEST_CACHE_DIR", default))
    path.mkdir(mode=0o700, parents=True, exist_ok=True)
    return path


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
