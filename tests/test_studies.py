"""The study scripts run end to end on a small problem (the full studies are run by hand)."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _load(name: str):
    spec = importlib.util.spec_from_file_location(name, ROOT / "studies" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(autouse=True)
def _private_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("DRILLOPT_CACHE_DIR", str(tmp_path / "codegen"))


def test_weight_on_hook_study_small(tmp_path, capsys):
    study = _load("ritto2009_weight_on_hook")
    out = tmp_path / "woh"
    args = ["--samples", "6", "--t-end", "1", "--batch", "4", "--gauss-max", "2"]
    assert study.main([*args, "--workers", "1", "--out-dir", str(out)]) == 0
    text = capsys.readouterr().out
    # the table beside the seed's, the discussion and the quadrature comparison are printed
    assert "| rate of penetration | 4.3 % | 16.0 % |" in text
    assert "Where ours differ from the seed" in text
    assert "Gauss-Jacobi quadrature against Monte Carlo" in text
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary) == {"1000", "5000"}
    for s in summary.values():
        assert s["samples"] == 6 and s["completed"] == 6
        for q in ("rop", "bit_speed", "torque_on_bit", "force_on_bit"):
            assert s[q]["max_dispersion"] >= s[q]["mean_dispersion"] > 0
        assert len(s["gauss"]["gauss"]["mean_rop_m_per_s"]) == 2
    for tag in ("sigma_1kN", "sigma_5kN"):
        for png in ("envelope_rop", "dispersion", "convergence", "hook_load"):
            assert (out / tag / f"{png}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # a second call resumes the stores: nothing is recomputed and the numbers are the same
    assert study.main([*args, "--workers", "1", "--out-dir", str(out), "--resume"]) == 0
    again = json.loads((out / "summary.json").read_text())
    for key in summary:
        for q in ("rop", "bit_speed"):
            assert again[key][q] == summary[key][q]


def test_full_nonlinear_study_small(tmp_path, capsys):
    """The with/without comparison runs end to end on a short run and states its verdicts."""
    study = _load("full_nonlinear")
    out = tmp_path / "fnl"
    assert study.main(["--t-end", "0.6", "--out-dir", str(out)]) == 0
    text = capsys.readouterr().out
    assert "## Where the seed's claim holds" in text
    assert "seed case (no lateral excitation): the claim holds for" in text
    assert "this pair cannot test the coupling through the lateral motion" in text
    assert "with the seed's literal eq. 6 kinematics at dt = 0.002 s" in text
    summary = json.loads((out / "summary.json").read_text())
    seed, excited = summary["seed"], summary["excited"]
    # without lateral excitation the string stays straight, with or without the forces
    assert seed["linear"]["max_lateral_displacement_mm"] == 0.0
    assert seed["nonlinear"]["max_lateral_displacement_mm"] == 0.0
    # the forces are on: the bit series move, a little
    assert 0 < seed["rop"]["max_difference_of_range"] < 0.05
    # the eccentricity moves the string
    assert excited["linear"]["max_lateral_displacement_mm"] > 0.1
    assert [a["dt_s"] for a in excited["seed_kinematics"]] == [0.002, 0.0005]
    for png in ("seed_bit", "seed_lateral", "excited_bit", "excited_lateral"):
        assert (out / f"{png}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (out / "report.md").read_text().startswith("# The seed case with and without")
