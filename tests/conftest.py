"""Fixtures shared by the test modules."""

from __future__ import annotations

import pytest


@pytest.fixture(scope="module")
def private_codegen_cache(tmp_path_factory):
    """A fresh code-generation cache for one test module: its tests never touch the user's
    cache, and they share what the module compiles (worker processes and CLI subprocesses
    inherit it through the environment). Compiling is allowed (DRILLOPT_NO_COMPILE unset).
    Use with ``pytestmark = pytest.mark.usefixtures("private_codegen_cache")``."""
    with pytest.MonkeyPatch.context() as mp:
        path = tmp_path_factory.mktemp("codegen")
        mp.setenv("DRILLOPT_CACHE_DIR", str(path))
        mp.delenv("DRILLOPT_NO_COMPILE", raising=False)
        yield path
