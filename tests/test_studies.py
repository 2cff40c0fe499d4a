"""The study scripts run end to end on a small problem (the full studies are run by hand)."""

from __future__ import annotations

import importlib.util
import json
import math
from pathlib import Path

import numpy as np
import pytest
import zarr

ROOT = Path(__file__).resolve().parents[1]


def _load(name: str):
    spec = importlib.util.spec_from_file_location(name, ROOT / "studies" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(autouse=True)
def _private_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("DRILLOPT_CACHE_DIR", str(tmp_path / "codegen"))


QUANTITIES = ("rop", "bit_speed", "torque_on_bit", "force_on_bit")


def _dispersion(y: np.ndarray, t: np.ndarray, a: float, b: float) -> tuple[float, float]:
    """Trapezoid time mean and maximum of std / |mean| (ddof 1) over the samples in [a, b]."""
    sel = (t >= a) & (t <= b)
    d = y[:, sel].std(axis=0, ddof=1) / np.abs(y[:, sel].mean(axis=0))
    ts = t[sel]
    return float(np.trapezoid(d, ts) / (ts[-1] - ts[0])), float(d.max())


def _beta_two_point_rule(case, sigma: float) -> tuple[np.ndarray, np.ndarray]:
    """Deviations W_0 - w_0 and weights of the two-point Gauss rule of the Beta law with mean
    w_0 = w_2 - f_c and standard deviation sigma on ]w_1, w_2[, from its skewness: the
    standardised nodes are the roots of z^2 - skewness z - 1."""
    w1, w2 = case.hook_load.minimum, case.hook_load.maximum
    x = (w2 - case.operating_point.bit_force - w1) / (w2 - w1)
    k = x * (1 - x) / (sigma / (w2 - w1)) ** 2 - 1
    a, b = x * k, (1 - x) * k
    skew = 2 * (b - a) * math.sqrt(a + b + 1) / ((a + b + 2) * math.sqrt(a * b))
    z = np.array([skew - math.hypot(skew, 2), skew + math.hypot(skew, 2)]) / 2
    return sigma * z, np.array([z[1], -z[0]]) / (z[1] - z[0])


@pytest.mark.slow  # about 40 s cold; the Monte Carlo physics is in test_montecarlo
def test_weight_on_hook_study_small(tmp_path, capsys, monkeypatch):
    """The study on 6 realisations of 1 s: its summary, diagnostics, quadrature and tables hold
    the numbers computed here from the stores (and, for the quadrature, from runs at the nodes
    of a two-point rule derived from the law's moments)."""
    study = _load("ritto2009_weight_on_hook")
    # windows inside the 1 s runs, so that the windowed diagnostics have something to compute
    monkeypatch.setattr(study, "WINDOWS", ((0.0, 0.5), (0.25, 1.0)))
    monkeypatch.setattr(study, "MINIMA", ((0.2, 0.9),))
    out = tmp_path / "woh"
    args = ["--samples", "6", "--t-end", "1", "--batch", "4", "--gauss-max", "2"]
    assert study.main([*args, "--workers", "1", "--out-dir", str(out)]) == 0
    text = capsys.readouterr().out
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary) == {"1000", "5000"}

    from drillopt.dynamics.simulation import simulator
    from drillopt.dynamics.system import DynamicsOptions
    from drillopt.io.casefile import load_case

    case = load_case("ritto2009")
    w0 = case.hook_load.maximum - case.operating_point.bit_force
    sim = simulator(case, DynamicsOptions(t_end=1.0), compiler=None)
    ours = {q: [] for q in QUANTITIES}
    for sigma in (1e3, 5e3):
        s = summary[f"{sigma:g}"]
        group = zarr.open_group(str(out / f"sigma_{sigma / 1e3:g}kN.zarr"), mode="r")
        ok = np.asarray(group["status"][:]) == 0
        assert s["samples"] == 6 and s["completed"] == int(ok.sum()) == 6
        t = np.asarray(group["time"][:])
        w = np.asarray(group["hook_load"][:])[ok]
        y = {q: np.asarray(group[q][:])[ok] for q in QUANTITIES}
        for q in QUANTITIES:
            mean, top = _dispersion(y[q], t, 0.0, 1.0)
            assert s[q]["mean_dispersion"] == pytest.approx(mean, rel=1e-12), q
            assert s[q]["max_dispersion"] == pytest.approx(top, rel=1e-12), q
            ours[q].append(f"{100 * mean:.1f} % | {100 * top:.1f} %")
        diag = s["diagnostics"]
        for a, b in ((0.0, 0.5), (0.25, 1.0)):
            for q in QUANTITIES:
                got = diag["windows"][f"{a:g}-{b:g}"][q]
                assert got == pytest.approx(_dispersion(y[q], t, a, b), rel=1e-12), (a, b, q)
        # the time of the ROP minimum in (0.2, 0.9) s against W_0: mean, spread, slope
        sel = (t >= 0.2) & (t <= 0.9)
        t_min = t[sel][np.argmin(y["rop"][:, sel], axis=1)]
        slope = np.cov(w, t_min)[0, 1] / np.var(w, ddof=1)
        (minimum,) = diag["minima"]
        assert minimum[:4] == pytest.approx([0.2, 0.9, t_min.mean(), t_min.std(ddof=1)])
        assert minimum[4] == pytest.approx(slope, rel=1e-9, abs=1e-15)
        assert diag["hook_load_sample_mean_offset_sigma"] == pytest.approx(
            (w.mean() - w0) / sigma, rel=1e-12
        )
        g = s["gauss"]
        for key in ("mean_rop_m_per_s", "stick_slip_severity"):
            m = np.asarray(group[f"metric_{key}"][:])[ok]
            # the control variate W_0: the least-squares line's value at w_0, its R^2
            fit, res, *_ = np.linalg.lstsq(np.column_stack([np.ones(6), w - w0]), m, rcond=None)
            cv = diag["control_variate"][key]
            assert cv["mean"] == pytest.approx(fit[0], rel=1e-9)
            assert cv["r2"] == pytest.approx(np.corrcoef(w, m)[0, 1] ** 2, rel=1e-9)
            assert cv["standard_error"] == pytest.approx(math.sqrt(res[0] / 4 / 6), rel=1e-9)
            mc_mean, mc_se = m.mean(), m.std(ddof=1) / math.sqrt(6)
            assert g["monte_carlo"][key]["mean"] == pytest.approx(mc_mean, rel=1e-12)
            assert g["monte_carlo"][key]["standard_error"] == pytest.approx(mc_se, rel=1e-12)
            # the smallest n from which every rule up to n_max is within one standard error
            within = [abs(e - mc_mean) <= mc_se for e in g["gauss"][key]]
            first = next((n for n in (1, 2) if all(within[n - 1 :])), None)
            assert g["nodes_within_se"][key] == first, key
        # the one-point rule is the run at the mean (dW = 0); the two-point one its nodes'
        one = sim.run(sim.parameters()).metrics()
        dev, weights = _beta_two_point_rule(case, sigma)
        two = [sim.run(sim.parameters(hook_load_deviation=d)).metrics() for d in dev]
        for key in ("mean_rop_m_per_s", "stick_slip_severity"):
            assert g["gauss"][key][0] == pytest.approx(one[key], rel=1e-9), key
            e2 = weights @ np.array([r[key] for r in two])
            assert g["gauss"][key][1] == pytest.approx(e2, rel=1e-9), key
    # the printed table: the seed's 5 kN figures beside ours at 1 and 5 kN
    seed = {"rop": "4.3 % | 16.0 %", "bit_speed": "- | 26.0 %"}
    seed |= {"torque_on_bit": "- | 12.0 %", "force_on_bit": "- | 6.0 %"}
    for q, label in zip(QUANTITIES, study.LABELS.values(), strict=True):
        assert f"| {label} | {seed[q]} | {ours[q][0]} | {ours[q][1]} |" in text.splitlines(), q
    for tag in ("sigma_1kN", "sigma_5kN"):
        for png in ("envelope_rop", "dispersion", "convergence", "hook_load"):
            assert (out / tag / f"{png}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # a second call resumes the stores: nothing is recomputed and the numbers are the same
    assert study.main([*args, "--workers", "1", "--out-dir", str(out), "--resume"]) == 0
    again = json.loads((out / "summary.json").read_text())
    for key in summary:
        assert again[key]["compute_time_s"] == summary[key]["compute_time_s"]
        for q in ("rop", "bit_speed"):
            assert again[key][q] == summary[key][q]


class _Run:
    """What the comparison reads of a Result: ``time`` and series by name."""

    def __init__(self, time: np.ndarray, **series: np.ndarray) -> None:
        self.time, self.series = time, series

    def __getitem__(self, name: str) -> np.ndarray:
        return self.series[name]


def test_full_nonlinear_compare_and_verdict():
    """Differences and verdicts of two made-up runs, against the numbers worked out here: the
    run with the forces stops converging at sample 9, so only samples 0-8 are compared."""
    study = _load("full_nonlinear")
    t = np.arange(11) * 0.1
    ones = np.ones(11, bool)
    lin = _Run(
        t,
        rop=1e-3 * np.arange(11.0),
        bit_speed=10.0 + np.sin(t),
        torque_on_bit=1e3 + 100.0 * np.cos(t),
        force_on_bit=-1e5 + 1e3 * t,
        lateral_displacement=np.zeros((11, 3)),
        contact_force=np.zeros((11, 3)),
        iterations=np.full(11, 3),
        converged=ones,
    )
    nl = _Run(t, **{k: v.copy() for k, v in lin.series.items()})
    nl.series["converged"] = np.arange(11) < 9
    nl["rop"][7] += 1e-3  # 1/8 of the rop range over samples 0-8, 1/4 of its mean
    nl["rop"][9:] += 1.0  # after the last converged step: not compared
    nl["torque_on_bit"][3] += 0.5  # about 1 % of its range: not very affected
    nl["force_on_bit"][5] += 100.0  # 1/8 of its range, 0.1 % of its mean: the level holds
    nl["lateral_displacement"][2, 1] = 2e-3
    nl["iterations"][1:9] = [4, 4, 5, 4, 4, 4, 4, 4]
    cmp = study._compare(lin, nl, 0.05)
    assert cmp["common_span_s"] == pytest.approx(0.8)
    rop = cmp["rop"]
    assert rop["range"] == pytest.approx(8e-3 * 3600)
    assert rop["max_difference"] == pytest.approx(3.6)
    assert rop["max_difference_of_range"] == pytest.approx(1 / 8)
    assert rop["max_difference_of_mean"] == pytest.approx(1 / 4)
    assert rop["first_time_above_threshold_s"] == pytest.approx(0.7)
    assert cmp["bit_speed"]["max_difference"] == 0.0
    assert cmp["bit_speed"]["first_time_above_threshold_s"] is None
    torque_range = 100.0 * (1 - math.cos(0.8))
    assert cmp["torque_on_bit"]["max_difference_of_range"] == pytest.approx(0.5 / torque_range)
    assert cmp["torque_on_bit"]["first_time_above_threshold_s"] is None
    fob = cmp["force_on_bit"]
    assert fob["max_difference_of_range"] == pytest.approx(1 / 8)
    assert fob["max_difference_of_mean"] == pytest.approx(100 / (1e5 - 400))
    assert fob["first_time_above_threshold_s"] == pytest.approx(0.5)
    assert cmp["nonlinear"]["max_lateral_displacement_mm"] == pytest.approx(2.0)
    assert cmp["nonlinear"]["mean_iterations"] == pytest.approx(33 / 8)
    assert cmp["nonlinear"]["max_iterations"] == 5
    assert cmp["linear"]["mean_iterations"] == 3.0
    assert math.isnan(cmp["lateral"]["max_difference_of_range"])  # no lateral range without
    verdict = study._verdict(cmp, 0.05, 0.01)
    named = {k: [txt.split(":")[0] for txt in v] for k, v in verdict.items()}
    assert named == {
        "holds": ["bit speed (rpm)", "torque-on-bit (kN m)"],
        "level": ["force-on-bit (kN)"],
        "fails": ["ROP (m/h)"],
    }
    assert (
        "12.50 % of its range" in verdict["fails"][0] and "from t = 0.70 s" in verdict["fails"][0]
    )


@pytest.mark.slow
def test_full_nonlinear_study_small(tmp_path, capsys):
    """The with/without comparison runs end to end on a short run; its run without the forces
    is the one simulated here, and its statements sort the quantities as its numbers do.

    In the slow tier (about 1 minute: it compiles the nonlinear rollouts at two time steps from
    an empty cache): the physics it meets is checked in the quick tier, the straight string
    staying straight with the forces on and the bit series moving a little by
    tests/test_nonlinear_dynamics.py, an eccentric string bending to the wall by
    tests/test_kernel.py, and the study's verdict logic by
    test_full_nonlinear_compare_and_verdict."""
    study = _load("full_nonlinear")
    out = tmp_path / "fnl"
    assert study.main(["--t-end", "0.6", "--out-dir", str(out)]) == 0
    text = capsys.readouterr().out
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

    from drillopt.dynamics.simulation import simulate
    from drillopt.dynamics.system import DynamicsOptions
    from drillopt.io.casefile import load_case

    res = simulate(load_case("ritto2009"), DynamicsOptions(t_end=0.6, nonlinear=False))
    for key, scale, _ in study.PANELS:
        y = res[key]
        assert seed[key]["range"] == pytest.approx((y.max() - y.min()) * scale, rel=1e-9), key
        assert seed[key]["mean_linear"] == pytest.approx(y.mean() * scale, rel=1e-9), key
    assert seed["linear"]["max_iterations"] == int(res["iterations"][1:].max())

    # each bit quantity of the seed pair is stated where its numbers put it
    statements = text.split("## Where the seed's claim holds")[1].splitlines()
    title = "seed case (no lateral excitation)"
    claims = {
        "level": f"- {title}: the claim holds for the level but not for the fluctuation of ",
        "holds": f"- {title}: the claim holds for ",
        "fails": f"- {title}: the claim does not hold for ",
    }
    stated = {}
    for kind, prefix in claims.items():
        lines = [ln for ln in statements if ln.startswith(prefix) and ln not in stated.values()]
        assert len(lines) <= 1, lines
        if lines:
            stated[kind] = lines[0]
    for key, _, label in study.PANELS:
        c = seed[key]
        if c["first_time_above_threshold_s"] is None:
            kind = "holds"
        elif c["max_difference_of_mean"] < 0.01:
            kind = "level"
        else:
            kind = "fails"
        assert f"{label}: largest difference {c['max_difference']:.3g} = " in stated[kind], key
    for png in ("seed_bit", "seed_lateral", "excited_bit", "excited_lateral"):
        assert (out / f"{png}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert text.endswith((out / "report.md").read_text() + "\n")  # what it printed last
