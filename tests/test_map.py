"""Operating maps (``drillopt map``, :mod:`drillopt.maps`).

1. A cell is the run of ``drillopt.simulate`` at its setpoint: every window metric bit for bit
   with the batch-of-one engine that ``simulate`` runs, and the Result's own metrics.
2. With samples, a cell is a Monte Carlo study of the same seed at that setpoint, bit for bit.
3. The numbers do not depend on the batch size, the executor or the number of workers.
4. An interrupted map (``max_batches``, Ctrl-C) resumed gives the store of an uninterrupted one;
   another map is not resumed.
5. Bad grids, a grid above f_c,cr and bad options are refused with the option, the value and
   what was expected, before any run.
6. The JSON of ``drillopt map --json``, the heat maps (with a rating contour), save and reload.

Comparisons are exact (``np.array_equal``, NaN-aware, same dtype) where the code path is the
same; the Result's metrics are computed from its series by NumPy (another summation order for
the time means), so only its extrema are compared exactly.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
import zarr

import drillopt as do
from drillopt.cli import main
from drillopt.dynamics.simulation import simulator
from drillopt.dynamics.system import DynamicsOptions
from drillopt.io.inputs import rotary_speed
from drillopt.io.reportunits import one_key_per_quantity
from drillopt.io.units import UnitError
from drillopt.maps.grid import rpm_values, wob_values
from drillopt.maps.plots import heat_map
from drillopt.maps.result import MapResult, expected_name
from drillopt.maps.run import run_map
from drillopt.maps.study import (
    STICK_SLIP_LEVEL,
    MapStudy,
    critical_bit_force,
    engine_metric_names,
)
from drillopt.uq.montecarlo import MonteCarloStudy, StudyInterrupted, run_montecarlo
from drillopt.uq.scenarios import METRICS

#: 1 s runs (500 steps of the default 2 ms)
OPTIONS = DynamicsOptions(t_end=1.0)
WOB, RPM = "80 kN:100 kN:2", "60:120:3"
SIGMA, SAMPLES, SEED = 5e3, 2, 3
PNG = b"\x89PNG\r\n\x1a\n"

#: CasADi's virtual machine for this module (tests/conftest.py): it checks how maps are made
#: from runs, not the compiled kernels (whose bits equal the virtual machine's); 25 s of
#: compiling (six kernels) saved
pytestmark = pytest.mark.usefixtures("virtual_machine")


def same(a, b) -> bool:
    """Bit for bit: same dtype, same shape, same values (NaN equal to NaN)."""
    a, b = np.asarray(a), np.asarray(b)
    return a.dtype == b.dtype and a.shape == b.shape and np.array_equal(a, b, equal_nan=True)


def assert_same_map(a: MapResult, b: MapResult) -> None:
    """Every number of two maps (not their timings)."""
    assert a.spec == b.spec
    assert a.critical_bit_force_n == b.critical_bit_force_n
    for k in ("bit_force", "rotary_speed", "hook_load_deviation", "hook_load", "status"):
        assert same(a.arrays[k], b.arrays[k]), k
    assert same(a.arrays["failure_time"], b.arrays["failure_time"])
    assert sorted(a.metric_arrays) == sorted(b.metric_arrays)
    for k in a.metric_arrays:
        assert same(a.metric_arrays[k], b.metric_arrays[k]), k


@pytest.fixture(scope="module")
def case():
    return do.load_case("ritto2009")


def study(case, **kw) -> MapStudy:
    base = dict(options=OPTIONS, batch=3)
    base.update(kw)
    return MapStudy(case, wob_values(WOB), rpm_values(RPM), **base)


def sampled(case, **kw) -> MapStudy:
    return study(case, **{"sigma": SIGMA, "samples": SAMPLES, "seed": SEED, **kw})


@pytest.fixture(scope="module")
def det(case):
    """The nominal map, a WOB row per batch (3 columns)."""
    return run_map(study(case), executor="serial")


@pytest.fixture(scope="module")
def rand(case):
    """The map with 2 random hook loads per cell, serial, batches of 3 of a row's 9 runs."""
    return run_map(sampled(case), executor="serial")


# ------------------------------------------------------------------------------------------------
# 1-2. a cell is simulate, a sampled cell is a Monte Carlo study
# ------------------------------------------------------------------------------------------------


def test_every_run_completed_and_the_grid_is_read_as_simulate_reads_it(det):
    assert det.complete and (det.status == 0).all()
    assert det.bit_forces.tolist() == [80e3, 100e3]
    # the grid's 120 rpm is the rotary speed of --rpm 120, bit for bit
    assert det.rotary_speeds[2] == rotary_speed("120")
    assert det.rpm.tolist() == [60.0, 90.0, 120.0]


def test_cell_equals_simulate_bit_for_bit(case, det):
    """Cell (100 kN, 120 rpm): every metric equals the batch-of-one engine's, which is the run
    of simulate; the Result of drillopt.simulate gives the same extrema exactly and the same
    time means to rounding (NumPy sums its series in another order)."""
    i, j = 1, 2
    res = do.simulate(case, wob="100 kN", rpm="120", t_end="1 s")
    sim = simulator(case, OPTIONS)
    p = sim.parameters(100e3, det.rotary_speeds[j], None, 0.0)
    run = sim.engine().run(p[None, :])
    assert sorted(run.metrics) == sorted(det.metric_names)
    for name, val in run.metrics.items():
        assert same(det.metric(name)[i, j, 0], val[0]), name
    met = res.metrics()
    exact = [n for n in det.metric_names if n.startswith(("max_", "min_"))]
    exact += ["stick_slip_severity"]
    for name in exact:
        if name in met:
            assert det.nominal(name)[i, j] == met[name], name
    for name in ("mean_rop_m_per_s", "mean_wob_n", "stick_time_fraction"):
        assert det.nominal(name)[i, j] == pytest.approx(met[name], rel=1e-12), name
    assert det.nominal("max_wob_over_critical")[i, j] == met["max_wob_n"] / critical_bit_force(
        case, case.fluid.inlet_velocity
    )


def test_sampled_cell_equals_montecarlo_of_the_same_seed(case, det, rand):
    """Realisation k of cell (i, j) is realisation k of montecarlo(seed) at that setpoint: the
    hook load and every metric the study stores, bit for bit; run 0 is the nominal map's."""
    i, j = 0, 1
    mc = run_montecarlo(
        MonteCarloStudy(
            case,
            sigma=SIGMA,
            samples=SAMPLES,
            seed=SEED,
            options=OPTIONS,
            bit_force=rand.bit_forces[i],
            rotary_speed=rand.rotary_speeds[j],
            batch=SAMPLES,
        ),
        executor="serial",
    )
    assert same(rand.arrays["hook_load"][i, 1:], mc.hook_load)
    for name, vals in mc.metrics().items():
        assert same(rand.sampled(name)[i, j], vals), name
    for name in det.metric_names:
        assert same(rand.metric(name)[..., 0], det.metric(name)[..., 0]), name
    assert set(METRICS) <= set(rand.metric_names)


def test_expectations_and_probabilities_of_the_samples(rand):
    cells = rand.cells()
    for c, (i, j) in zip(cells, np.ndindex(*rand.shape), strict=True):
        sev = rand.sampled("stick_slip_severity")[i, j]
        rop = rand.sampled("mean_rop_m_per_s")[i, j]
        assert c["p_stick_slip"] == np.mean(sev > STICK_SLIP_LEVEL)
        assert c["expected_rop_m_per_s"] == pytest.approx(rop.mean(), rel=1e-15)
        assert c["samples_completed"] == SAMPLES and c["samples_failed"] == 0
    # the hook loads differ between the samples, so the ROP does
    assert (np.ptp(rand.sampled("mean_rop_m_per_s"), axis=-1) > 0).all()


# ------------------------------------------------------------------------------------------------
# 3-4. batches, workers, resume
# ------------------------------------------------------------------------------------------------


def test_batch_size_does_not_change_the_numbers(case, det):
    """Rows cut into a batch of 2 and a padded batch of 1 instead of one batch of 3."""
    assert_same_map(det, run_map(study(case, batch=2), executor="serial"))


def test_two_worker_processes_and_another_batch_give_the_same_numbers(case, rand):
    other = run_map(sampled(case, batch=2), executor="processes", workers=2)
    assert_same_map(rand, other)


def test_interrupted_map_resumes_to_the_same_store(case, rand, tmp_path):
    path = tmp_path / "map.zarr"
    part = run_map(sampled(case), path, executor="serial", max_batches=2)
    assert (part.status >= 0).sum() == 6 and not part.complete
    calls = []

    def stop(done, total, elapsed):
        calls.append(done)
        raise KeyboardInterrupt

    with pytest.raises(StudyInterrupted, match="9 of 18 runs"):
        run_map(sampled(case), path, executor="serial", resume=True, progress=stop)
    assert calls == [9]  # the batch written before the interrupt is kept, with its status
    # resumed with another batch size: the batch size is not part of the map
    full = run_map(sampled(case, batch=2), path, executor="serial", resume=True)
    assert_same_map(full, rand)
    assert_same_map(MapResult.load(path), rand)
    with pytest.raises(FileExistsError, match="resume=True"):
        run_map(sampled(case), path, executor="serial")
    with pytest.raises(ValueError, match="differing fields: seed"):
        run_map(sampled(case, seed=SEED + 1), path, executor="serial", resume=True)


# ------------------------------------------------------------------------------------------------
# 5. bad input
# ------------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("60:100", "expected A:B:N"),
        ("60:100:5:2", "expected A:B:N"),
        ("60 kN:100 kN:0", "integer >= 1"),
        ("60 kN:100 kN:2.5", "integer >= 1"),
        ("100 kN:60 kN:3", "A <= B"),
        ("100:60:3 kN", "A <= B"),
        ("60 kN:100 kN:1", "A = B for N = 1"),
        ("60 kN:100 kN:3 kN", "not both"),
        ("60 m:100 m:3", "force"),
        ("-10 kN:100 kN:3", ">= 0"),
    ],
)
def test_bad_wob_ranges_are_refused(text, match):
    with pytest.raises(UnitError, match=match) as err:
        wob_values(text, "--wob")
    assert str(err.value).startswith("--wob: got ")


def test_ranges_read_their_units():
    assert wob_values("60:100:3 kN") == (60e3, 80e3, 100e3)
    assert wob_values("60 kN:100 kN:3") == (60e3, 80e3, 100e3)
    assert wob_values("100 kN") == (100e3,)
    assert rpm_values("60:120:3") == tuple(rotary_speed(v) for v in ("60", "90", "120"))
    with pytest.raises(UnitError, match="rotary speed > 0"):
        rpm_values("0:120:3", "--rpm")


def test_a_grid_above_the_critical_bit_force_is_refused_before_any_run(case, tmp_path):
    f_cr = critical_bit_force(case, case.fluid.inlet_velocity)
    bad = MapStudy(case, (80e3, 120e3), rpm_values(RPM), OPTIONS)
    path = tmp_path / "none.zarr"
    with pytest.raises(ValueError, match=r"wob: got 120 kN, expected bit forces below") as err:
        run_map(bad, path, executor="serial")
    assert f"{f_cr / 1e3:.4g} kN" in str(err.value) and "no cell was run" in str(err.value)
    assert not (path / "zarr.json").exists()


@pytest.mark.parametrize(
    ("args", "match"),
    [
        (["--wob", "60:100", "--rpm", RPM], "--wob: got '60:100', expected A:B:N"),
        (["--wob", WOB, "--rpm", "60:120:0"], "--rpm: got '60:120:0', expected the number"),
        (["--wob", "90 kN:120 kN:2", "--rpm", RPM], "--wob: got 120 kN, expected bit forces"),
        (["--wob", WOB, "--rpm", RPM, "--sigma", "0.5 %", "--samples", "2"], "--sigma: got"),
        (["--wob", WOB, "--rpm", RPM, "--samples", "2"], "--samples: got it without --sigma"),
        (["--wob", WOB, "--rpm", RPM, "--resume"], "--resume: got no --store"),
        (["--wob", WOB, "--rpm", RPM, "--window", "0.5", "3"], "--window: got the end 3 s"),
    ],
)
def test_cli_refuses_bad_input_naming_the_option(args, match, capsys):
    assert main(["map", *args, "--t-end", "1", "--executor", "serial", "--quiet"]) == 2
    assert match in capsys.readouterr().err


# ------------------------------------------------------------------------------------------------
# 6. JSON, plots, save and reload
# ------------------------------------------------------------------------------------------------


def test_cli_json_has_every_metric_per_cell(det, capsys, tmp_path):
    figs = tmp_path / "figs"
    args = ["--wob", WOB, "--rpm", RPM, "--t-end", "1", "--executor", "serial", "--batch", "3"]
    code = main(["map", *args, "--json", "--quiet", "--plot-dir", str(figs)])
    assert code == 0
    out = json.loads(capsys.readouterr().out)
    assert {"cells", "grid", "wall_time_s", "case", "seed", "metrics", "plots"} <= set(out)
    assert out["grid"]["shape"] == [2, 3] and out["case"] == "ritto2009"
    assert out["top_drive"] == "ideal"  # the case's
    required = {"bit_force_n", "rotary_speed_rad_per_s", "stick_slip_severity"}
    required |= {"max_wob_over_critical", "max_contact_force_n", "max_top_drive_torque_n_m"}
    # every metric of the engine, one key per quantity (its ROP in m/s, not m/h as well)
    required |= set(engine_metric_names(OPTIONS.dt)) - {"mean_rop_m_per_h"}
    assert len(out["cells"]) == 6
    for cell in out["cells"]:
        assert required <= set(cell)
        assert not {"p_stick_slip", "mean_rop_m_per_h", "wob_n", "wob_kn", "rpm"} & set(cell)
    assert "mean_rop_m_per_h" not in out["metrics"] and "mean_rop_m_per_s" in out["metrics"]
    # the CLI's numbers are the API's, each quantity under its one key
    api = one_key_per_quantity(json.loads(json.dumps(det.summary()["cells"])))
    assert out["cells"] == api
    names = ["severity.png", "rop.png", "wob_over_critical.png", "top_drive_torque.png"]
    if "max_top_drive_power_w" in out["metrics"]:  # drawn when the engine reports it
        names.append("top_drive_power.png")
    assert sorted(p.name for p in figs.iterdir()) == sorted(names)


def test_sampled_summary_keys(rand):
    s = rand.summary()
    assert s["seed"] == SEED and s["samples"] == SAMPLES and s["sigma_n"] == SIGMA
    for cell in s["cells"]:
        assert {"expected_rop_m_per_s", "expected_rop_m_per_h", "p_stick_slip"} <= set(cell)
        assert {expected_name(m) for m in rand.metric_names} <= set(cell)
    json.dumps(s, allow_nan=False)


def test_heat_maps_are_written_with_their_contours(rand, tmp_path):
    torque = rand.nominal("max_top_drive_torque_n_m")
    rating = float(np.median(torque))
    paths = rand.plot(tmp_path, rated_torque_n_m=rating)
    power = "max_top_drive_power_w" in rand.metric_names  # its figure when the engine has it
    assert len(paths) == 6 + power and all(p.read_bytes()[:8] == PNG for p in paths)
    kn = rand.bit_forces / 1e3
    fig = heat_map(rand.rpm, kn, torque, label="torque", ratings=(("rated", torque, rating),))
    ax = fig.axes[0]
    assert [t.get_text() for t in ax.get_legend().get_texts()] == ["rated"]
    assert [list(c.levels) for c in ax.collections if hasattr(c, "levels")] == [[rating]]
    fig = heat_map(rand.rpm, kn, torque, label="torque", ratings=(("rated", torque, 1e9),))
    texts = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert texts == ["rated: not reached (all cells below)"]


def test_save_and_reload_exactly(rand, tmp_path):
    again = MapResult.from_dict(json.loads(json.dumps(rand.to_dict(), allow_nan=False)))
    assert_same_map(again, rand)
    rand.save(tmp_path / "map.json")
    assert_same_map(MapResult.load(tmp_path / "map.json"), rand)
    assert MapResult.load(tmp_path / "map.json").summary()["cells"] == rand.summary()["cells"]


def test_the_store_opens_with_zarr(case, tmp_path):
    res = run_map(study(case), tmp_path / "m.zarr", executor="serial")
    g = zarr.open_group(str(tmp_path / "m.zarr"), mode="r")
    assert g["metric_stick_slip_severity"].shape == (2, 3, 1)
    assert g.attrs["drillopt_map"] == res.spec
    assert tuple(res.spec["metrics"]) == engine_metric_names(OPTIONS.dt)


def test_the_api_verb(det):
    res = do.map("ritto2009", wob=WOB, rpm=RPM, t_end=1, batch=3, executor="serial")
    assert_same_map(res, det)
    import drillopt.maps as maps

    missing = [n for n in maps.__all__ if getattr(maps, n, None) is None]
    assert not missing


@pytest.mark.slow  # three maps compiled: about 15 s cold
def test_top_drive_option_reaches_the_cells_and_is_stored(det, tmp_path, capsys):
    """``--top-drive soft``: the cells are run with the controlled top drive (their metrics
    differ from the ideal one's, which is the nominal map's: the case's top drive is ideal), the
    store records it, and a store of another top drive is not resumed."""
    args = ["--wob", "100 kN", "--rpm", "120", "--t-end", "1", "--executor", "serial"]
    runs = {}
    for choice in ("ideal", "soft"):
        path = tmp_path / f"{choice}.zarr"
        code = main(["map", *args, "--top-drive", choice, "--store", str(path), "--quiet"])
        assert code == 0
        capsys.readouterr()
        runs[choice] = MapResult.load(path)
        assert runs[choice].spec["options"]["top_drive"] == choice
        assert runs[choice].summary()["top_drive"] == choice
        g = zarr.open_group(str(path), mode="r")
        assert g.attrs["drillopt_map"]["options"]["top_drive"] == choice
    i, j = 1, 2  # (100 kN, 120 rpm) of the nominal map
    for name in det.metric_names:
        assert same(runs["ideal"].metric(name)[0, 0, 0], det.metric(name)[i, j, 0]), name
    ideal, soft = runs["ideal"], runs["soft"]
    assert (soft.status == 0).all()
    differ = [n for n in det.metric_names if not same(soft.metric(n), ideal.metric(n))]
    assert "max_top_drive_torque_n_m" in differ and "stick_slip_severity" in differ
    # resumed with another top drive: refused, naming the option
    path = tmp_path / "soft.zarr"
    code = main(["map", *args, "--top-drive", "stiff", "--store", str(path), "--resume", "--quiet"])
    assert code == 2
    assert "differing fields: options.top_drive" in capsys.readouterr().err
