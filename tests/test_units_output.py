"""The units of the verbs' reports: one key per quantity, SI with the unit in the key, and
``--units field`` from one conversion table (:mod:`drillopt.io.reportunits`).

- the table: each key suffix spells its unit, each field unit has its SI unit's dimension, the
  conversions against the units' definitions (lbf, ft, US gallon, psi, hp), the longest or most
  specific suffix first (a torque ``_n_m`` is not a length ``_m``, a ROP is ft/h not ft/s);
- :func:`convert_report` and :func:`one_key_per_quantity` on made-up reports: renames, values,
  nesting, nothing else touched, the input left as it was, idempotence;
- every verb's JSON (modes, simulate, montecarlo and map from short runs; optimize and compare
  from the stored plain data of real runs, ``tests/data/optimiser_reports.json``, fed through
  the verbs with the solver replaced; ``python tests/test_units_output.py`` writes it again):
  no two keys hold the same quantity, every number has a unit in its key or is in the list of
  plain numbers below, ``--units field`` equals the SI report converted, and converted back
  equals the SI report to round-off;
- the texts of ``--units field`` print field units only, and every verb takes ``--units``
  (``campbell``'s JSON, rpm and Hz, is the same in both; tests/test_campbell.py).
"""

from __future__ import annotations

import copy
import io
import itertools
import json
import math
import re
from contextlib import redirect_stderr, redirect_stdout
from numbers import Real
from pathlib import Path

import pytest

from drillopt.cli import main
from drillopt.io.reportunits import (
    REPORT_UNITS,
    UNIT_SYSTEMS,
    TextUnits,
    convert_report,
    one_key_per_quantity,
    report_in_units,
    report_key,
    report_unit,
)
from drillopt.io.units import UnitError, to_unit, ureg

ROOT = Path(__file__).resolve().parents[1]
#: the plain data of a real ``optimize`` and ``compare`` (:func:`make_optimiser_reports`)
OPTIMISER_REPORTS = ROOT / "tests" / "data" / "optimiser_reports.json"

#: the verbs' numbers that are plain numbers (counts, ratios, probabilities, fractions, the
#: solvers' diagnostics), and the moments of a plain metric (Monte Carlo ``metrics``)
PLAIN = {
    "actual", "best_feasible_objective", "bound", "buckling_level", "completed", "expectation",
    "failed", "gradient_simulations", "grid_shape", "hole_cleaning_margin",
    "hole_cleaning_worst_margin", "index", "iteration", "iterations", "max",
    "max_cuttings_concentration", "max_dispersion", "max_iterations", "max_severity",
    "max_violation", "max_wob_over_critical", "mean", "mean_cuttings_concentration",
    "mean_dispersion", "mean_iterations", "mean_severity", "measure", "merit", "min", "mu",
    "n_dofs", "n_elements", "n_modes", "negative_rop_fraction", "not_run", "objective", "order",
    "p_buckling", "p_stick_slip", "p_top_drive_power", "p_top_drive_torque", "predicted",
    "probability_over_max", "rho", "runs", "s",
    "samples", "samples_completed", "samples_failed", "seed", "severity_samples", "shape",
    "simulations", "slice_buckling_measure", "slice_shape", "slice_stick_slip_measure",
    "standard_error", "std", "step", "steps", "stick_slip_level", "stick_slip_severity",
    "stick_time_fraction", "stored", "trial_max_violation", "trial_objective", "trust_region",
    "unconverged_steps",
    # Miner's damage per hour of drilling (the lateral issue names the key): a fraction of the
    # life per hour, the same in both unit systems
    "fatigue_damage_per_hour",
}  # fmt: skip
#: the map's expectations of plain metrics
PLAIN |= {f"expected_{m}" for m in PLAIN}
PLAIN |= {"expected_max_wob_over_critical", "expected_iterations"}
#: the optimiser's decision vectors (f_c N, U_in m/s, Omega rad/s, then the free gains) and the
#: grid's spacing along them: several units in one list, written in SI in both unit systems
MIXED = {"z", "best_feasible_z", "optimum_z", "grid_resolution"}

#: units a key must not end in in the SI report (a quantity for people beside its SI key)
NOT_SI = re.compile(
    r"(_kn|_mn|_klbf|_lbf|_kip|_m_per_h|_ft_per_h|_gpm|_l_per_min|_kpa|_mpa|_psi|_bar|_rpm|"
    r"_kw|_hp|_mm|_in|_ft|_kn_m|_kft_lbf)$|^(rpm|gpm)$"
)
#: the names a quantity also went by (a test of its own: not the implementation's list)
ALIASES = {"wob": "bit_force", "rpm": "rotary_speed", "flow": "flow_rate", "rop": "mean_rop"}
#: units people give a quantity in, per SI unit of the table: a number that is an SI value in
#: one of them is a repeat of it
PEOPLE_UNITS = {
    "N": ("kN", "MN", "lbf", "klbf", "kip", "tonf", "tf"),
    "m/s": ("m/h", "ft/h", "ft/s", "ft/min"),
    "m^3/s": ("L/min", "L/s", "gpm", "m^3/h"),
    "rad/s": ("rpm", "rev/s"),
    "Pa": ("kPa", "MPa", "bar", "psi"),
    "N*m": ("kN*m", "ft*lbf", "kft*lbf"),
    "W": ("kW", "hp"),
    "m": ("mm", "cm", "in", "ft"),
}
#: what the clock and the paths give (different in two runs of the same command)
VOLATILE = re.compile(r"(^|_)(wall|build|compile|compute)_time_s$|^(out|plot|plots|store)$")


def _spelled(unit: str) -> str:
    """The key suffix that spells a unit: ``"N*m*s/rad"`` -> ``"_n_m_s_per_rad"``."""
    return "_" + unit.lower().replace("^", "").replace("*", "_").replace("/", "_per_")


# ------------------------------------------------------------------------------------------------
# 1. the table
# ------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("row", REPORT_UNITS, ids=lambda r: r.quantity)
def test_each_suffix_spells_its_unit_and_both_units_have_one_dimension(row):
    assert row.si_suffix == _spelled(row.si_unit)
    assert row.field_suffix == _spelled(row.field_unit)
    si = ureg.parse_units(row.si_unit).dimensionality
    assert ureg.parse_units(row.field_unit).dimensionality == si
    assert ureg.parse_units(row.si_text_unit).dimensionality == si
    # SI base units only in the SI JSON: a factor of 1 to the unit's SI base
    assert ureg.Quantity(1.0, row.si_unit).to_base_units().magnitude == pytest.approx(1.0)


def test_the_field_conversions_against_the_units_definitions():
    lbf, ft, gal, inch = 4.4482216152605, 0.3048, 3.785411784e-3, 0.0254
    cases = [
        ("bit_force_n", 1e5, "bit_force_klbf", 1e5 / lbf / 1e3),
        ("mean_rop_m_per_s", 0.01, "mean_rop_ft_per_h", 0.01 / ft * 3600),
        ("inlet_velocity_m_per_s", 1.5, "inlet_velocity_ft_per_s", 1.5 / ft),
        ("rotary_speed_rad_per_s", 4 * math.pi, "rotary_speed_rpm", 120.0),
        ("flow_rate_m3_per_s", 0.03, "flow_rate_gpm", 0.03 / gal * 60),
        ("pump_pressure_pa", 1e7, "pump_pressure_psi", 1e7 / (lbf / inch**2)),
        ("max_top_drive_torque_n_m", 3e4, "max_top_drive_torque_kft_lbf", 3e4 / (lbf * ft) / 1e3),
        ("rated_power_w", 597e3, "rated_power_hp", 597e3 / (550 * lbf * ft)),
        ("max_lateral_displacement_m", 0.1, "max_lateral_displacement_ft", 0.1 / ft),
        ("inertia_kg_m2", 480.0, "inertia_lb_ft2", 480.0 / (0.45359237 * ft**2)),
        ("k_p_n_m_s_per_rad", 500.0, "k_p_kft_lbf_s_per_rad", 500.0 / (lbf * ft) / 1e3),
        ("k_i_n_m_per_rad", 50.0, "k_i_kft_lbf_per_rad", 50.0 / (lbf * ft) / 1e3),
        ("frequency_hz", 1.2, "frequency_hz", 1.2),
        ("dt_s", 0.002, "dt_s", 0.002),
    ]
    for key, value, field_key, expected in cases:
        out = convert_report({key: value}, "field")
        assert list(out) == [field_key]
        assert out[field_key] == pytest.approx(expected, rel=1e-12), key
        assert report_key(key, "field") == field_key
        assert report_key(field_key, "si") == key


def test_the_most_specific_suffix_wins():
    assert report_unit("max_top_drive_torque_n_m").quantity == "torque"  # not a length _m
    assert report_unit("k_p_n_m_s_per_rad").quantity.startswith("torsional damping")
    assert report_unit("k_i_n_m_per_rad").quantity.startswith("torsional stiffness")
    assert report_unit("inertia_kg_m2").quantity == "mass moment of inertia"
    # a rate of penetration is a velocity that field units give per hour
    for key in ("mean_rop_m_per_s", "rop_samples_m_per_s", "slice_expected_rop_m_per_s"):
        assert report_unit(key).quantity == "rate of penetration", key
    assert report_unit("inlet_velocity_m_per_s").quantity == "velocity"
    assert report_unit("cropped_m_per_s").quantity == "velocity"  # a word, not a substring
    assert report_unit("window_s").quantity == "time"
    for key in ("n_elements", "samples", "s", "status", "rpm", "steps", "_n", "w1_from"):
        assert report_unit(key) is None, key


def test_unknown_unit_system_is_refused():
    with pytest.raises(UnitError, match="units: got 'imperial', expected one of si, field"):
        report_in_units({}, "imperial")
    with pytest.raises(UnitError, match="units: got 'SI'"):
        TextUnits("SI")


def test_text_units():
    si, field = TextUnits("si"), TextUnits("field")
    assert (si(1e5, "force"), si.unit("force")) == (pytest.approx(100.0), "kN")
    assert field(1e5, "force") == pytest.approx(22.480894309971, rel=1e-12)
    assert (field.unit("force"), field.unit("torque"), si.unit("torque")) == (
        "klbf", "kft lbf", "kN m"
    )  # fmt: skip
    assert si(1e-3, "rate of penetration") == pytest.approx(3.6)
    assert si(1e-3, "flow rate") == pytest.approx(60.0) and si.unit("flow rate") == "L/min"
    assert si(4 * math.pi, "angular speed") == pytest.approx(120.0)
    assert field(4 * math.pi, "angular speed") == pytest.approx(120.0)
    assert field(6894.757293168, "pressure") == pytest.approx(1.0, rel=1e-12)
    with pytest.raises(KeyError, match="quantity: got 'mass'"):
        si(1.0, "mass")


# ------------------------------------------------------------------------------------------------
# 2. the conversion of a report, and one key per quantity
# ------------------------------------------------------------------------------------------------

REPORT = {
    "case": "x",
    "n_elements": 56,
    "bit_force_n": 1e5,
    "hook_load_law": {"w1_n": 4e5, "w2_n": 1e6, "w1_from": "case"},
    "window_s": [0.0, 20.0],
    "metrics": {"mean_rop_m_per_s": {"mean": 3e-3, "std": 1e-4, "min": None}},
    "cells": [{"rotary_speed_rad_per_s": 10.0, "status": "ok", "p_stick_slip": 0.5}],
    "slice_expected_rop_m_per_s": [[1e-3, 2e-3], [3e-3, None]],
    "nonlinear_forces": True,
}


def test_convert_report_renames_and_converts_every_unit_and_nothing_else():
    before = copy.deepcopy(REPORT)
    out = convert_report(REPORT, "field")
    assert REPORT == before  # the input is not changed
    assert list(out) == [
        "case", "n_elements", "bit_force_klbf", "hook_load_law", "window_s", "metrics", "cells",
        "slice_expected_rop_ft_per_h", "nonlinear_forces",
    ]  # fmt: skip
    assert out["hook_load_law"]["w1_klbf"] == pytest.approx(4e5 / 4448.2216152605)
    assert out["hook_load_law"]["w1_from"] == "case" and out["nonlinear_forces"] is True
    assert out["window_s"] == [0.0, 20.0] and out["n_elements"] == 56
    rop = out["metrics"]["mean_rop_ft_per_h"]  # a metric's moments convert with its unit
    assert rop["mean"] == pytest.approx(3e-3 / 0.3048 * 3600) and rop["min"] is None
    assert rop["std"] == pytest.approx(1e-4 / 0.3048 * 3600)
    assert out["cells"][0] == {
        "rotary_speed_rpm": pytest.approx(10.0 * 30 / math.pi),
        "status": "ok",
        "p_stick_slip": 0.5,
    }
    assert out["slice_expected_rop_ft_per_h"][1] == [pytest.approx(3e-3 / 0.3048 * 3600), None]
    back = convert_report(out, "si")
    assert list(back) == list(REPORT)
    assert _close(back, REPORT)
    assert convert_report(REPORT, "si", "si") == REPORT


def test_one_key_per_quantity():
    data = {
        "wob_n": 1e5,
        "wob_kn": 100.0,
        "wob_klbf": 22.48,
        "rpm": 100.0,
        "rotary_speed_rad_per_s": 10.47,
        "flow_m3_per_s": 0.01,
        "flow_gpm": 158.5,
        "flow_l_per_min": 600.0,
        "expected_rop_m_per_s": 1e-3,
        "expected_rop_m_per_h": 3.6,
        "nested": [{"mean_rop_m_per_s": 1e-3, "mean_rop_m_per_h": 3.6}],
    }
    out = one_key_per_quantity(data)
    assert out == {
        "bit_force_n": 1e5,
        "rotary_speed_rad_per_s": 10.47,
        "flow_rate_m3_per_s": 0.01,
        "expected_rop_m_per_s": 1e-3,
        "nested": [{"mean_rop_m_per_s": 1e-3}],
    }
    assert one_key_per_quantity(out) == out
    # a key for people stays where it is the only one of its quantity
    assert one_key_per_quantity({"rpm": [0.0, 60.0]}) == {"rpm": [0.0, 60.0]}
    assert report_in_units(data, "field")["bit_force_klbf"] == pytest.approx(22.48089430997105)


# ------------------------------------------------------------------------------------------------
# 3. every verb's JSON
# ------------------------------------------------------------------------------------------------

SHORT = ["--t-end", "0.1", "--quiet", "--no-compile"]
COMMANDS = {
    "modes": ["modes"],
    "simulate": ["simulate", *SHORT, "--top-drive", "soft"],
    "montecarlo": [
        "montecarlo", *SHORT, "--samples", "2", "--sigma", "5 kN", "--executor", "serial",
    ],
    "map": [
        "map", "--wob", "80 kN:90 kN:2", "--rpm", "100", *SHORT, "--sigma", "5 kN", "--samples",
        "2", "--executor", "serial",
    ],
}  # fmt: skip


def _close(a: object, b: object, rel: float = 1e-12) -> bool:
    """The same structure, keys and non-float values, floats within ``rel``."""
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_close(a[k], b[k], rel) for k in a)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(_close(x, y, rel) for x, y in zip(a, b, strict=True))
    if isinstance(a, float) and isinstance(b, float):
        return a == pytest.approx(b, rel=rel, abs=0.0)
    return a == b and type(a) is type(b)


def _stable(obj: object) -> object:
    """A report without what the clock and the paths give."""
    if isinstance(obj, dict):
        return {k: _stable(v) for k, v in obj.items() if not VOLATILE.search(k)}
    if isinstance(obj, list):
        return [_stable(v) for v in obj]
    return obj


class _Solved:
    """What :func:`drillopt.optim.run.optimize` returns, from a stored ``to_dict``."""

    def __init__(self, data: dict) -> None:
        self.data = data
        self.success = data["success"]

    def to_dict(self) -> dict:
        return copy.deepcopy(self.data)


def _stored(name: str) -> dict:
    """The stored plain data of a real run (:data:`OPTIMISER_REPORTS`), with a wall time."""
    data = json.loads(OPTIMISER_REPORTS.read_text())[name]
    data["wall_time_s"] = 1.0
    return data


@pytest.fixture(scope="module")
def outputs(tmp_path_factory):
    """Every verb's JSON and text, in both unit systems: {verb: {units: (json, text)}}."""
    mp = pytest.MonkeyPatch()
    cache = tmp_path_factory.mktemp("codegen")
    mp.setenv("DRILLOPT_CACHE_DIR", str(cache))
    import drillopt.optim.run as run

    study = str(ROOT / "studies" / "robust_vs_nominal.toml")
    mp.setattr(run, "optimize", lambda *a, **k: (_Solved(_stored("optimize")), None))
    mp.setattr(run, "compare", lambda *a, **k: _stored("compare"))
    commands = {
        **COMMANDS,
        "optimize": ["optimize", study, "--quiet"],
        "compare": ["compare", study, "--quiet", "--no-grid"],
    }
    out: dict[str, dict[str, tuple[dict, str]]] = {}

    def run_verb(argv):  # stdout and stderr caught here: capsys is per test
        buf = io.StringIO()
        with redirect_stdout(buf), redirect_stderr(io.StringIO()) as err:
            code = main(argv)
        assert code in (0, 1), err.getvalue()
        return buf.getvalue()

    try:
        for verb, argv in commands.items():
            out[verb] = {}
            for units in UNIT_SYSTEMS:
                data = json.loads(run_verb([*argv, "--json", "--units", units]))
                out[verb][units] = (data, run_verb([*argv, "--units", units]))
    finally:
        mp.undo()
    return out


VERBS = [*COMMANDS, "optimize", "compare"]


def _dicts(obj: object, path: str = ""):
    """Every dict of a report, with where it is."""
    if isinstance(obj, dict):
        yield path, obj
        for k, v in obj.items():
            yield from _dicts(v, f"{path}/{k}")
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            yield from _dicts(v, f"{path}[{i}]")


def _numbers(value: object) -> bool:
    """A number, or a (nested) list holding numbers."""
    if isinstance(value, bool):
        return False
    if isinstance(value, Real):
        return True
    return isinstance(value, list) and any(_numbers(v) for v in value)


def _stem(key: str) -> str:
    """What a key names, without its unit, under one name."""
    row = report_unit(key)
    stem = key[: -len(row.si_suffix)] if row else re.sub(NOT_SI, "", key) or key
    return ALIASES.get(stem, stem)


@pytest.mark.parametrize("verb", VERBS)
def test_no_two_keys_hold_the_same_quantity(outputs, verb):
    data = outputs[verb]["si"][0]
    found = []
    for path, d in _dicts(data):
        found += [f"{path}/{k}: not SI" for k in d if NOT_SI.search(k) and _numbers(d[k])]
        unit_keys = [k for k in d if report_unit(k) or NOT_SI.search(k)]
        stems = [_stem(k) for k in unit_keys]
        found += [f"{path}: {s} twice" for s in {s for s in stems if stems.count(s) > 1}]
        found += [f"{path}: {r}" for r in _repeated_numbers(d)]
    assert not found, found


def _repeated_numbers(d: dict) -> list[str]:
    """Pairs of a number with an SI unit and a number without one that is the same value in a
    unit people give that quantity in (a repeat under a name that hides its unit)."""
    floats = {k: v for k, v in d.items() if isinstance(v, float) and v != 0.0}
    out = []
    for (ka, a), (kb, b) in itertools.permutations(floats.items(), 2):
        row = report_unit(ka)
        if row is None or report_unit(kb) is not None:
            continue
        for unit in PEOPLE_UNITS.get(row.si_unit, ()):
            if math.isclose(b, to_unit(a, row.si_unit, unit), rel_tol=1e-12):
                out.append(f"{kb} = {b!r} is {ka} = {a!r} in {unit}")
    return out


def test_the_duplicate_finder_finds_duplicates():
    bad = {"mean_rop_m_per_s": 1e-3, "rop_m_per_h": 3.6, "wob_n": 1e5, "bit_force_n": 1e5}
    stems = [_stem(k) for k in bad]
    assert stems.count("mean_rop") == 2 and stems.count("bit_force") == 2
    assert NOT_SI.search("rop_m_per_h") and NOT_SI.search("rpm") and NOT_SI.search("flow_gpm")
    assert not NOT_SI.search("mean_rop_m_per_s")
    hidden = {"bit_force_n": 1e5, "setpoint_force": 100.0, "speed": 120.0, "dt_s": 0.002}
    hidden |= {"rotary_speed_rad_per_s": 4 * math.pi, "count": 3.0}
    assert _repeated_numbers(hidden) == [
        "setpoint_force = 100.0 is bit_force_n = 100000.0 in kN",
        f"speed = 120.0 is rotary_speed_rad_per_s = {4 * math.pi!r} in rpm",
    ]


@pytest.mark.parametrize("verb", VERBS)
def test_every_number_has_a_unit_or_is_a_plain_number(outputs, verb):
    data = outputs[verb]["si"][0]
    missing = []
    for path, d in _dicts(data):
        if path.endswith(("/metrics/stick_slip_severity", "/metrics/stick_time_fraction")):
            continue  # a plain metric's moments
        for k, v in d.items():
            if _numbers(v) and report_unit(k) is None and k not in PLAIN | MIXED:
                missing.append(f"{path}/{k}")
    assert not missing, missing


@pytest.mark.parametrize("verb", VERBS)
def test_field_units_are_the_si_report_converted_and_convert_back(outputs, verb):
    si, field = (outputs[verb][u][0] for u in UNIT_SYSTEMS)
    if verb == "map":  # the list of metric names follows the cells' keys
        assert field["metrics"] == [report_key(m, "field") for m in si["metrics"]]
        si = {k: v for k, v in si.items() if k != "metrics"}
        field = {k: v for k, v in field.items() if k != "metrics"}
    assert _close(_stable(field), _stable(convert_report(si, "field")), rel=1e-15)
    assert _close(_stable(convert_report(field, "si")), _stable(si), rel=1e-14)
    # nothing left in an SI unit that has a field unit of its own
    for path, d in _dicts(field):
        for k in d:
            row = report_unit(k, "si")
            assert row is None or row.si_suffix == row.field_suffix, f"{path}/{k}"


FIELD_WORDS = {
    "modes": ["klbf", "rpm", "gpm", "ft/s", "psi"],
    "simulate": ["klbf", "ft/h", "rpm", "gpm", "kft lbf", "hp", "psi", r"\d in$"],
    "montecarlo": ["klbf", "ft/h", "rpm", "ft/s"],
    "map": ["klbf", "ft/h", "rpm", "gpm", "kft lbf", "psi"],
    "optimize": ["klbf", "ft/h", "rpm", "gpm"],
    "compare": ["klbf", "ft/h", "rpm", "gpm", "psi", "kft lbf"],
}
SI_WORDS = re.compile(r"\d (kN|m/h|L/min|MPa|kN m|kW|mm)\b|\((kN|m/h|L/min|MPa|kN m|kW)\)")


@pytest.mark.parametrize("verb", VERBS)
def test_texts_in_field_units(outputs, verb):
    si, field = (outputs[verb][u][1] for u in UNIT_SYSTEMS)
    for word in FIELD_WORDS[verb]:
        assert re.search(word, field, re.M), word
    assert not SI_WORDS.search(field), SI_WORDS.search(field)
    assert SI_WORDS.search(si)
    assert not re.search(r"\d (klbf|ft/h|gpm|psi|kft lbf|hp)\b", si)


@pytest.mark.parametrize("verb", [*VERBS[:4], "campbell", "optimize x.toml", "compare x.toml"])
def test_every_verb_takes_units(verb, capsys):
    with pytest.raises(SystemExit) as exc:
        main([*verb.split(), "--units", "imperial"])
    assert exc.value.code == 2
    assert "--units: invalid choice: 'imperial' (choose from" in capsys.readouterr().err


def make_optimiser_reports() -> dict:
    """What :data:`OPTIMISER_REPORTS` holds: the plain data of ``optimize`` (robust, SCP) and of
    ``compare`` (Ipopt, one worker) on the acceptance fingerprint's reduced study, as the library
    returns them (before a verb's report), timings left out."""
    import sys
    import tempfile

    sys.path.insert(0, str(ROOT / "tests"))
    import acceptance

    from drillopt.io.jsondata import json_clean
    from drillopt.optim.run import compare, optimize
    from drillopt.optim.studyfile import load_study

    with tempfile.TemporaryDirectory() as tmp:
        study = load_study(acceptance.small_study(Path(tmp)))
    res, _ = optimize(study, solver="scp")
    cmp = compare(study, workers=1)
    return _stable(json_clean({"optimize": res.to_dict(), "compare": cmp}))


if __name__ == "__main__":  # python tests/test_units_output.py: write OPTIMISER_REPORTS again
    OPTIMISER_REPORTS.write_text(json.dumps(make_optimiser_reports(), indent=1) + "\n")
    print(f"wrote {OPTIMISER_REPORTS}")
