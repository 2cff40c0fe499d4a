"""One hook load (issue 15, item 6): every output states the model's hook load under one name,
and the hook-load law's support apart from it, named as the law's.

- ``hook_load_n`` is the model's hook load (its weight with the bit off bottom at the run's
  flow minus the bit force) in ``drillopt modes``, ``simulate`` and ``montecarlo`` (JSON and
  text), the attrs of a run's result and the API's results; ``--hook-load`` reads the same;
- ``hook_load_law`` holds the law: its support w_1, w_2, its mean w_0 = w_2 - f_c, and where each
  bound comes from;
- the seed keeps its literal support (408 kN, 1078 kN) and says so; a case that leaves the support
  out gets w_2 = the model's weight with the bit off bottom and w_1 = max(0, w_2 - f_c,cr), both
  at its flow, computed independently here from the model's summary.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

import drillopt as do
from drillopt.cli import main
from drillopt.io.casefile import CaseError, case_to_dict
from drillopt.io.casefile import load_case as load_io
from drillopt.reduced.model import build_model, summarize

SEED = (Path(do.__file__).parent / "cases" / "ritto2009.toml").read_text()
TABLE = '[hook_load]\nminimum = "408 kN"                  # w_1\n'
TABLE += (
    'maximum = "1078 kN"                 # w_2 (a case input, not the model\'s computed weight)\n'
)
SHORT = ["--t-end", "0.2", "--no-compile", "--quiet"]
#: the Monte Carlo runs in the calling process: what it states of the hook load does not depend on
#: the executor (tests/test_montecarlo.py), and a pool of worker processes costs seconds to start
MC = ["montecarlo", "--executor", "serial"]
SEED_LAW = {"w1_n": 408e3, "w2_n": 1078e3, "w0_n": 978e3, "w1_from": "case", "w2_from": "case"}

pytestmark = pytest.mark.usefixtures("private_codegen_cache")


def _case(tmp_path: Path, table: str) -> str:
    assert TABLE in SEED
    path = tmp_path / "well.toml"
    path.write_text(SEED.replace(TABLE, table))
    return str(path)


def _json(capsys, argv: list[str]) -> dict:
    code = main([*argv, "--json"])
    cap = capsys.readouterr()
    assert code == 0, cap.err
    return json.loads(cap.out)


def _text(capsys, argv: list[str]) -> str:
    code = main(argv)
    cap = capsys.readouterr()
    assert code == 0, cap.err
    return cap.out


@pytest.fixture(scope="module")
def seed_summary():
    return summarize(build_model(do.load_case("ritto2009")))


def test_every_output_states_the_same_model_hook_load_for_the_seed(capsys, tmp_path, seed_summary):
    hook = seed_summary.hook_load_n  # the model's N_true(0) at 100 kN and the seed's flow
    assert hook == pytest.approx(seed_summary.weight_n - 100e3, rel=1e-12)
    modes = _json(capsys, ["modes"])
    nc = tmp_path / "run.nc"
    run = _json(capsys, ["simulate", *SHORT, "--out", str(nc)])
    study = _json(capsys, [*MC, *SHORT, "--samples", "2", "--sigma", "5 kN"])
    api = do.simulate("ritto2009", t_end="0.2 s", compile=False)
    saved = do.Result.load(nc).attrs
    for out in (modes, run, study, api.attrs, saved):
        assert out["hook_load_n"] == hook
        assert out["weight_n"] == seed_summary.weight_n
        assert {k: out["hook_load_law"][k] for k in SEED_LAW} == SEED_LAW
    assert "hook_load_kn" not in run  # one key per quantity
    # the law's draws, apart: their sample mean is near the law's mean, not the model's load
    assert abs(study["hook_load_law"]["sample_mean_n"] - 978e3) < 20e3


def test_the_texts_name_the_model_hook_load_and_the_law_apart(capsys):
    modes = _text(capsys, ["modes"])
    assert "hook load at the bit force        885.4 kN" in modes
    assert "(the model's: weight - f_c)" in modes
    law = "]408.0, 1078.0[ kN, given in the case (literal values, not computed)"
    assert f"support ]w_1, w_2[         {law}" in modes
    assert "mean w_0 = w_2 - f_c          978.0 kN" in modes
    run = _text(capsys, ["simulate", *SHORT])
    assert "hook load 885.4 kN (the model's: weight 985.4 kN - f_c)" in run
    assert f"mean w_0 = w_2 - f_c = 978.0 kN, support {law}" in run
    study = _text(capsys, [*MC, *SHORT, "--samples", "2", "--sigma", "5 kN"])
    assert "hook load 885.357 kN at the setpoint (the model's: weight 985.357 kN - f_c" in study
    assert f"  support {law}" in study


def test_the_hook_load_option_reads_the_model_hook_load(capsys, seed_summary):
    """--hook-load H sets f_c = W - H: the hook load modes prints is the seed's 100 kN."""
    h = seed_summary.weight_n - 100e3  # W - f_c, exact in floating point at these magnitudes
    a = _json(capsys, ["simulate", *SHORT, "--hook-load", f"{h!r} N"])
    assert a["bit_force_n"] == 100e3 and a["hook_load_n"] == seed_summary.hook_load_n
    res = do.simulate("ritto2009", hook_load=h, t_end="0.2 s", compile=False)
    assert res.attrs["bit_force_n"] == 100e3


def test_a_case_without_a_support_gets_the_model_s(tmp_path, capsys):
    path = _case(tmp_path, "")
    case = do.load_case(path)
    s = summarize(build_model(case))  # the model's figures at the case's flow
    assert case.hook_load.maximum == s.weight_n
    assert case.hook_load.minimum == s.weight_n - s.critical_bit_force_n
    assert case.hook_load.from_model == ("minimum", "maximum")
    law = {"w1_n": case.hook_load.minimum, "w2_n": s.weight_n, "w1_from": "model"}
    law |= {"w2_from": "model", "w0_n": s.weight_n - 100e3}
    modes = _json(capsys, ["modes", path])
    run = _json(capsys, ["simulate", path, *SHORT])
    study = _json(capsys, [*MC, path, *SHORT, "--samples", "2", "--sigma", "1 kN"])
    for out in (modes, run, study):
        assert {k: out["hook_load_law"][k] for k in law} == law
        assert out["hook_load_n"] == s.hook_load_n  # the law's mean w_0 is the model's load
    text = _text(capsys, ["modes", path])
    assert "from the model: w_2 = its weight with the bit off bottom, w_1 = w_2 - f_c,cr" in text


def test_the_default_support_is_narrow_near_buckling(tmp_path):
    """]W - f_c,cr, W[ holds the hook loads of the admissible bit forces: at the seed's 100 kN
    (97 % of f_c,cr) the Beta law admits a sigma of 2.2 kN, not 5 kN."""
    case = do.load_case(_case(tmp_path, ""))
    with pytest.raises(ValueError, match=r"expected 0 < sigma < 2201\.\d+ N"):
        do.HookLoadBeta.from_case(case, sigma=5e3)
    assert do.HookLoadBeta.from_case(case, sigma=2e3).w0 == case.hook_load.maximum - 100e3


def test_a_given_bound_is_kept_and_the_other_follows(tmp_path, capsys):
    case = do.load_case(_case(tmp_path, '[hook_load]\nmaximum = "1078 kN"\n'))
    f_cr = summarize(build_model(case)).critical_bit_force_n
    assert case.hook_load.maximum == 1078e3
    assert case.hook_load.minimum == 1078e3 - f_cr
    assert case.hook_load.from_model == ("minimum",)
    text = _text(capsys, ["modes", _case(tmp_path, '[hook_load]\nmaximum = "1078 kN"\n')])
    assert "w_1 from the model, w_2 given in the case" in text
    with pytest.raises(CaseError, match="hook_load.minimum: got 990000 N, expected a value below "):
        do.load_case(_case(tmp_path, '[hook_load]\nminimum = "990 kN"\n'))


def test_the_rule_of_the_defaults(tmp_path):
    path = _case(tmp_path, "")
    case = load_io(path, hook_load_defaults=lambda c: (500e3, 100e3))
    assert (case.hook_load.minimum, case.hook_load.maximum) == (400e3, 500e3)
    case = load_io(path, hook_load_defaults=lambda c: (500e3, 800e3))  # f_c,cr > W: w_1 = 0
    assert (case.hook_load.minimum, case.hook_load.maximum) == (0.0, 500e3)


def test_the_io_loader_without_the_model_refuses_a_missing_bound(tmp_path):
    with pytest.raises(CaseError) as err:
        load_io(_case(tmp_path, ""))
    for bound in ("minimum", "maximum"):
        assert f"hook_load.{bound}: got nothing (missing field), expected a force" in str(err.value)
    assert "this loader does not compute it from the model (drillopt.load_case" in str(err.value)


def test_the_defaults_are_computed_on_the_refined_mesh(tmp_path):
    case = do.load_case(_case(tmp_path, ""), refine=2)
    assert case.n_elements == 112
    s = summarize(build_model(case))
    assert case.hook_load.maximum == s.weight_n
    assert case.hook_load.minimum == s.weight_n - s.critical_bit_force_n


def test_a_saved_case_keeps_its_support_and_where_it_comes_from(tmp_path):
    case = do.load_case(_case(tmp_path, ""))
    data = case_to_dict(case)
    assert data["hook_load"]["from_model"] == "both"
    again = load_io(data)  # no model needed: the values are written
    assert again == case and again.hook_load.from_model == ("minimum", "maximum")
    seed = do.load_case("ritto2009")
    assert case_to_dict(seed)["hook_load"] == {"minimum": "408000.0 N", "maximum": "1078000.0 N"}
    assert seed.hook_load.from_model == ()
