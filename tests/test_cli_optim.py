"""``drillopt optimize`` and ``drillopt compare`` on a reduced seed study (virtual machine)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

from drillopt.cli import main
from drillopt.optim.studyfile import load_study, save_study

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[1]
PNG = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def study_file(tmp_path_factory):
    """The shipped study shortened: 1 s runs, window [0.5, 1] s, 2 Gauss nodes, 4 out-of-sample
    draws, a 2 x 2 x 2 grid and a 2 x 2 slice: the command line's plumbing on short runs (the
    3 s study's solves are tests/test_optim_seed.py's). Measured: the nominal optimum at
    100 kN, 200 rpm, the robust one at 97.4 kN, 200 rpm, both Solve_Succeeded."""
    data = tomllib.loads((ROOT / "studies" / "robust_vs_nominal.toml").read_text())
    data["simulation"].update({"t_end": "1 s", "window_start": "0.5 s"})
    data["scenarios"]["n"] = 2
    data["verification"].update({"grid": [2, 2, 2], "slice": [2, 2], "out_of_sample": 4})
    path = tmp_path_factory.mktemp("study") / "small.toml"
    save_study(load_study(data), path)
    return path


@pytest.fixture(autouse=True)
def _cache(tmp_path, monkeypatch):
    monkeypatch.setenv("DRILLOPT_CACHE_DIR", str(tmp_path / "codegen"))


def test_optimize_nominal_json(study_file, capsys, tmp_path):
    out = tmp_path / "nominal.json"
    code = main(
        [
            "optimize",
            str(study_file),
            "--nominal",
            "--json",
            "--quiet",
            "--no-compile",
            "--out",
            str(out),
        ]
    )
    printed = json.loads(capsys.readouterr().out)
    assert code == 0 and printed["success"] and printed["status"] == "Solve_Succeeded"
    assert json.loads(out.read_text()) == printed
    rep = printed["report"]
    assert rep["problem"] == "nominal"
    # the nominal optimum sits on the bit-force and speed bounds (100 kN, 200 rpm)
    assert rep["setpoint"]["bit_force_n"] == pytest.approx(100e3, rel=1e-6)
    assert rep["setpoint"]["rotary_speed_rad_per_s"] == pytest.approx(200 * np.pi / 30, rel=1e-6)
    # one key per quantity: the setpoint in SI only, E[ROP] in m/s only
    assert not {"wob_n", "wob_kn", "wob_klbf", "rpm", "flow_gpm", "flow_l_per_min"} & set(
        rep["setpoint"]
    )
    assert "expected_rop_m_per_h" not in rep
    assert all(v["satisfied"] for v in rep["limits"].values())
    # --no-compile: nothing was compiled into the (test's own) code cache
    assert not list((tmp_path / "codegen").glob("*/*.so"))


def test_compare_json_and_plots(study_file, capsys, tmp_path):
    plots = tmp_path / "plots"
    code = main(
        [
            "compare",
            str(study_file),
            "--json",
            "--quiet",
            "--no-compile",
            "--workers",
            "1",
            "--plot-dir",
            str(plots),
        ]
    )
    data = json.loads(capsys.readouterr().out)
    assert code == 0
    for name in ("nominal", "robust"):
        d = data[name]
        for key in (
            "bit_force_n",
            "rotary_speed_rad_per_s",
            "flow_rate_m3_per_s",
            "expected_rop_m_per_s",
            "p_stick_slip",
            "p_buckling",
            "solver_status",
        ):
            assert key in d, key
        assert d["solver_status"] == "Solve_Succeeded"
        assert 0.0 <= d["p_buckling"] <= 1.0 and 0.0 <= d["p_stick_slip"] <= 1.0
        assert d["out_of_sample"]["samples"] == 4 and d["out_of_sample"]["seed"] == 2
    assert data["robust"]["bit_force_n"] < data["nominal"]["bit_force_n"]
    assert data["verification"]["any_grid_point_beats_optimum"] is False
    for png in ("histograms.png", "convergence.png", "map.png"):
        assert (plots / png).read_bytes()[:8] == PNG
    # --no-compile reaches the solves and the Monte Carlo sets: nothing compiled
    assert not list((tmp_path / "codegen").glob("*/*.so"))


def test_optimize_bad_study(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "x"\ncase = "ritto2009"\n')
    code = main(["optimize", str(bad), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2
    assert "decision" in err and "uncertainty" in err
