"""The command line's behaviour is unchanged: a fresh fingerprint equals the stored one.

``tests/acceptance.py`` fingerprints the ``drillopt`` console script (every key and value of
its JSON, timings and paths left out); ``tests/data/acceptance_reference.json`` was taken of
the code before the package was re-laid out by stage. The quick commands run in the suite, on
CasADi's virtual machine (``DRILLOPT_NO_COMPILE=1``: 18 s of CPU from an empty code cache, where
compiling their kernels and running them took 37 s), which gives the compiled kernels' numbers
bit for bit (tests/test_dynamics_consistency.py, tests/test_lane_kernel.py); the optimiser's
(about 2 minutes) and the shipped robust study's (about 10 minutes), compiled, are marked slow
(``pytest -m slow``).
"""

from __future__ import annotations

import json
import shutil
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))
import acceptance  # noqa: E402

EXE = shutil.which("drillopt", path=str(Path(sys.executable).parent)) or shutil.which("drillopt")
REFERENCE = json.loads(acceptance.REFERENCE.read_text())
QUICK = ["modes", "simulate_seed", "simulate_steady", "simulate_nonlinear", "montecarlo"]
OPTIMISER = ["optimize_nominal", "optimize_robust_scp", "compare_small"]

pytestmark = pytest.mark.skipif(EXE is None, reason="the drillopt console script is not installed")


#: floats compared to this relative difference: bit for bit within one build of NumPy, SciPy
#: and LAPACK, but another build's round-off in the eigen-solve reaches the stick-slip runs'
#: metrics at up to 1.1e-10 (measured between NumPy 2.4.6 / SciPy 1.17.1 and the builds the
#: reference was taken with), and the differences of nearly equal numbers (the steady run's
#: severity) more; a change of behaviour is far above it
RTOL = 1e-9


def _check(names: list[str], full: bool = False, compile: bool = True) -> None:
    now = acceptance.capture(EXE, full=full, only=names, compile=compile)
    assert sorted(now) == sorted(names)
    diffs = acceptance.differences({k: REFERENCE[k] for k in names}, now, rtol=RTOL)
    assert not diffs, diffs[:20]


def test_the_reference_holds_every_command():
    assert set(REFERENCE) == {*QUICK, *OPTIMISER, "compare_shipped"}
    # the fingerprint keeps what matters: metrics, dispersions, setpoints, solver reports
    assert REFERENCE["simulate_seed"]["json"]["stick_slip_severity"] == pytest.approx(
        0.94375, abs=1e-5
    )
    assert (
        "rop" in REFERENCE["montecarlo"]["json"]
        and "report" in REFERENCE["optimize_nominal"]["json"]
    )
    assert "verification" in REFERENCE["compare_shipped"]["json"]


def test_the_comparison_sees_a_change():
    a = {"x": {"json": {"k": 1.0, "l": [1, 2]}}}
    assert acceptance.differences(a, {"x": {"json": {"k": 1.0 + 1e-16, "l": [1, 2]}}}) == []
    assert acceptance.differences(a, {"x": {"json": {"k": 1.0000000000000002, "l": [1, 2]}}})
    assert acceptance.differences(a, {"x": {"json": {"k": 1.0, "l": [1, 2], "m": 0}}})
    assert acceptance.differences(a, {"x": {"json": {"k": 1, "l": [1, 2]}}})  # int vs float


@pytest.mark.parametrize("name", QUICK)
def test_quick_commands_unchanged(name):
    """One quick command per test (each a process of its own), so that the workers of
    pytest-xdist share them); on the virtual machine (module docstring)."""
    _check([name], compile=False)


@pytest.mark.slow
def test_optimiser_commands_unchanged():
    _check(OPTIMISER)


@pytest.mark.slow
def test_shipped_robust_study_unchanged():
    _check(["compare_shipped"], full=True)
