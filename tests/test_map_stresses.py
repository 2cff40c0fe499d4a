"""Stresses and fatigue on an operating map (``drillopt map --stresses``, issue 13 item 5).

1. Every run's four figures (max von Mises stress and where, fatigue damage rate and its hot
   spot) are those of ``simulate --stresses`` at its setpoint: ``run_stresses`` of the run kept
   with its states, to 1e-12 relative (the same code on the same states: in fact bit for bit).
2. A map without stresses has no stress columns (nor a ``stresses`` entry in its spec); the
   engine's metrics of a map with stresses are those of the same map without, bit for bit
   (a slow test: one more kernel to compile).
3. The figures survive the Zarr store, an interrupted and resumed map, and save / load; a map
   is not resumed with the option changed.
4. ``--units field`` converts them as ``simulate``'s report does (Pa -> psi, m -> ft, the damage
   rate per hour as it is); bad input names the option.

The case is ``ritto2009_unbalanced`` (a collar eccentricity: nonzero lateral stresses); runs of
1 s on a 2 x 2 grid.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

import drillopt as do
from drillopt.cli import main
from drillopt.cli.map import map_report, text_report
from drillopt.dynamics.simulation import simulate
from drillopt.dynamics.system import DynamicsOptions
from drillopt.io.jsondata import json_clean
from drillopt.io.units import to_unit
from drillopt.lateral.stress import SUMMARY_KEYS, run_stresses
from drillopt.maps.grid import rpm_values, wob_values
from drillopt.maps.result import MapResult, expected_name
from drillopt.maps.run import run_map
from drillopt.maps.study import MapStudy, engine_metric_names
from drillopt.reduced.model import build_model

OPTIONS = DynamicsOptions(t_end=1.0)
WOB, RPM = "80 kN:100 kN:2", "60:120:2"
SIGMA, SAMPLES, SEED = 5e3, 1, 2
CASE = "ritto2009_unbalanced"

#: CasADi's virtual machine for this module (tests/conftest.py): the figures are NumPy's on the
#: states of the runs, which the compiled kernels give bit for bit; 11.7 s of compiling saved
pytestmark = pytest.mark.usefixtures("virtual_machine")


def same(a, b) -> bool:
    a, b = np.asarray(a), np.asarray(b)
    return a.dtype == b.dtype and a.shape == b.shape and np.array_equal(a, b, equal_nan=True)


def assert_same_map(a: MapResult, b: MapResult) -> None:
    assert a.spec == b.spec
    for k in ("hook_load_deviation", "status", "failure_time"):
        assert same(a.arrays[k], b.arrays[k]), k
    assert sorted(a.metric_arrays) == sorted(b.metric_arrays)
    for k in a.metric_arrays:
        assert same(a.metric_arrays[k], b.metric_arrays[k]), k


@pytest.fixture(scope="module")
def case():
    return do.load_case(CASE)


def study(case, **kw) -> MapStudy:
    base = dict(options=OPTIONS, sigma=SIGMA, samples=SAMPLES, seed=SEED, stresses=True)
    base.update(kw)
    return MapStudy(case, wob_values(WOB), rpm_values(RPM), **base)


@pytest.fixture(scope="module")
def smap(case):
    """The map with stresses: 2 x 2 cells, the nominal run and one sample each (a row per
    batch of 4)."""
    return run_map(study(case), executor="serial")


# ------------------------------------------------------------------------------------------------
# 1. the figures are simulate --stresses'
# ------------------------------------------------------------------------------------------------


@pytest.mark.parametrize(("i", "j", "r"), [(0, 1, 0), (1, 0, 0), (1, 1, 1)])
def test_run_figures_equal_simulate_stresses(case, smap, i, j, r):
    """Cell (i, j), run r: the four figures equal run_stresses of the run that simulate makes
    at the setpoint (its hook-load deviation for a sample), kept with its states."""
    assert (smap.status == 0).all()
    model = build_model(case)
    res = simulate(
        case,
        OPTIONS,
        bit_force=float(smap.bit_forces[i]),
        rotary_speed=float(smap.rotary_speeds[j]),
        hook_load_deviation=float(smap.arrays["hook_load_deviation"][i, r]),
        model=model,
        keep_states=True,
    )
    want = run_stresses(res, model).summary()
    assert want["max_von_mises_pa"] > 1e8 and want["fatigue_damage_per_hour"] > 0
    for k in SUMMARY_KEYS:
        assert smap.metric(k)[i, j, r] == pytest.approx(want[k], rel=1e-12, abs=0), k


def test_figures_over_a_window_equal_run_stresses_over_it(case):
    """A window: the figures are run_stresses' over that window (not the whole run's)."""
    win, omega = (0.5, 1.0), rpm_values("120")[0]
    # batch=4: the engine of the map above (one column and three of padding)
    one = MapStudy(case, (100e3,), (omega,), OPTIONS, window=win, stresses=True, batch=4)
    res_map = run_map(one, executor="serial")
    model = build_model(case)
    res = simulate(
        case, OPTIONS, bit_force=100e3, rotary_speed=omega, model=model, keep_states=True
    )
    want = run_stresses(res, model, window=win).summary()
    whole = run_stresses(res, model).summary()
    assert want["fatigue_damage_per_hour"] != whole["fatigue_damage_per_hour"]
    for k in SUMMARY_KEYS:
        assert res_map.metric(k)[0, 0, 0] == pytest.approx(want[k], rel=1e-12, abs=0), k


def test_cells_have_the_nominal_figures_and_their_expectations(smap):
    assert smap.metric_names == engine_metric_names(OPTIONS.dt) + SUMMARY_KEYS
    cells = smap.cells()
    for c, cell in enumerate(cells):
        i, j = divmod(c, 2)
        for k in SUMMARY_KEYS:
            assert cell[k] == smap.metric(k)[i, j, 0]
            assert cell[expected_name(k)] == smap.metric(k)[i, j, 1]  # one sample: its value
    json.dumps(smap.summary(), allow_nan=False)


# ------------------------------------------------------------------------------------------------
# 2. nothing else changes
# ------------------------------------------------------------------------------------------------


def test_without_stresses_no_stress_columns_and_the_spec_of_before(case, smap):
    """A map without stresses (its store made, nothing run: no engine built) has no stress
    column, no ``stresses`` in its spec; the option is part of the key when on."""
    plain = run_map(study(case, stresses=False), executor="serial", max_batches=0)
    assert "stresses" not in plain.spec and smap.spec["stresses"] is True
    assert plain.metric_names == engine_metric_names(OPTIONS.dt)
    assert plain.spec["metrics"] == list(engine_metric_names(OPTIONS.dt))
    assert not set(SUMMARY_KEYS) & set(plain.metric_arrays)
    for cell in plain.cells():
        assert not {*SUMMARY_KEYS, *map(expected_name, SUMMARY_KEYS)} & set(cell)
    assert study(case, stresses=False).key() != study(case).key()
    spec = study(case, stresses=False).spec()
    assert MapStudy.from_spec(spec).spec() == spec
    assert MapStudy.from_spec(study(case).spec()).stresses is True
    # the states cost memory until the batch ends: at most 8 runs per batch by default
    long = MapStudy(case, (80e3,), tuple(rpm_values("60:120:20")), OPTIONS, stresses=True)
    assert long.batch_size == 7 and study(case, stresses=False, samples=15).batch_size == 32


@pytest.mark.slow  # one more kernel compiled (the map's without the states): about 5 s
def test_the_engine_metrics_are_those_of_the_map_without_stresses(case, smap):
    plain = run_map(study(case, stresses=False), executor="serial")
    for name in plain.metric_names:  # the kernel's metrics with the states kept, bit for bit
        assert same(plain.metric(name), smap.metric(name)), name
    assert same(plain.arrays["status"], smap.arrays["status"])


# ------------------------------------------------------------------------------------------------
# 3. store, resume, save and load
# ------------------------------------------------------------------------------------------------


def test_store_resume_and_save_keep_the_figures(case, smap, tmp_path):
    """The nominal runs only (batches of 4: the engine of ``smap``), interrupted after the
    first row and resumed: the figures of ``smap``'s run 0, bit for bit, also read back from
    the store; ``smap`` saved and loaded exactly; a resume without stresses refused."""
    nominal = study(case, sigma=None, samples=0, batch=4)
    path = tmp_path / "map.zarr"
    part = run_map(nominal, path, executor="serial", max_batches=1)
    assert (part.status >= 0).sum() == 2 and not part.complete
    assert np.isnan(part.metric("max_von_mises_pa")[1]).all()  # the row not run yet
    full = run_map(nominal, path, executor="serial", resume=True)
    assert full.complete
    for res in (full, MapResult.load(path)):
        assert res.spec == full.spec and res.spec["stresses"] is True
        for k in smap.metric_names:
            assert same(res.metric(k), smap.metric(k)[..., :1]), k
    again = MapResult.from_dict(json.loads(json.dumps(smap.to_dict(), allow_nan=False)))
    assert_same_map(again, smap)
    smap.save(tmp_path / "map.json")
    assert_same_map(MapResult.load(tmp_path / "map.json"), smap)
    with pytest.raises(ValueError, match="differing fields: metrics, stresses"):
        plain = study(case, sigma=None, samples=0, stresses=False)
        run_map(plain, path, executor="serial", resume=True)


def test_heat_maps_of_the_stresses(smap, tmp_path):
    names = {p.name for p in smap.plot(tmp_path)}
    assert {"von_mises.png", "damage_rate.png"} <= names


# ------------------------------------------------------------------------------------------------
# 4. the CLI: units and bad input
# ------------------------------------------------------------------------------------------------


def test_cli_field_units_convert_the_figures(smap, capsys):
    """``--units field`` (the WOB row of 100 kN): each figure and its expectation in psi and
    ft, the damage rate per hour as it is, no SI key left; the text tables in psi."""
    args = ["map", CASE, "--wob", "100 kN", "--rpm", RPM, "--t-end", "1", "--executor", "serial"]
    args += ["--sigma", "5 kN", "--samples", "1", "--seed", str(SEED), "--stresses", "--quiet"]
    assert main([*args, "--json", "--units", "field"]) == 0
    field = json.loads(capsys.readouterr().out)
    psi, ft = to_unit(1.0, "Pa", "psi"), to_unit(1.0, "m", "ft")
    assert {"max_von_mises_psi", "fatigue_hot_spot_x_ft"} <= set(field["metrics"])
    for j, cell in enumerate(field["cells"]):
        for prefix, r in (("", 0), ("expected_", 1)):  # one sample: its value is the mean
            vm, x = f"{prefix}max_von_mises", f"{prefix}max_von_mises_x"
            hot, rate = f"{prefix}fatigue_hot_spot_x", f"{prefix}fatigue_damage_per_hour"
            si = {k: smap.metric(k)[1, j, r] for k in SUMMARY_KEYS}
            assert cell[f"{vm}_psi"] == pytest.approx(si["max_von_mises_pa"] * psi, rel=1e-12)
            assert cell[f"{x}_ft"] == pytest.approx(si["max_von_mises_x_m"] * ft, rel=1e-12)
            assert cell[f"{hot}_ft"] == pytest.approx(si["fatigue_hot_spot_x_m"] * ft, rel=1e-12)
            assert cell[rate] == si["fatigue_damage_per_hour"]
            assert not {f"{vm}_pa", f"{x}_m", f"{hot}_m"} & set(cell)
    report = map_report(json_clean(smap.summary()))
    text = text_report(report, "field")
    assert "max von Mises stress, psi" in text and "fatigue damage rate, 1/h" in text
    assert f"{smap.metric('max_von_mises_pa')[0, 0, 0] * psi:7.0f}" in text
    si_text = text_report(report)
    assert f"{smap.metric('max_von_mises_pa')[0, 0, 0] / 1e6:7.1f}" in si_text


def test_bad_input_names_the_option(case, capsys):
    args = ["map", CASE, "--wob", "80 kN", "--rpm", "60", "--t-end", "1", "--stresses"]
    assert main([*args, "--window", "0.999", "1.0", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "--window: got [0.999, 1] s with stresses" in err and "at least two steps" in err
    with pytest.raises(ValueError, match="stresses: got 'yes', expected True or False"):
        do.map(CASE, wob="80 kN", rpm="60", t_end=1, stresses="yes", executor="serial")
