"""Tests of the Sobol' indices of drillopt.uq.sobol (docs/uncertainty.md, "Global sensitivity:
Sobol indices"): the Ishigami function and a linear model against their analytic indices, the
meaning of the intervals, the design's layout and prefixes, the NaN rule, the JSON round trip,
the figures and the input checks."""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest
from scipy import stats

from drillopt.uq.maxent import law_from_dict, maxent_law
from drillopt.uq.sobol import (
    INDEX_KEYS,
    UNIT_EPS,
    SobolDesign,
    SobolResult,
    map_unit,
    sobol_design,
    sobol_indices,
)
from drillopt.uq.sobolplots import plot_convergence, plot_indices

A, B = 7.0, 0.1  # the Ishigami constants
ISHIGAMI = {f"x{i}": maxent_law(support=(-math.pi, math.pi), name=f"x{i}") for i in (1, 2, 3)}


def ishigami(x: np.ndarray) -> np.ndarray:
    return np.sin(x[:, 0]) + A * np.sin(x[:, 1]) ** 2 + B * x[:, 2] ** 4 * np.sin(x[:, 0])


def ishigami_analytic() -> dict[str, tuple[float, float]]:
    """(first, total) of each input, from the closed form.

    Y = sin x1 (1 + b x3^4) + a sin^2 x2, the x_i independent and uniform on [-pi, pi], so
    E{sin x} = 0, E{sin^2 x} = 1/2, E{sin^4 x} = 3/8; the moments of x3 are taken from the law.
    V1 = Var E{Y | x1} = (1 + b E x^4)^2 / 2; V2 = a^2 Var sin^2 x2 = a^2 (3/8 - 1/4);
    V = E{sin^2 x1} E{(1 + b x3^4)^2} + V2 = (1 + 2 b E x^4 + b^2 E x^8) / 2 + V2;
    V13 = V - V1 - V2 (x3 acts only with x1), V3 = 0.
    """
    law = ISHIGAMI["x3"]
    m4 = law.expectation(lambda x: x**4, 8)
    m8 = law.expectation(lambda x: x**8, 8)
    v1 = 0.5 * (1.0 + B * m4) ** 2
    v2 = A**2 * (3.0 / 8.0 - 0.25)
    v = 0.5 * (1.0 + 2.0 * B * m4 + B**2 * m8) + v2
    v13 = v - v1 - v2
    return {"x1": (v1 / v, (v1 + v13) / v), "x2": (v2 / v, v2 / v), "x3": (0.0, v13 / v)}


@pytest.fixture(scope="module")
def ishigami_run():
    design = sobol_design(ISHIGAMI, 8192, seed=2026)
    return design, sobol_indices(design, {"y": ishigami(design.points)})


def test_ishigami_analytic_indices_are_the_published_ones():
    # Saltelli et al. 2008, Global Sensitivity Analysis: The Primer, for a = 7, b = 0.1
    published = {"x1": (0.3139, 0.5576), "x2": (0.4424, 0.4424), "x3": (0.0, 0.2437)}
    got = ishigami_analytic()
    for p, (s, t) in published.items():
        assert got[p][0] == pytest.approx(s, abs=5e-5)
        assert got[p][1] == pytest.approx(t, abs=5e-5)


def test_ishigami_indices_inside_their_confidence_intervals(ishigami_run):
    design, res = ishigami_run
    assert res.samples == 8192 * 5 == design.evaluations
    analytic = ishigami_analytic()
    for p, (s, t) in analytic.items():
        idx = res.outputs["y"][p]
        # narrow intervals: the check below could not pass with a wrong estimator
        assert 0.0 < idx["first_ci"] < 0.035 and 0.0 < idx["total_ci"] < 0.035
        assert abs(idx["first"] - s) <= idx["first_ci"]
        assert abs(idx["total"] - t) <= idx["total_ci"]
        # the scrambled Sobol' points do far better than the (iid) bootstrap says
        assert abs(idx["first"] - s) < 5e-3 and abs(idx["total"] - t) < 5e-3
    # x3 acts only through its interaction with x1
    y3 = res.outputs["y"]["x3"]
    assert y3["total"] - y3["first"] > 0.2 > y3["total_ci"] + y3["first_ci"]
    assert res.dropped_blocks == {"y": 0}


def test_ranking_is_by_total_index_not_first(ishigami_run):
    _, res = ishigami_run
    first = sorted(res.names, key=lambda p: -res.outputs["y"][p]["first"])
    assert first == ["x2", "x1", "x3"]
    assert res.ranking("y") == ["x1", "x2", "x3"]
    with pytest.raises(ValueError, match=r"output: got 'rop', expected one of \['y'\]"):
        res.ranking("rop")


def _iid_design(laws, n: int, seed: int) -> SobolDesign:
    """Saltelli's layout on independent uniform A and B (not a Sobol' sequence)."""
    d = len(laws)
    rng = np.random.default_rng(seed)
    a, b = rng.random((n, d)), rng.random((n, d))
    rows = [a] + [np.where(np.arange(d) == j, b, a) for j in range(d)] + [b]
    unit = np.stack(rows, axis=1).reshape(n * (d + 2), d)
    dicts = {k: law.to_dict() for k, law in laws.items()}
    return SobolDesign(tuple(laws), dicts, n, seed, unit, map_unit(laws, unit))


def test_interval_is_the_stated_normal_bootstrap_half_width():
    # With independent points the estimators' spread is what the bootstrap measures: the
    # 95 % half-width is 1.96 x the standard error, and covers the truth 95 % of the time.
    analytic = ishigami_analytic()
    err, ci = [], []
    for seed in range(50):
        design = _iid_design(ISHIGAMI, 256, seed)
        res = sobol_indices(design, {"y": ishigami(design.points)})
        for p, (s, t) in analytic.items():
            idx = res.outputs["y"][p]
            err.append([idx["first"] - s, idx["total"] - t])
            ci.append([idx["first_ci"], idx["total_ci"]])
    err, ci = np.array(err), np.array(ci)
    coverage = float(np.mean(np.abs(err) <= ci))
    assert 0.88 <= coverage <= 0.99, coverage
    ratio = ci.reshape(50, 6).mean(axis=0) / (1.96 * np.sqrt((err.reshape(50, 6) ** 2).mean(0)))
    assert np.all((ratio > 0.7) & (ratio < 1.4)), ratio
    # the level scales the same bootstrap replicates by z((1 + level)/2)
    design = _iid_design(ISHIGAMI, 256, 0)
    y = {"y": ishigami(design.points)}
    r95, r50 = sobol_indices(design, y), sobol_indices(design, y, conf_level=0.5)
    scale = stats.norm.ppf(0.75) / stats.norm.ppf(0.975)
    for p in r95.names:
        assert r50.outputs["y"][p]["first"] == r95.outputs["y"][p]["first"]
        assert r50.outputs["y"][p]["total_ci"] == pytest.approx(
            scale * r95.outputs["y"][p]["total_ci"], rel=1e-12
        )


def test_linear_model_with_beta_gamma_and_truncexp_laws():
    laws = {
        "friction": maxent_law(support=(0.0, 1.0), mean=0.3, std=0.1, name="friction"),
        "damping": maxent_law(mean=2.0, cv=0.5, name="damping"),
        "stiffness": maxent_law(support=(0.0, 1.0), mean=0.7, name="stiffness"),
    }
    assert [type(v).__name__ for v in laws.values()] == [
        "BetaLaw",
        "GammaLaw",
        "TruncatedExponentialLaw",
    ]
    coef = np.array([4.0, 0.5, 1.0])
    variance = coef**2 * np.array([law.variance for law in laws.values()])
    share = dict(zip(laws, variance / variance.sum(), strict=True))  # S_i = ST_i
    design = sobol_design(laws, 4096, seed=7)
    assert np.all(np.isfinite(design.points)) and np.all(design.points[:, 1] > 0.0)
    res = sobol_indices(design, {"y": design.points @ coef})
    for p, s in share.items():
        idx = res.outputs["y"][p]
        assert idx["first_ci"] < 0.04 and idx["total_ci"] < 0.04
        assert abs(idx["first"] - s) <= idx["first_ci"] and abs(idx["total"] - s) <= idx["total_ci"]
        assert abs(idx["first"] - s) < 0.01 and abs(idx["total"] - s) < 0.01
    assert res.ranking("y") == ["damping", "friction", "stiffness"]


def test_design_is_salibs_layout_mapped_by_the_quantiles():
    laws = {"f": maxent_law(support=(0.1, 0.5), mean=0.35), "k": maxent_law(mean=3.0, cv=0.3)}
    design = sobol_design(laws, 32, seed=3)
    d = 2
    assert design.unit.shape == design.points.shape == (32 * (d + 2), d)
    assert (design.dimension, design.block, design.evaluations) == (2, 4, 128)
    blocks = design.unit.reshape(32, d + 2, d)
    a, b = blocks[:, 0], blocks[:, -1]
    assert not np.any(a == b)
    for j in range(d):  # row 1 + j is A with column j from B
        assert np.array_equal(blocks[:, 1 + j, j], b[:, j])
        others = [c for c in range(d) if c != j]
        assert np.array_equal(blocks[:, 1 + j, others], a[:, others])
    assert np.all((design.unit > 0.0) & (design.unit < 1.0))
    for j, law in enumerate(design.law_objects().values()):
        assert law == list(laws.values())[j]
        np.testing.assert_allclose(law.cdf(design.points[:, j]), design.unit[:, j], atol=1e-9)
    np.testing.assert_array_equal(design.inputs()["k"], design.points[:, 1])
    with pytest.raises(ValueError):
        design.points[0, 0] = 1.0  # read-only
    # a unit point at 0 or 1 is clipped before the Gamma's quantile: finite
    x = map_unit({"k": laws["k"]}, np.array([[0.0], [1.0]]))
    assert np.all(np.isfinite(x)) and x[1, 0] == laws["k"].quantile(1.0 - UNIT_EPS)
    assert design.laws == {k: law_from_dict(v).to_dict() for k, v in design.laws.items()}


def test_prefix_of_a_design_is_the_smaller_design():
    big = sobol_design(ISHIGAMI, 1024, seed=5)
    small = sobol_design(ISHIGAMI, 64, seed=5)
    pre = big.prefix(64)
    assert pre.samples == 64 and pre.seed == 5
    np.testing.assert_array_equal(pre.unit, small.unit)
    np.testing.assert_array_equal(pre.points, small.points)
    np.testing.assert_array_equal(big.unit[: 64 * 5], small.unit)
    assert not np.array_equal(sobol_design(ISHIGAMI, 64, seed=6).unit, small.unit)
    with pytest.raises(ValueError, match=r"n: got 2048, expected <= samples = 1024"):
        big.prefix(2048)


def test_convergence_is_the_estimate_on_nested_prefixes():
    design = sobol_design(ISHIGAMI, 1024, seed=9)
    y = ishigami(design.points)
    res = sobol_indices(design, {"y": y})
    curve = res.convergence["y"]
    assert curve["base_samples"] == [64, 128, 256, 512, 1024]
    assert curve["kept_blocks"] == curve["base_samples"]
    for i, n in enumerate(curve["base_samples"]):
        sub = sobol_indices(design.prefix(n), {"y": y[: n * 5]}).outputs["y"]
        for p in res.names:
            for k in INDEX_KEYS:
                assert curve["indices"][p][k][i] == sub[p][k]
    for p in res.names:
        assert {k: v[-1] for k, v in curve["indices"][p].items()} == res.outputs["y"][p]
    # the intervals shrink with N
    ci = np.array(curve["indices"]["x1"]["total_ci"])
    assert ci[-1] < 0.5 * ci[0]
    # prefixes below 8 base points are left out
    small = sobol_design(ISHIGAMI, 64, seed=9)
    assert sobol_indices(small, {"y": ishigami(small.points)}).convergence["y"]["base_samples"] == [
        8,
        16,
        32,
        64,
    ]


def test_blocks_with_a_nan_are_dropped_for_that_output_only():
    design = sobol_design(ISHIGAMI, 256, seed=11)
    clean = ishigami(design.points)
    y = clean.copy()
    bad_rows = [3 * 5 + 1, 10 * 5, 10 * 5 + 4, 200 * 5 + 2, 201 * 5 + 3]
    y[bad_rows[:-1]] = np.nan
    y[bad_rows[-1]] = np.inf  # any non-finite value is a failure
    res = sobol_indices(design, {"y": y, "z": clean})
    assert res.dropped_blocks == {"y": 4, "z": 0}
    assert res.outputs["z"] == sobol_indices(design, {"z": clean}).outputs["z"]
    # the same as the analysis of the design without those blocks
    keep = np.setdiff1d(np.arange(256), [3, 10, 200, 201])
    rows = (keep[:, None] * 5 + np.arange(5)).ravel()
    reduced = SobolDesign(
        design.names, design.laws, 252, design.seed, design.unit[rows], design.points[rows]
    )
    assert res.outputs["y"] == sobol_indices(reduced, {"y": clean[rows]}).outputs["y"]
    assert res.convergence["y"]["kept_blocks"] == [14, 30, 62, 126, 252]  # blocks 3, 10 early
    assert res.outputs["y"] != res.outputs["z"]


def test_fewer_than_eight_blocks_left_is_refused():
    design = sobol_design(ISHIGAMI, 16, seed=1)
    y = ishigami(design.points)
    y[np.arange(9) * 5 + 2] = np.nan
    msg = r"outputs\['y'\]: got 7 base points without a NaN of 16, expected at least 8"
    with pytest.raises(ValueError, match=msg):
        sobol_indices(design, {"y": y})
    y[2] = 0.0  # 8 left: accepted, and the small prefixes are skipped
    res = sobol_indices(design, {"y": y})
    assert res.dropped_blocks == {"y": 8} and res.convergence["y"]["base_samples"] == [16]


def test_json_round_trip_is_exact(ishigami_run):
    design, _ = ishigami_run
    small = design.prefix(64)
    res = sobol_indices(small, {"y": ishigami(small.points), "y2": ishigami(small.points) ** 2})
    data = json.loads(res.to_json())
    assert set(data) >= {"outputs", "samples", "wall_time_s"}
    assert set(data["outputs"]) == {"y", "y2"}
    assert all(set(v) == set(INDEX_KEYS) for v in data["outputs"]["y"].values())
    assert data["samples"] == 320 and data["base_samples"] == 64
    back = SobolResult.from_dict(data)
    assert back == res and SobolResult.from_dict(res.to_dict()) == res
    assert back.names == ("x1", "x2", "x3") and isinstance(back.names, tuple)
    data["outputs"]["y"]["x1"]["total"] = math.nextafter(data["outputs"]["y"]["x1"]["total"], 1)
    assert SobolResult.from_dict(data) != res
    with pytest.raises(ValueError, match="samples: missing"):
        SobolResult.from_dict({"outputs": {}, "names": [], "wall_time_s": 0.0})


def test_bootstrap_is_seeded_even_with_seed_zero():
    # SALib draws from the global RNG when given seed 0 (two calls would differ); sobol_indices
    # must not
    design = sobol_design(ISHIGAMI, 64, seed=0)
    y = {"y": ishigami(design.points)}
    r1 = sobol_indices(design, y, seed=0)
    r2 = sobol_indices(design, y, seed=0)
    assert r1.outputs == r2.outputs and r1.bootstrap_seed == 0
    assert sobol_indices(design, y, seed=1).outputs != r1.outputs


def test_figures_draw_the_indices(tmp_path, ishigami_run):
    design, _ = ishigami_run
    small = design.prefix(256)
    res = sobol_indices(small, {"y": ishigami(small.points)})
    fig = plot_indices(res, "y", tmp_path / "indices.png")
    assert (tmp_path / "indices.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    ax = fig.axes[0]
    heights = [round(r.get_height(), 12) for r in ax.patches]
    expected = [res.outputs["y"][p][k] for k in ("first", "total") for p in res.ranking("y")]
    assert heights == [round(v, 12) for v in expected]
    fig = plot_convergence(res, "y", tmp_path / "convergence.png")
    assert (tmp_path / "convergence.png").stat().st_size > 1000
    lines = fig.axes[1].get_lines()
    assert [ln.get_label() for ln in lines] == res.ranking("y")
    np.testing.assert_array_equal(lines[0].get_xdata(), [16, 32, 64, 128, 256])
    np.testing.assert_array_equal(
        lines[0].get_ydata(), res.convergence["y"]["indices"]["x1"]["total"]
    )
    with pytest.raises(ValueError, match=r"output: got 'z'"):
        plot_indices(res, "z")


@pytest.mark.parametrize(
    ("call", "message"),
    [
        (lambda: sobol_design(ISHIGAMI, 100, 0), "samples: got 100, expected a power of two >= 8"),
        (lambda: sobol_design(ISHIGAMI, 4, 0), "samples: got 4, expected a power of two >= 8"),
        (lambda: sobol_design(ISHIGAMI, 64.0, 0), "samples: got 64.0, expected a power of two"),
        (lambda: sobol_design(ISHIGAMI, 64, -1), "seed: got -1, expected an integer >= 0"),
        (lambda: sobol_design({}, 64, 0), "laws: got {}, expected a non-empty mapping"),
        (lambda: sobol_design({"x": 3.0}, 64, 0), "laws['x']: got float 3.0, expected a law"),
        (lambda: map_unit(ISHIGAMI, np.full((2, 3), 1.5)), "unit: got an array of shape (2, 3)"),
    ],
)
def test_bad_design_inputs_name_field_and_value(call, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        call()


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"outputs": {}}, "outputs: got {}, expected a mapping"),
        ({"outputs": {"y": np.zeros(7)}}, "outputs['y']: got shape (7,), expected (80,)"),
        ({"outputs": {"y": np.ones(80)}}, "outputs['y']: got the constant 1.0"),
        ({"outputs": {"y": ["a"] * 80}}, "outputs['y']: got ['a'"),
        ({"conf_level": 1.5}, "conf_level: got 1.5, expected 0 < conf_level < 1"),
        ({"conf_level": "high"}, "conf_level: got 'high', expected 0 < conf_level < 1"),
        ({"seed": -3}, "seed: got -3, expected an integer >= 0"),
        ({"num_resamples": 1}, "num_resamples: got 1, expected an integer >= 2"),
    ],
)
def test_bad_analysis_inputs_name_field_and_value(kwargs, message):
    design = sobol_design(ISHIGAMI, 16, seed=0)
    kwargs = {"outputs": {"y": ishigami(design.points)}} | kwargs
    with pytest.raises(ValueError, match=re.escape(message)):
        sobol_indices(design, **kwargs)
