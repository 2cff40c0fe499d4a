"""studies/seed_dispersions.py and .toml (issue 14 item 7; docs/dispersions.md): the config
loads (the baseline first and unchanged, --quick leaves out the costly variants); on a tiny
config (4 realisations of 0.5 s) the script writes its report and summary, its baseline row is a
direct Monte Carlo of the same settings (``drillopt.montecarlo``), the variants that change only
the window or the definition reuse the baseline's run and their figures are those of its
series, and the table carries the seed's values and the ratios to them. The study's own
``--quick`` run is the slow test."""

from __future__ import annotations

import importlib.util
import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "studies" / "seed_dispersions.py"
CONFIG = ROOT / "studies" / "seed_dispersions.toml"

TINY = """\
samples = 50
sigma_n = 5000.0
seed = 3
t_end = 20.0
replicate_seeds = [4]
replicate_variants = ["baseline"]

[quick]
samples = 4
t_end = 0.5

[[variants]]
name = "baseline"
factor = "baseline"

[[variants]]
name = "start steady"
factor = "initial state"
start = "steady"

[[variants]]
name = "window 10-20 s"
factor = "window"
window = [10.0, 20.0]

[[variants]]
name = "over the time mean"
factor = "definition"
definition = "instant-over-time-mean"

[[variants]]
name = "time means"
factor = "definition"
definition = "realisation-mean"

[[variants]]
name = "time maxima"
factor = "definition"
definition = "realisation-max"

[[variants]]
name = "costly"
factor = "extra"
dt = 1e-3
quick = false
"""


def _script():
    spec = importlib.util.spec_from_file_location("seed_dispersions_study", SCRIPT)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod  # its dataclasses look their module up there
    spec.loader.exec_module(mod)
    return mod


def test_the_config_loads_with_the_baseline_first_and_quick_leaves_out_the_costly_runs():
    sd = _script()
    full = sd.load_config(CONFIG)
    quick = sd.load_config(CONFIG, quick=True)
    assert full["samples"] == 200 and full["sigma_n"] == 5000.0 and full["t_end"] == 20.0
    assert full["variants"][0].name == "baseline" and full["variants"][0].run == sd.RunSettings()
    assert quick["samples"] < 20 and quick["t_end"] < 20.0
    names = {v.name for v in quick["variants"]}
    assert "f_ke, f_se on" in {v.name for v in full["variants"]} and "f_ke, f_se on" not in names
    assert set(quick["replicate_variants"]) <= names
    factors = {v.factor for v in full["variants"]}
    for f in ("initial state", "rigid-mode damping", "bit-rock regularisation", "time step"):
        assert f in factors
    assert {v.definition for v in full["variants"]} == set(sd.DEFINITIONS)


def test_the_readings_of_the_case():
    import drillopt as do

    sd = _script()
    case = do.load_case("ritto2009")
    m, j = sd.rigid_inertia(case)
    assert m == pytest.approx(118.6e3, rel=1e-3) and j == pytest.approx(608.5, rel=1e-3)
    modal = sd.case_for(case, sd.RunSettings(rigid_damping="modal"))
    assert modal.damping.rigid_axial == pytest.approx(0.05 * m)
    assert modal.damping.rigid_torsional == pytest.approx(0.05 * j)
    assert sd.case_for(case, sd.RunSettings(rigid_damping="zero")).damping.rigid_axial == 0.0
    e10 = sd.case_for(case, sd.RunSettings(regularisation_factor=10.0))
    assert e10.bit_rock.regularisation == pytest.approx(20.0)
    assert e10.damping == case.damping
    # the bit lags the top under the resisting bit torque: about 4.6 kN m / 1010 N m/rad
    assert sd.static_twist(case) == pytest.approx(-4.55, abs=0.02)


def test_a_tiny_run_matches_a_direct_monte_carlo_and_reuses_its_runs(tmp_path):
    import drillopt as do

    sd = _script()
    cfg = tmp_path / "tiny.toml"
    cfg.write_text(TINY)
    out = tmp_path / "out"
    assert sd.main(["--config", str(cfg), "--quick", "--out-dir", str(out)]) == 0
    data = json.loads((out / "summary.json").read_text())
    text = (out / "report.md").read_text()
    assert data["samples"] == 4 and data["seed"] == 3 and data["t_end_s"] == 0.5
    assert data["seed_values"] == sd.SEED_5KN
    rows = {r["name"]: r for r in data["variants"]}
    assert list(rows) == [
        "baseline", "start steady", "window 10-20 s", "over the time mean", "time means",
        "time maxima",
    ]  # fmt: skip
    # one run for the baseline and its statistics variants, one for the steady start, one for
    # the replicate seed
    assert len(data["runs"]) == 3
    base = rows["baseline"]
    for name in ("window 10-20 s", "over the time mean", "time means", "time maxima"):
        assert rows[name]["run"] == base["run"] and rows[name]["reuses_run_of"] == "baseline"
    assert rows["start steady"]["run"] != base["run"]
    assert rows["start steady"]["reuses_run_of"] is None
    for r in rows.values():
        assert set(r["figures"]) == set(sd.SEED_5KN) and r["wall_time_s"] >= 0
        for k, v in r["figures"].items():
            assert math.isfinite(v) and r["ratio_to_seed"][k] == pytest.approx(v / sd.SEED_5KN[k])
    assert rows["window 10-20 s"]["window_s"] == [0.25, 0.5]
    assert data["replicates"]["baseline"]["seeds"] == [3, 4]
    assert data["replicates"]["baseline"]["figures"]["3"] == base["figures"]

    # the baseline row is the direct Monte Carlo of the same settings
    mc = do.montecarlo("ritto2009", samples=4, sigma="5 kN", seed=3, t_end=0.5, executor="serial")
    s = mc.summary()
    want = {
        "rop_mean": s["rop"]["mean_dispersion"],
        "rop_max": s["rop"]["max_dispersion"],
        "bit_speed_max": s["bit_speed"]["max_dispersion"],
        "torque_on_bit_max": s["torque_on_bit"]["max_dispersion"],
        "force_on_bit_max": s["force_on_bit"]["max_dispersion"],
    }
    assert base["figures"] == pytest.approx(want, rel=1e-12)
    # the window and the definitions, from the same series
    win = mc.statistics("rop", window=(0.25, 0.5))
    assert rows["window 10-20 s"]["figures"]["rop_max"] == pytest.approx(win.max_dispersion)
    t = mc.time
    fob = np.asarray(mc.series("force_on_bit")[:])
    means = np.trapezoid(fob, t, axis=1) / (t[-1] - t[0])
    assert rows["time means"]["figures"]["force_on_bit_max"] == pytest.approx(
        means.std(ddof=1) / abs(means.mean())
    )
    peaks = np.abs(fob).max(axis=1)
    assert rows["time maxima"]["figures"]["force_on_bit_max"] == pytest.approx(
        peaks.std(ddof=1) / abs(peaks.mean())
    )
    st = mc.statistics("torque_on_bit")
    scale = abs(np.trapezoid(st.mean, t) / (t[-1] - t[0]))
    assert rows["over the time mean"]["figures"]["torque_on_bit_max"] == pytest.approx(
        st.std.max() / scale
    )
    # the table: the seed's row, every variant with its ratio, the contact check
    assert "| **the seed (paper)** | | 4.3 % | 16.0 % | 26.0 % | 12.0 % | 6.0 % | |" in text
    f = base["figures"]["rop_max"]
    assert f"| baseline | baseline | {100 * base['figures']['rop_mean']:.1f} %" in text
    assert f"{100 * f:.1f} % ({f / 0.16:.2f}x)" in text
    assert data["contact"]["max_contact_force_n"] == 0.0


@pytest.mark.slow
def test_the_quick_study(tmp_path):
    sd = _script()
    out = tmp_path / "quick"
    assert sd.main(["--quick", "--out-dir", str(out)]) == 0
    data = json.loads((out / "summary.json").read_text())
    assert data["quick"] is True
    assert data["variants"][0]["name"] == "baseline"
    assert (out / "report.md").read_text().count("\n| ") > len(data["variants"])
