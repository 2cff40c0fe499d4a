"""Tests of the polynomial-chaos Sobol' indices of drillopt.uq.pce (docs/uncertainty.md, "Global
sensitivity: Sobol indices"): the Ishigami function and a linear model against their analytic
indices, chaospy's own Sens_m and Sens_t, the fit on a Sobol' design, the JSON round trip and
the input checks."""

from __future__ import annotations

import json
import math
import re

import chaospy
import numpy as np
import pytest

from drillopt.uq.laws import HookLoadBeta
from drillopt.uq.maxent import maxent_law
from drillopt.uq.pce import PCEResult, pce_from_design, pce_indices
from drillopt.uq.sobol import sobol_design, sobol_indices

A, B = 7.0, 0.1
ISHIGAMI = {f"x{i}": maxent_law(support=(-math.pi, math.pi), name=f"x{i}") for i in (1, 2, 3)}
MIXED = {
    "friction": maxent_law(support=(0.0, 1.0), mean=0.3, std=0.1, name="friction"),
    "damping": maxent_law(mean=2.0, cv=0.5, name="damping"),
    "stiffness": maxent_law(support=(0.0, 1.0), mean=0.7, name="stiffness"),
}


def ishigami(x: np.ndarray) -> np.ndarray:
    return np.sin(x[:, 0]) + A * np.sin(x[:, 1]) ** 2 + B * x[:, 2] ** 4 * np.sin(x[:, 0])


def ishigami_analytic() -> dict[str, tuple[float, float]]:
    """(first, total) from the closed form (derived in tests/test_sobol.py)."""
    law = ISHIGAMI["x3"]
    m4, m8 = law.expectation(lambda x: x**4, 8), law.expectation(lambda x: x**8, 8)
    v1, v2 = 0.5 * (1.0 + B * m4) ** 2, A**2 * (3.0 / 8.0 - 0.25)
    v = 0.5 * (1.0 + 2.0 * B * m4 + B**2 * m8) + v2
    return {"x1": (v1 / v, (v - v2) / v), "x2": (v2 / v, v2 / v), "x3": (0.0, (v - v1 - v2) / v)}


def _max_error(res: PCEResult, analytic: dict[str, tuple[float, float]]) -> float:
    return max(
        abs(res.outputs["y"][p][k] - v)
        for p, pair in analytic.items()
        for k, v in zip(("first", "total"), pair, strict=True)
    )


def test_ishigami_order_10_is_close_to_analytic_and_loo_tracks_the_error():
    analytic = ishigami_analytic()
    res = pce_indices(ISHIGAMI, 10, model=ishigami, seed=1)
    assert (res.terms, res.samples) == (286, 1024)  # binomial(13, 3); 2 x 286 -> 1024
    assert _max_error(res, analytic) < 1e-3
    assert res.loo_error["y"] < 1e-4
    assert res.mean["y"] == pytest.approx(A / 2, abs=1e-3)  # E Y = a E{sin^2} = a/2
    assert res.ranking("y") == ["x1", "x2", "x3"]
    low = pce_indices(ISHIGAMI, 6, model=ishigami, seed=1)
    assert low.loo_error["y"] > 1e-2 and _max_error(low, analytic) > 5e-3


def test_linear_model_is_exact_on_the_law_germ_not_on_the_uniform_one():
    coef = np.array([4.0, 0.5, 1.0])
    variance = coef**2 * np.array([law.variance for law in MIXED.values()])
    share = variance / variance.sum()
    mean = coef @ np.array([law.mean for law in MIXED.values()])
    exact = pce_indices(MIXED, 1, model=lambda x: x @ coef)
    assert exact.germ == "law" and exact.terms == 4
    assert exact.loo_error["y"] < 1e-20
    for p, s in zip(MIXED, share, strict=True):
        assert exact.outputs["y"][p]["first"] == pytest.approx(s, abs=1e-12)
        assert exact.outputs["y"][p]["total"] == pytest.approx(s, abs=1e-12)
    assert exact.mean["y"] == pytest.approx(mean, rel=1e-12)
    assert exact.variance["y"] == pytest.approx(variance.sum(), rel=1e-10)
    # the Gamma's quantile is not a polynomial of U: the uniform germ needs more, and says so
    uni = pce_indices(MIXED, 4, model=lambda x: x @ coef, germ="uniform")
    assert uni.germ == "uniform" and uni.loo_error["y"] > 1e-3
    assert (
        max(abs(uni.outputs["y"][p]["total"] - s) for p, s in zip(MIXED, share, strict=True)) > 1e-3
    )


def _standardised(law):
    """chaospy's distribution of z = (X - mean)/std (the germ "law")."""
    m, s = law.mean, law.std
    lo, hi = ((v - m) / s for v in law.support)
    if law.kind == "beta":
        return chaospy.Beta(law.alpha, law.beta, lo, hi)
    if law.kind == "gamma":
        return chaospy.Gamma(law.shape, 1.0 / math.sqrt(law.shape), -math.sqrt(law.shape))
    return chaospy.UserDistribution(
        cdf=lambda z: law.cdf(np.clip(m + s * z, *law.support)),
        pdf=lambda z: s * law.pdf(np.clip(m + s * z, *law.support)),
        lower=lambda: lo,
        upper=lambda: hi,
        ppf=lambda q: (law.quantile(np.clip(q, 0.0, 1.0)) - m) / s,
    )


def test_indices_are_chaospys_sens_m_and_sens_t_of_the_expansion():
    def model(x):
        return {"y": np.exp(3.0 * x[:, 0]) * x[:, 1] + x[:, 2] ** 2 + 5.0 * x[:, 0] * x[:, 2]}

    res = pce_indices(MIXED, 2, model=model, samples=64, seed=4)
    joint = chaospy.J(*[_standardised(law) for law in MIXED.values()])
    expansion = chaospy.generate_expansion(2, joint, normed=True)
    assert [list(expansion[k].exponents.max(axis=0)) for k in range(10)] == res.multi_indices
    poly = chaospy.sum(expansion * np.array(res.coefficients["y"]), axis=-1)
    first, total = chaospy.Sens_m(poly, joint), chaospy.Sens_t(poly, joint)
    for j, p in enumerate(MIXED):
        assert res.outputs["y"][p]["first"] == pytest.approx(first[j], abs=1e-9)
        assert res.outputs["y"][p]["total"] == pytest.approx(total[j], abs=1e-9)
    # the interactions are there: the first indices do not add up to 1
    assert sum(res.outputs["y"][p]["first"] for p in MIXED) < 0.99


def test_fit_on_a_sobol_design_matches_the_sobol_estimates():
    design = sobol_design(ISHIGAMI, 128, seed=3)
    y = ishigami(design.points)
    y[[7, 100, 101]] = np.nan
    res = pce_from_design(design, {"y": y}, order=8)
    assert res.samples == 128 * 5 and res.dropped == {"y": 3} and res.seed is None
    assert _max_error(res, ishigami_analytic()) < 2e-3
    sob = sobol_indices(design, {"y": y})
    for p in res.names:
        for k in ("first", "total"):
            assert (
                abs(res.outputs["y"][p][k] - sob.outputs["y"][p][k])
                <= sob.outputs["y"][p][k + "_ci"]
            )


def test_hook_load_law_is_its_beta():
    hook = HookLoadBeta(w1=408e3, w2=1078e3, w0=978e3, sigma=20e3)
    laws = {"hook_load": hook, "x": maxent_law(support=(0.0, 1.0))}
    res = pce_indices(laws, 2, model=lambda x: 1e-5 * x[:, 0] + 2.0 * x[:, 1] ** 2)
    v_hook, v_x = (1e-5 * 20e3) ** 2, 4.0 * (1 / 5 - 1 / 9)  # Var x^2 = E x^4 - (E x^2)^2
    share = v_hook / (v_hook + v_x)
    assert res.outputs["y"]["hook_load"]["total"] == pytest.approx(share, abs=1e-10)
    assert res.loo_error["y"] < 1e-20


def test_json_round_trip_is_exact():
    res = pce_indices(ISHIGAMI, 3, model=lambda x: {"a": ishigami(x), "b": x[:, 0]}, seed=2)
    data = json.loads(res.to_json())
    assert set(data) >= {"outputs", "samples", "wall_time_s"}
    assert set(data["outputs"]["a"]["x1"]) == {"first", "total"}
    assert PCEResult.from_dict(data) == res and PCEResult.from_dict(res.to_dict()) == res
    assert res.outputs["b"]["x1"]["first"] == pytest.approx(1.0, abs=1e-12)
    data["loo_error"]["a"] *= 1.0 + 1e-15
    assert PCEResult.from_dict(data) != res


def test_truncexp_next_to_its_bound_is_refused_on_the_law_germ():
    laws = {"x": maxent_law(support=(0.0, 1.0), mean=1.0 - 1e-5, name="x")}
    with pytest.raises(ValueError, match=re.escape("use germ='uniform'")):
        pce_indices(laws, 4, model=lambda x: x[:, 0])
    res = pce_indices(laws, 4, model=lambda x: x[:, 0] ** 2, germ="uniform")
    assert res.outputs["y"]["x"]["total"] == pytest.approx(1.0)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"order": 0}, "order: got 0, expected an integer >= 1"),
        ({"samples": 10}, "samples: got 10, expected more than the 10 terms of order 2"),
        ({"seed": -1}, "seed: got -1, expected an integer >= 0"),
        ({"germ": "hermite"}, "germ: got 'hermite', expected one of ['law', 'uniform']"),
        ({"model": None}, "model: got neither, expected either model or unit and outputs"),
        ({"unit": np.zeros((20, 3))}, "model: got a model and points"),
        ({"model": lambda x: x[:, :2]}, "outputs['y']: got shape (32, 2), expected (32,)"),
        ({"model": lambda x: np.ones(len(x))}, "outputs['y']: got a constant output"),
        ({"model": None, "unit": np.full((20, 3), 2.0), "outputs": np.zeros(20)}, "unit: got"),
        ({"model": None, "unit": np.full((20, 3), 0.5)}, "outputs: got None"),
        (
            {"model": lambda x: np.where(np.arange(len(x)) < 5, x[:, 1], np.nan)},
            "outputs['y']: got 5 finite evaluations, expected more than the 10 terms",
        ),
        ({"laws": {"x": "uniform"}}, "laws['x']: got str 'uniform', expected a law"),
    ],
)
def test_bad_inputs_name_field_and_value(kwargs, message):
    call = {"laws": ISHIGAMI, "order": 2, "model": ishigami, "samples": 32} | kwargs
    with pytest.raises(ValueError, match=re.escape(message)):
        pce_indices(call.pop("laws"), call.pop("order"), **call)
