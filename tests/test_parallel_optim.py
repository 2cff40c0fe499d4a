"""The optimiser's scenarios on worker processes (drillopt.optim.parallel): the same numbers
as in the calling process, whatever the number of workers."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import tomllib

from drillopt.optim.parallel import ScenarioPool
from drillopt.optim.problem import ScenarioEvaluator
from drillopt.optim.studyfile import load_study

STUDY_FILE = Path(__file__).resolve().parents[1] / "studies" / "robust_vs_nominal.toml"


@pytest.fixture(scope="module")
def study():
    """The shipped study, shortened to 0.4 s runs (window [0.2, 0.4] s) and 3 Gauss nodes."""
    data = tomllib.loads(STUDY_FILE.read_text(encoding="utf-8"))
    data["simulation"].update(t_end="0.4 s", window_start="0.2 s")
    data["scenarios"].update(rule="gauss", n=3)
    return load_study(data)


@pytest.fixture(scope="module")
def serial(study):
    return ScenarioEvaluator.from_study(study, compiler=None)


@pytest.mark.parametrize("workers", [2, 3])
def test_parallel_scenarios_equal_serial_bit_for_bit(study, serial, workers):
    """Values and gradients at two points, on 2 and 3 worker processes (3 scenarios: parts of
    2 + 1 and 1 + 1 + 1), against the serial evaluator's mapped Functions."""
    par = ScenarioEvaluator.from_study(study, compiler=None, workers=workers)
    try:
        assert isinstance(par.pool, ScenarioPool) and par.pool.workers == workers
        z0 = study.start_point()
        for z in (z0, z0 * np.array([0.9, 1.1, 0.95])):
            a, b = serial.evaluate(z), par.evaluate(z)
            for name, val in a.values.items():
                assert np.array_equal(val, b.values[name]), name
            for name, g in a.gradients.items():
                assert np.array_equal(g, b.gradients[name]), name
            v = serial.evaluate(z * 1.01, derivatives=False)
            w = par.evaluate(z * 1.01, derivatives=False)
            assert all(np.array_equal(v.values[n], w.values[n]) for n in v.values)
        assert (par.gradient_simulations, par.simulations) == (6, 6)  # 2 points x 3
    finally:
        par.pool.close()


@pytest.mark.parametrize("bad", [0, -1, 1.5, True])
def test_workers_must_be_a_positive_integer(study, bad):
    with pytest.raises(ValueError, match="workers: got"):
        ScenarioEvaluator.from_study(study, compiler=None, workers=bad)
