"""Monte Carlo studies of the random weight-on-hook (docs/model.md sections 8-9).

1. :class:`drillopt.uq.scenarios.ScenarioRunner`: a scenario's numbers do not depend on the batch it
   is in; against :func:`drillopt.dynamics.simulation.simulate` (a known failure by one ulp in the
   last steps, see test_scenario_equals_simulate); metrics, hook load, bad inputs.
2. Failures: scenarios that diverge or do not converge are reported and do not touch the others.
3. The same seed gives the same numbers on every executor ("serial", "processes", "dask") and
   for every batch size.
4. Kill and resume: a partial study (``max_batches``, a SIGKILLed ``drillopt montecarlo``) resumed
   gives the store of an uninterrupted run, bit for bit; resuming another study is refused.
5. Ctrl-C (KeyboardInterrupt in the progress callback): StudyInterrupted, then resume.
6. :class:`drillopt.uq.montecarlo.MonteCarloResult`: load, xarray, statistics, summary.
7. ``drillopt montecarlo``: JSON report, figures, bad input.

Comparisons are exact (``np.array_equal``, NaN-aware, same dtype): the numbers of a realisation
are fixed by the study seed and its index, so nothing but the wall times may differ.

The runs are on CasADi's virtual machine (tests/conftest.py, ``virtual_machine``): the module
checks batches, executors, stores and the command line, not the compiled kernels, whose bits
equal the virtual machine's (tests/test_dynamics_consistency.py, tests/test_lane_kernel.py).
The failing scenarios' runner is compiled (its failures against simulate() on the virtual
machine, section 2: the compiled kernel stops a column where the virtual machine does).
"""

from __future__ import annotations

import dataclasses
import functools
import importlib
import json
import math
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
import zarr

from drillopt.cli import common, main
from drillopt.dynamics.results import series_metrics
from drillopt.dynamics.simulation import SimulationError, simulate, simulator
from drillopt.dynamics.system import DynamicsOptions
from drillopt.io.casefile import load_case
from drillopt.uq.ensemble import ensemble_statistics
from drillopt.uq.laws import HookLoadBeta
from drillopt.uq.montecarlo import (
    MonteCarloResult,
    MonteCarloStudy,
    StudyInterrupted,
    run_montecarlo,
)
from drillopt.uq.scenarios import METRICS, SERIES, STATUS, ScenarioRunner

REPO = Path(__file__).resolve().parents[1]
PNG = b"\x89PNG\r\n\x1a\n"
#: A_bit of the seed case (8.5 in hole), m^2, for the MSE
BIT_AREA = math.pi * load_case("ritto2009").borehole.diameter ** 2 / 4
#: the per-step series of a Result that a ScenarioBatch keeps as they are
PLAIN_SERIES = ("rop", "bit_speed", "torque_on_bit", "force_on_bit", "top_drive_torque")
#: the per-node series of a Result and the batch series holding their maximum over the nodes
NODE_SERIES = {
    "lateral_displacement": "max_lateral_displacement",
    "contact_force": "max_contact_force",
}
#: an initial deflection of the first lateral mode in both planes puts the collars (clearance
#: 35.7 mm) into the wall, so that the contact forces are exercised
CONTACT_OPTIONS = DynamicsOptions(t_end=0.5, initial_deflection=0.03)
#: batch 4 with 5 deviations: one full batch and one padded batch of one scenario
CONTACT_BATCH = 4
CONTACT_DEVIATIONS = (-5e3, 0.0, 4e3, 2e3, -1e3)
#: the scenario compared with simulate(): inside the full batch, non-zero deviation
CONTACT_INDEX = 2
#: options of the Monte Carlo studies (1 s runs, 500 steps)
MC_OPTIONS = DynamicsOptions(t_end=1.0)
#: arrays of a store that hold wall times, not results
TIMINGS = ("batch_wall_time",)


#: CasADi's virtual machine for this module, but for the failing scenarios' runner
pytestmark = pytest.mark.usefixtures("virtual_machine")


@pytest.fixture(scope="module")
def case():
    return load_case("ritto2009")


# ------------------------------------------------------------------------------------------------
# helpers
# ------------------------------------------------------------------------------------------------


def same(a, b) -> bool:
    """Bit for bit: same dtype, same shape, same values (NaN equal to NaN)."""
    a, b = np.asarray(a), np.asarray(b)
    return a.dtype == b.dtype and a.shape == b.shape and np.array_equal(a, b, equal_nan=True)


def assert_same_batch(a, b, rows_a=slice(None), rows_b=slice(None)) -> None:
    """Rows ``rows_a`` of ScenarioBatch ``a`` equal rows ``rows_b`` of ``b``, bit for bit."""
    assert same(a.time, b.time)
    for name in SERIES:
        assert same(a.series[name][rows_a], b.series[name][rows_b]), name
    for name in METRICS:
        assert same(a.metrics[name][rows_a], b.metrics[name][rows_b]), name
    assert same(a.iterations[rows_a], b.iterations[rows_b])
    assert same(a.status[rows_a], b.status[rows_b])
    assert same(a.failure_time[rows_a], b.failure_time[rows_b])
    assert same(a.hook_load[rows_a], b.hook_load[rows_b])
    assert same(a.deviations[rows_a], b.deviations[rows_b])


def store_arrays(path) -> dict[str, np.ndarray]:
    group = zarr.open_group(store=str(path), mode="r")
    return {name: np.asarray(group[name][:]) for name in sorted(group.array_keys())}


def assert_same_store(path_a, path_b, skip=TIMINGS) -> None:
    """Every array of two stores, bit for bit, and the same study; the wall times (``skip``)
    only have the same dtype and shape and are all there."""
    a, b = store_arrays(path_a), store_arrays(path_b)
    assert sorted(a) == sorted(b)
    differ = [k for k in a if k not in skip and not same(a[k], b[k])]
    assert differ == []
    for k in skip:
        assert a[k].dtype == b[k].dtype and a[k].shape == b[k].shape, k
        assert (a[k] > 0).all() and (b[k] > 0).all(), k
    ga = zarr.open_group(store=str(path_a), mode="r")
    gb = zarr.open_group(store=str(path_b), mode="r")
    assert ga.attrs["study_key"] == gb.attrs["study_key"]
    assert ga.attrs["drillopt_study"] == gb.attrs["drillopt_study"]


def failure_index(batch, k: int) -> int:
    """Index of the first failed step of scenario k (failure_time is a multiple of dt)."""
    dt = batch.time[1] - batch.time[0]
    return int(round(batch.failure_time[k] / dt))


def mc_study(case, **kw) -> MonteCarloStudy:
    base = dict(sigma=5e3, samples=10, seed=7, options=MC_OPTIONS, batch=4)
    base.update(kw)
    return MonteCarloStudy(case, **base)


# ------------------------------------------------------------------------------------------------
# 1. the scenario runner
# ------------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def contact_runner(case):
    return ScenarioRunner(case, CONTACT_OPTIONS, batch=CONTACT_BATCH)


@pytest.fixture(scope="module")
def contact_batch(contact_runner):
    return contact_runner.run(CONTACT_DEVIATIONS)


@pytest.fixture(scope="module")
def contact_result(case):
    return simulate(
        case,
        CONTACT_OPTIONS,
        hook_load_deviation=CONTACT_DEVIATIONS[CONTACT_INDEX],
        keep_states=True,
    )


def test_contact_is_active(contact_batch):
    """The collars touch the wall in every scenario (so the contact forces are compared)."""
    assert (contact_batch.status == STATUS["ok"]).all(), contact_batch.messages
    assert (contact_batch.series["max_contact_force"] > 0).any(axis=1).all()
    assert contact_batch.series["max_lateral_displacement"].shape == (5, 251)


def test_scenario_in_batch_equals_scenario_alone(contact_runner, contact_batch):
    """Each scenario of a full batch (and of the padded one) gives the bits of its deviation run
    alone (a batch of one real scenario and three padding copies)."""
    assert contact_batch.size == len(CONTACT_DEVIATIONS)
    for k, dev in enumerate(CONTACT_DEVIATIONS):
        alone = contact_runner.run([dev])
        assert alone.size == 1
        assert_same_batch(contact_batch, alone, slice(k, k + 1), slice(0, 1))


def test_hook_load_is_w2_minus_fc_plus_deviation(case, contact_batch, contact_result):
    dev = np.asarray(CONTACT_DEVIATIONS)
    w2, f_c = case.hook_load.maximum, case.operating_point.bit_force
    assert same(contact_batch.hook_load, w2 - f_c + dev)
    assert (contact_result["hook_load"] == contact_batch.hook_load[CONTACT_INDEX]).all()


#: the metrics that need a series a Monte Carlo store does not keep (the top drive's power)
NO_SERIES = ("max_top_drive_power_w",)


def test_metrics_are_series_metrics_of_the_series(case, contact_batch):
    """With save_every = 1 the metrics are :func:`series_metrics` of the batch's own series
    (all but the top drive's power: the store has no power series; it is checked against the
    run's metrics in test_metrics_window_equals_result_metrics)."""
    omega = case.operating_point.rotary_speed
    for k in range(contact_batch.size):
        s = {name: contact_batch.series[name][k] for name in SERIES}
        met = series_metrics(
            contact_batch.time,
            {
                "rop": s["rop"],
                "bit_speed": s["bit_speed"],
                "force_on_bit": s["force_on_bit"],
                "torque_on_bit": s["torque_on_bit"],
                "top_drive_torque": s["top_drive_torque"],
                "iterations": contact_batch.iterations[k],
                "lateral_displacement": s["max_lateral_displacement"],
                "contact_force": s["max_contact_force"],
            },
            omega,
            bit_area=BIT_AREA,
        )
        for name in METRICS:
            if name not in NO_SERIES:
                assert contact_batch.metrics[name][k] == pytest.approx(met[name], rel=1e-12), name


def test_scenario_equals_simulate(contact_batch, contact_result):
    """A scenario of a batch equals simulate(case, options, hook_load_deviation=dev), bit for
    bit: the series, their maximum over the nodes and the metrics."""
    k, res = CONTACT_INDEX, contact_result
    assert same(res.time, contact_batch.time)
    for name in PLAIN_SERIES:
        assert same(res[name], contact_batch.series[name][k]), name
    for name, batch_name in NODE_SERIES.items():
        assert same(res[name].max(axis=1), contact_batch.series[batch_name][k]), name
    met = res.metrics()
    for name in METRICS:
        assert contact_batch.metrics[name][k] == pytest.approx(met[name], rel=1e-12), name


def test_metrics_window_equals_result_metrics(case, contact_batch, contact_result):
    """The runner's window is the window of series_metrics and of result.metrics(window).

    The comparison with the Result holds because this window ends before the last steps, where
    the series differ by an ulp (test_scenario_equals_simulate compares the whole run)."""
    window = (0.1, 0.4)
    runner = ScenarioRunner(case, CONTACT_OPTIONS, batch=CONTACT_BATCH, window=window)
    k = CONTACT_INDEX
    out = runner.run([CONTACT_DEVIATIONS[k]])
    own = series_metrics(
        out.time,
        {
            "rop": out.series["rop"][0],
            "bit_speed": out.series["bit_speed"][0],
            "force_on_bit": out.series["force_on_bit"][0],
            "torque_on_bit": out.series["torque_on_bit"][0],
            "top_drive_torque": out.series["top_drive_torque"][0],
            "iterations": out.iterations[0],
            "lateral_displacement": out.series["max_lateral_displacement"][0],
            "contact_force": out.series["max_contact_force"][0],
        },
        case.operating_point.rotary_speed,
        window,
        bit_area=BIT_AREA,
    )
    met = contact_result.metrics(window=window)
    for name in METRICS:
        if name not in NO_SERIES:
            assert out.metrics[name][0] == pytest.approx(own[name], rel=1e-12), name
        assert out.metrics[name][0] == pytest.approx(met[name], rel=1e-12), name
    assert np.isfinite([out.metrics[n][0] for n in METRICS]).all()
    # the window is applied (the whole run gives another mean ROP)
    assert out.metrics["mean_rop_m_per_s"][0] != contact_batch.metrics["mean_rop_m_per_s"][k]


def test_save_every_keeps_every_kth_step(case, contact_batch):
    """save_every = 5 keeps steps 0, 5, 10, ... of the same series; the metrics still read every
    step, so they are those of save_every = 1."""
    runner = ScenarioRunner(case, CONTACT_OPTIONS, batch=CONTACT_BATCH, save_every=5)
    out = runner.run(CONTACT_DEVIATIONS)
    assert same(out.time, runner.saved_time())
    assert same(out.time, contact_batch.time[::5])
    for name in SERIES:
        assert same(out.series[name], contact_batch.series[name][:, ::5]), name
    assert same(out.iterations, contact_batch.iterations[:, ::5])
    for name in METRICS:
        assert same(out.metrics[name], contact_batch.metrics[name]), name


@pytest.mark.parametrize(
    ("kw", "field"),
    [
        ({"batch": 0}, "batch"),
        ({"batch": 2.5}, "batch"),
        ({"save_every": 0}, "save_every"),
        ({"window": (0.2, 0.6)}, "window"),  # t_end = 0.5 s
        ({"window": (0.3, 0.1)}, "window"),
    ],
)
def test_runner_bad_input(case, kw, field):
    with pytest.raises(ValueError, match=rf"^{field}: got"):
        ScenarioRunner(case, CONTACT_OPTIONS, **{"batch": 3, **kw})


def test_runner_empty_deviations(contact_runner):
    with pytest.raises(ValueError, match=r"^deviations: got"):
        contact_runner.run([])


# ------------------------------------------------------------------------------------------------
# 2. failures
# ------------------------------------------------------------------------------------------------

#: batch 4, chunks of 128 steps over 500 steps (3 full chunks and one of 116): -300 kN (much more
#: weight on bit) stops converging at 0.428 s, in the second chunk; 1e16 N makes the modal
#: accelerations exceed the divergence limit at the first step
FAIL_DEVIATIONS = (0.0, -300e3, 20e3, 1e16, -20e3, 5e3)
FAIL_STATUS = ("ok", "not converged", "ok", "diverged", "ok", "ok")
FAIL_OPTIONS = DynamicsOptions(t_end=1.0)
FAIL_CHUNK = 128


@pytest.fixture(scope="module")
def failure_runner(case, machine_compiler):
    """Compiled: the failures of the compiled kernel (the others in this module are on the
    virtual machine)."""
    return ScenarioRunner(case, FAIL_OPTIONS, batch=4, chunk=FAIL_CHUNK, compiler=machine_compiler)


@pytest.fixture(scope="module")
def failure_batch(failure_runner):
    return failure_runner.run(FAIL_DEVIATIONS)


def assert_failed_rows(batch, k: int) -> None:
    """Scenario k failed: finite series before its failure, NaN from the failing step on, no
    iterations counted from there, NaN metrics."""
    i = failure_index(batch, k)
    assert 1 <= i < batch.time.size
    for name in SERIES:
        row = batch.series[name][k]
        start = 1 if name == "top_drive_torque" else 0  # no top-drive torque at t = 0
        assert np.isfinite(row[start:i]).all(), name
        assert np.isnan(row[i:]).all(), name
    assert (batch.iterations[k, i:] == 0).all()
    assert (batch.iterations[k, 1:i] > 0).all()
    for name in METRICS:
        assert np.isnan(batch.metrics[name][k]), name


def test_failures_are_reported(failure_batch):
    b = failure_batch
    assert b.status.dtype == np.int8
    assert b.status.tolist() == [STATUS[s] for s in FAIL_STATUS]
    dt = FAIL_OPTIONS.dt
    for k, s in enumerate(FAIL_STATUS):
        if s == "ok":
            assert np.isnan(b.failure_time[k])
            for name in SERIES:
                assert np.isfinite(b.series[name][k, 1:]).all(), name
            for name in METRICS:
                assert np.isfinite(b.metrics[name][k]), name
        else:
            assert_failed_rows(b, k)
    # the divergence is at the first step; the non-convergence in the second chunk of steps, so
    # that a scenario that failed in an earlier chunk (and restarts, ignored) is exercised
    assert b.failure_time[3] == 1 * dt
    assert FAIL_CHUNK < failure_index(b, 1) <= 2 * FAIL_CHUNK
    # both in the first batch, so their batch-local index is their index
    assert sorted(b.messages) == sorted(
        f"scenario {k} (dW = {FAIL_DEVIATIONS[k]:g} N) {what} at t = {b.failure_time[k]:.6g} s "
        f"(step {failure_index(b, k)})"
        for k, what in ((1, "did not converge (newton)"), (3, "diverged"))
    )


def test_failures_do_not_touch_the_other_scenarios(failure_runner, failure_batch):
    """Every scenario, failed or not, gives the bits of its deviation run alone."""
    for k, dev in enumerate(FAIL_DEVIATIONS):
        alone = failure_runner.run([dev])
        assert_same_batch(failure_batch, alone, slice(k, k + 1), slice(0, 1))


def test_failures_are_those_of_simulate(case, failure_batch):
    """simulate() stops at the same step, for the same reason (SimulationError; its Result holds
    the steps before). On CasADi's virtual machine: only the failing step is compared."""
    sim = simulator(case, FAIL_OPTIONS, compiler=None, chunk=FAIL_CHUNK)
    for k, what in ((1, "did not converge"), (3, "diverged")):
        with pytest.raises(SimulationError, match=what) as err:
            sim.run(sim.parameters(hook_load_deviation=FAIL_DEVIATIONS[k]))
        assert err.value.result.steps == failure_index(failure_batch, k) - 1
        assert f"(step {failure_index(failure_batch, k)})" in str(err.value)


def test_failure_messages_name_the_scenario_index(failure_runner):
    """A failure in the second batch is named by its index in the deviations given to run()."""
    out = failure_runner.run([0.0, 5e3, -5e3, 20e3, -20e3, 1e16])
    assert out.status.tolist() == [0, 0, 0, 0, 0, STATUS["diverged"]]
    assert len(out.messages) == 1
    assert out.messages[0].startswith("scenario 5 (dW = 1e+16 N) diverged")


def test_all_scenarios_fail_without_convergence(case):
    """The fixed-point correction does not converge at the first step with dt = 2 ms, whatever
    the deviation: every scenario (two batches of 2, the second padded) is 'not converged' at
    t = dt, with only its initial state in the series."""
    opts = DynamicsOptions(t_end=0.5, method="fixed-point", dt=2e-3)
    runner = ScenarioRunner(case, opts, batch=2, compiler=None)
    out = runner.run([0.0, 1e3, -1e3])
    assert out.status.tolist() == [STATUS["not converged"]] * 3
    assert same(out.failure_time, np.full(3, opts.dt))
    for name in SERIES:
        assert np.isnan(out.series[name][:, 1:]).all(), name
        if name != "top_drive_torque":
            assert np.isfinite(out.series[name][:, 0]).all(), name
    assert (out.iterations == 0).all()
    for name in METRICS:
        assert np.isnan(out.metrics[name]).all(), name
    assert len(out.messages) == 3
    assert all("did not converge (fixed-point) at t = 0.002 s (step 1)" in m for m in out.messages)


def test_unstable_case_diverges(case):
    """A negative mass-proportional Rayleigh damping (-40 1/s: growth rates up to 40 1/s) makes
    every scenario diverge before the end, with finite series up to the failing step."""
    unstable = dataclasses.replace(
        case, damping=dataclasses.replace(case.damping, rayleigh_mass=-40.0)
    )
    opts = DynamicsOptions(t_end=0.6)
    runner = ScenarioRunner(unstable, opts, batch=2, compiler=None)
    out = runner.run([0.0, 5e3, -5e3])
    assert out.status.tolist() == [STATUS["diverged"]] * 3
    assert (out.failure_time < opts.t_end).all()
    for k in range(3):
        assert_failed_rows(out, k)
    assert len(out.messages) == 3
    assert all("diverged" in m for m in out.messages)


# ------------------------------------------------------------------------------------------------
# 3. same seed, same numbers
# ------------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def study(case):
    """10 realisations in batches of 4 (the last one padded), 1 s runs, sigma 5 kN, seed 7."""
    return mc_study(case)


@pytest.fixture(scope="module")
def serial_store(study, tmp_path_factory):
    """The uninterrupted serial run every other store of the study is compared with."""
    path = tmp_path_factory.mktemp("mc") / "serial.zarr"
    res = run_montecarlo(study, path, executor="serial")
    assert res.complete
    assert (res.status == STATUS["ok"]).all()
    return path


def test_serial_store_layout(study, serial_store):
    arrays = store_arrays(serial_store)
    N, T = study.samples, MC_OPTIONS.n_steps + 1
    for name in SERIES:
        assert arrays[name].shape == (N, T) and arrays[name].dtype == np.float64, name
        assert np.isfinite(arrays[name][:, 1:]).all(), name
    for name in METRICS:
        assert arrays[f"metric_{name}"].shape == (N,), name
    assert arrays["iterations"].dtype == np.int16
    assert arrays["status"].dtype == np.int8
    assert same(arrays["time"], np.arange(T) * MC_OPTIONS.dt)
    assert same(arrays["realisation"], np.arange(N))
    assert arrays["batch_wall_time"].shape == (study.n_batches,) == (3,)
    assert (arrays["batch_wall_time"] > 0).all()


def test_in_memory_study(study, serial_store):
    """Without a store the study runs in memory, with the same numbers."""
    res = run_montecarlo(study, executor="serial")
    assert res.path is None and res.complete
    ref = store_arrays(serial_store)
    for name in sorted(res.group.array_keys()):
        if name not in TIMINGS:
            assert same(res.group[name][:], ref[name]), name
    with pytest.raises(ValueError, match="to_xarray"):
        res.to_xarray()


@pytest.mark.parametrize(
    ("kw", "field"),
    [
        ({"samples": 0}, "samples"),
        ({"batch": 0}, "batch"),
        ({"save_every": 0}, "save_every"),
        ({"seed": -1}, "seed"),
        ({"seed": 1.5}, "seed"),
        ({"sigma": -1.0}, "sigma"),
        ({"sigma": 100e3}, "sigma"),
    ],
)
def test_study_bad_input(case, kw, field):
    with pytest.raises(ValueError, match=rf"^{field}: got"):
        mc_study(case, **kw)


def test_run_bad_executor_or_workers(study, tmp_path):
    with pytest.raises(ValueError, match=r"^executor: got 'threads'"):
        run_montecarlo(study, tmp_path / "a.zarr", executor="threads")
    with pytest.raises(ValueError, match=r"^workers: got 0"):
        run_montecarlo(study, tmp_path / "b.zarr", executor="processes", workers=0)
    assert not (tmp_path / "a.zarr").exists() and not (tmp_path / "b.zarr").exists()


def test_window_outside_the_run_is_refused_before_the_store(case, tmp_path):
    path = tmp_path / "window.zarr"
    with pytest.raises(ValueError, match=r"^window: got"):
        run_montecarlo(mc_study(case, window=(0.5, 5.0)), path, executor="serial")
    assert not path.exists()


def test_hook_loads_are_those_of_the_seed(case, study, serial_store):
    """W_0,k is the first draw of realisation k's own generator: the store holds
    HookLoadBeta.sample_realisations(seed, range(N)); another seed gives other hook loads."""
    law = HookLoadBeta.from_case(case, sigma=5e3, bit_force=case.operating_point.bit_force)
    expected = law.sample_realisations(7, range(10))
    arrays = store_arrays(serial_store)
    assert same(arrays["hook_load"], expected)
    assert same(arrays["hook_load_deviation"], expected - law.w0)
    assert same(study.hook_loads(), expected)
    other = mc_study(case, seed=8).hook_loads()
    assert (other != expected).all()
    # realisation k does not depend on N
    assert same(mc_study(case, samples=4).hook_loads(), expected[:4])


@pytest.mark.parametrize("executor", ["processes", "dask"])
def test_executors_give_the_same_store(study, serial_store, tmp_path, executor):
    """Two worker processes (a process pool, a Dask LocalCluster) write the bits of the serial
    run (the batch wall times excepted)."""
    path = tmp_path / f"{executor}.zarr"
    res = run_montecarlo(study, path, executor=executor, workers=2)
    assert res.complete
    assert_same_store(path, serial_store)


def test_scheduler_address_gives_the_same_store(study, serial_store, tmp_path):
    """--scheduler tcp://HOST:PORT: a running Dask scheduler (here a LocalCluster with one
    in-process worker thread, started apart) receives the batches and writes the serial bits."""
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None
    ) as cluster:
        address = cluster.scheduler_address
        assert address.startswith("tcp://") or address.startswith("inproc://")
        path = tmp_path / "scheduler.zarr"
        res = run_montecarlo(study, path, scheduler=address)
    assert res.complete
    assert_same_store(path, serial_store)


def test_batch_size_does_not_change_the_numbers(case, study, serial_store, tmp_path):
    """One batch of 16 (the 10 realisations and 6 padding copies, on two blocks of 8 lanes)
    gives every realisation's numbers of the batches of 4: the seeds are per realisation, the
    batch is padded."""
    other = dataclasses.replace(study, batch=16)
    path = tmp_path / "batch16.zarr"
    run_montecarlo(other, path, executor="serial")
    a, b = store_arrays(path), store_arrays(serial_store)
    assert a["batch_wall_time"].shape == (1,)
    differ = [k for k in a if k not in TIMINGS and not same(a[k], b[k])]
    assert differ == []


# ------------------------------------------------------------------------------------------------
# 4. kill and resume
# ------------------------------------------------------------------------------------------------


def test_resume_after_max_batches(study, serial_store, tmp_path):
    path = tmp_path / "partial.zarr"
    calls = []
    res = run_montecarlo(
        study, path, executor="serial", max_batches=2, progress=lambda *a: calls.append(a[:2])
    )
    assert calls == [(4, 10), (8, 10)]
    assert not res.complete
    assert res.done.tolist() == [True] * 8 + [False] * 2
    partial = store_arrays(path)
    assert np.isnan(partial["rop"][8:]).all()
    assert np.isnan(partial["batch_wall_time"][2])
    calls.clear()
    res = run_montecarlo(
        study, path, executor="serial", resume=True, progress=lambda *a: calls.append(a[:2])
    )
    # only the missing batch was computed: one progress call, the first batches' timings kept
    assert calls == [(10, 10)]
    assert res.complete
    final = store_arrays(path)
    assert same(final["batch_wall_time"][:2], partial["batch_wall_time"][:2])
    assert_same_store(path, serial_store)
    # resuming a complete study computes nothing and changes nothing
    calls.clear()
    run_montecarlo(study, path, executor="serial", resume=True, progress=lambda *a: calls.append(a))
    assert calls == []
    assert same(store_arrays(path)["batch_wall_time"], final["batch_wall_time"])


#: the study of the kill test: 8 batches of 4, 1 s runs (about 0.25 s a batch serially on the
#: virtual machine); it is killed once its first batch is marked done, 7 batches from its end
KILL_ARGS = [
    "montecarlo",
    "--samples",
    "32",
    "--sigma",
    "5 kN",
    "--seed",
    "3",
    "--t-end",
    "1",
    "--batch",
    "4",
    "--quiet",
]


def _status_done(path: Path) -> int:
    """Realisations marked done in a store being written (0 while it does not exist yet)."""
    try:
        group = zarr.open_group(store=str(path), mode="r")
        return int((np.asarray(group["status"][:]) >= 0).sum())
    except (FileNotFoundError, KeyError):  # not created yet (zarr's GroupNotFoundError too)
        return 0


def test_resume_after_sigkill(tmp_path, capsys):
    """SIGKILL a `drillopt montecarlo` run once a batch is marked done; the same command
    with --resume (on a process pool this time) completes the store of an uninterrupted run."""
    killed = tmp_path / "killed.zarr"
    cmd = [sys.executable, "-m", "drillopt.cli", *KILL_ARGS, "--store", str(killed)]
    log = (tmp_path / "killed.log").open("w")
    proc = subprocess.Popen(
        [*cmd, "--executor", "serial"], cwd=REPO, stdout=subprocess.DEVNULL, stderr=log
    )
    try:
        deadline = time.monotonic() + 120
        while _status_done(killed) < 4:
            assert proc.poll() is None, "finished (or failed) before it could be killed"
            assert time.monotonic() < deadline, "no batch done within 120 s"
            time.sleep(0.01)
        proc.send_signal(signal.SIGKILL)
    finally:
        proc.kill()
        proc.wait()
        log.close()
    assert proc.returncode == -signal.SIGKILL
    status = store_arrays(killed)["status"]
    done = status >= 0
    assert 4 <= done.sum() < 32, "the kill came too late to interrupt the study"
    # whole batches only: a batch is marked done after everything else of it is written
    per_batch = done.reshape(8, 4)
    assert (per_batch.all(axis=1) | ~per_batch.any(axis=1)).all()

    # the uninterrupted run, in process
    reference = tmp_path / "reference.zarr"
    assert main([*KILL_ARGS, "--store", str(reference), "--executor", "serial"]) == 0
    capsys.readouterr()
    # what the killed run stored is already the reference's
    ref, part = store_arrays(reference), store_arrays(killed)
    for name in (*SERIES, "iterations", "status", "failure_time"):
        assert same(part[name][done], ref[name][done]), name

    resumed = subprocess.run(
        [*cmd, "--resume", "--executor", "processes", "--workers", "2"],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert resumed.returncode == 0, resumed.stderr
    assert_same_store(killed, reference)
    # the resumed call did not recompute the batches that were done
    assert same(
        store_arrays(killed)["batch_wall_time"][per_batch.all(axis=1)],
        part["batch_wall_time"][per_batch.all(axis=1)],
    )


def test_resume_refuses_another_study(study, serial_store):
    before = store_arrays(serial_store)
    with pytest.raises(ValueError, match=r"differing fields: seed$"):
        run_montecarlo(dataclasses.replace(study, seed=8), serial_store, resume=True)
    with pytest.raises(ValueError, match=r"differing fields: sigma_n$"):
        run_montecarlo(dataclasses.replace(study, sigma=6e3), serial_store, resume=True)
    with pytest.raises(ValueError, match=r"differing fields: seed, sigma_n$"):
        run_montecarlo(dataclasses.replace(study, sigma=6e3, seed=1), serial_store, resume=True)
    with pytest.raises(FileExistsError, match="already holds a study"):
        run_montecarlo(study, serial_store, executor="serial")
    after = store_arrays(serial_store)
    assert all(same(before[k], after[k]) for k in before)


def test_store_refuses_a_foreign_directory(study, tmp_path):
    (tmp_path / "notes.txt").write_text("not a store")
    with pytest.raises(FileExistsError, match="not a drillopt store"):
        run_montecarlo(study, tmp_path, executor="serial")


def test_cli_resume_needs_a_store(capsys):
    code = main(["montecarlo", "--samples", "4", "--sigma", "5 kN", "--resume", "--quiet"])
    err = capsys.readouterr().err
    assert code == 2
    assert "--resume" in err and "--store" in err


# ------------------------------------------------------------------------------------------------
# 5. Ctrl-C
# ------------------------------------------------------------------------------------------------


def test_keyboard_interrupt_then_resume(study, serial_store, tmp_path):
    path = tmp_path / "interrupted.zarr"

    def interrupt(done, total, elapsed):
        raise KeyboardInterrupt

    with pytest.raises(StudyInterrupted) as err:
        run_montecarlo(study, path, executor="serial", progress=interrupt)
    stored = MonteCarloResult.load(path)
    assert err.value.done == int(stored.done.sum()) == 4
    assert err.value.total == 10
    assert err.value.store == str(path)
    assert "resume" in str(err.value)
    res = run_montecarlo(study, path, executor="serial", resume=True)
    assert res.complete
    assert_same_store(path, serial_store)


# ------------------------------------------------------------------------------------------------
# 6. results
# ------------------------------------------------------------------------------------------------

#: sigma 60 kN, seed 3: realisation 5 (W_0 - w_0 = -107 kN, much more weight on bit) does not
#: converge; one batch of 16 (the 8 realisations and 8 padding copies)
FAILING_STUDY = dict(sigma=60e3, samples=8, seed=3, batch=16)


@pytest.fixture(scope="module")
def failing_store(case, tmp_path_factory):
    study = mc_study(case, **FAILING_STUDY)
    path = tmp_path_factory.mktemp("mc") / "failing.zarr"
    res = run_montecarlo(study, path, executor="serial")
    return study, path, res


def test_failing_realisation_in_store(failing_store):
    study, path, res = failing_store
    status = res.status
    assert status.tolist() == [0, 0, 0, 0, 0, STATUS["not converged"], 0, 0]
    arrays = store_arrays(path)
    i = int(round(arrays["failure_time"][5] / MC_OPTIONS.dt))
    assert 0 < i < MC_OPTIONS.n_steps
    assert np.isnan(arrays["rop"][5, i:]).all() and np.isfinite(arrays["rop"][5, :i]).all()
    assert all(np.isnan(arrays[f"metric_{name}"][5]) for name in METRICS)
    assert np.isnan(np.delete(arrays["failure_time"], 5)).all()


def test_result_load_round_trip(failing_store):
    study, path, res = failing_store
    loaded = MonteCarloResult.load(path)
    assert loaded.spec == study.spec()
    assert loaded.study.key() == study.key()
    assert loaded.seed == 3 and loaded.samples == 8
    assert same(loaded.status, res.status)
    assert same(loaded.time, res.time)
    assert same(loaded.hook_load, study.hook_loads())
    for name in (*SERIES, "iterations"):
        assert same(loaded.series(name)[:], res.series(name)[:]), name
    for name, v in loaded.metrics().items():
        assert same(v, res.metrics()[name]), name
    with pytest.raises(FileNotFoundError, match="path"):
        MonteCarloResult.load(path.parent / "missing.zarr")


def test_xarray_opens_the_store(failing_store):
    study, path, res = failing_store
    arrays = store_arrays(path)
    for ds in (xr.open_zarr(path, consolidated=False), res.to_xarray()):
        assert ds.sizes["realisation"] == 8 and ds.sizes["time"] == MC_OPTIONS.n_steps + 1
        for name in (*SERIES, "iterations"):
            assert ds[name].dims == ("realisation", "time"), name
            assert same(ds[name].values, arrays[name]), name
        for name in ("status", "hook_load", "failure_time", "metric_mean_rop_m_per_s"):
            assert ds[name].dims == ("realisation",), name
            assert same(ds[name].values, arrays[name]), name
        assert same(ds["time"].values, arrays["time"])
        assert ds.attrs["study_key"] == study.key()


def test_statistics_are_ensemble_statistics_of_the_ok_rows(failing_store):
    study, path, res = failing_store
    ok = res.ok
    assert ok.sum() == 7
    for name in ("rop", "bit_speed", "torque_on_bit", "force_on_bit"):
        st = res.statistics(name)
        y = np.asarray(res.series(name)[:])[ok]
        ref = ensemble_statistics(y, res.time, name=name)
        assert st.n == ref.n == 7
        for field in ("mean", "std", "dispersion"):
            assert same(getattr(st, field), getattr(ref, field)), (name, field)
        assert st.levels == ref.levels == [0.025, 0.975]
        for level in ref.levels:
            assert same(st.quantiles[level], ref.quantiles[level])
        assert st.mean_dispersion == ref.mean_dispersion
        assert st.max_dispersion == ref.max_dispersion
        assert np.isfinite(st.mean).all()


def test_summary(failing_store):
    study, path, res = failing_store
    s = res.summary()
    assert s["samples"] == 8 and s["seed"] == 3
    assert s["completed"] == 7 and s["failed"] == 1 and s["stored"] == 8
    assert s["wall_time_s"] > 0
    for name in ("rop", "bit_speed", "torque_on_bit", "force_on_bit"):
        st = res.statistics(name)
        assert s[name]["mean_dispersion"] == st.mean_dispersion
        assert s[name]["max_dispersion"] == st.max_dispersion
        assert math.isfinite(s[name]["mean_dispersion"])
    mean_rop = res.metrics()["mean_rop_m_per_s"][res.ok]
    assert s["metrics"]["mean_rop_m_per_s"]["mean"] == float(mean_rop.mean())


# ------------------------------------------------------------------------------------------------
# 7. the command line
# ------------------------------------------------------------------------------------------------

CLI_ARGS = [
    "montecarlo",
    "--samples",
    "6",
    "--sigma",
    "5 kN",
    "--seed",
    "1",
    "--t-end",
    "1",
    "--batch",
    "4",
    "--executor",
    "serial",
    "--json",
    "--quiet",
]
FIGURES = (
    "envelope_rop.png",
    "envelope_bit_speed.png",
    "envelope_torque_on_bit.png",
    "envelope_force_on_bit.png",
    "dispersion.png",
    "convergence.png",
    "hook_load.png",
)


def test_cli_json_and_figures(tmp_path, capsys):
    store, plots = tmp_path / "cli.zarr", tmp_path / "figures"
    code = main([*CLI_ARGS, "--plot-dir", str(plots), "--store", str(store)])
    cap = capsys.readouterr()
    assert code == 0, cap.err
    report = json.loads(cap.out)  # stdout holds the JSON object only
    assert report["samples"] == 6 and report["seed"] == 1
    assert report["wall_time_s"] > 0
    summary = MonteCarloResult.load(store).summary()
    for name in ("rop", "bit_speed", "torque_on_bit", "force_on_bit"):
        for key in ("mean_dispersion", "max_dispersion"):
            assert report[name][key] == summary[name][key], (name, key)
    assert report["sigma_n"] == 5e3
    for fig in FIGURES:
        data = (plots / fig).read_bytes()
        assert data[:8] == PNG, fig
    assert sorted(Path(p).name for p in report["plots"]) == sorted(FIGURES)


def test_cli_progress_of_a_resumed_study(tmp_path, capsys, monkeypatch):
    """The bar goes to stderr (stdout holds the JSON object alone), a resumed study's bar starts
    at the realisations already stored, and it reaches 100 %."""
    mc = importlib.import_module("drillopt.uq.montecarlo")
    full_run = mc.run_montecarlo
    monkeypatch.setattr(common, "PROGRESS_DELAY_S", 0.0)
    args = [*(a for a in CLI_ARGS if a != "--quiet"), "--store", str(tmp_path / "resumed.zarr")]
    # the first call stops after one batch of 4, as a study interrupted there would
    monkeypatch.setattr(mc, "run_montecarlo", functools.partial(full_run, max_batches=1))
    assert main(args) == 0
    first = capsys.readouterr()
    assert json.loads(first.out)["completed"] == 4
    monkeypatch.setattr(mc, "run_montecarlo", full_run)
    assert main([*args, "--resume"]) == 0
    resumed = capsys.readouterr()
    assert json.loads(resumed.out)["completed"] == 6

    def bars(err: str) -> list[str]:
        return [r for r in re.split(r"[\r\n]", err) if r.startswith("Monte Carlo:")]

    assert [re.search(r"\| (\d+/6) realisations", b).group(1) for b in bars(first.err)] == [
        "0/6",
        "4/6",
    ]
    again = bars(resumed.err)
    assert "| 4/6 realisations" in again[0] and "66.7%" in again[0]
    assert again[-1].startswith("Monte Carlo: 100.0%") and "| 6/6 realisations" in again[-1]
    assert first.err.endswith("\n") and resumed.err.endswith("\n")
    quiet = main([*CLI_ARGS, "--store", str(tmp_path / "resumed.zarr"), "--resume"])
    assert quiet == 0 and capsys.readouterr().err == ""


def _cli_error(capsys, argv) -> str:
    code = main(argv)
    cap = capsys.readouterr()
    assert code == 2
    assert cap.out == ""
    return cap.err


def _replace(args, option, value):
    """args with option set to value (appended when it is not there)."""
    out = list(args)
    if option in out:
        out[out.index(option) + 1] = value
    else:
        out += [option, value]
    return out


def test_cli_sigma_too_large_states_the_largest_sigma(case, capsys):
    err = _cli_error(capsys, _replace(CLI_ARGS, "--sigma", "100 kN"))
    smax = HookLoadBeta.from_case(case, sigma=5e3).max_sigma
    numbers = [float(x) for x in re.findall(r"[-+]?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?", err)]
    # in N or in kN, to at least four significant digits
    assert any(abs(x * scale - smax) < 1e-4 * smax for x in numbers for scale in (1.0, 1e3)), err
    assert "sigma" in err


@pytest.mark.parametrize(
    ("option", "value"),
    [
        ("--sigma", "100 kN"),
        ("--batch", "0"),
        ("--save-every", "0"),
        ("--sigma", "5 kg"),
        ("--samples", "0"),
    ],
)
def test_cli_bad_input_names_the_option(capsys, option, value):
    err = _cli_error(capsys, _replace(CLI_ARGS, option, value))
    assert f"{option}: got" in err
