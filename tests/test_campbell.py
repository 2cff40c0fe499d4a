"""The Campbell diagram (drillopt.lateral; docs/lateral.md).

- a uniform simply supported spinning shaft, through the ``campbell`` path, against its closed
  forms: Rayleigh (Euler-Bernoulli elements with rotary inertia) and Timoshenko, forward and
  backward whirl, with tolerances from the mesh's error at rest;
- at 0 rpm the frequencies are those of ``compute_modes`` (the seed's modes, top free); the
  held top's torsional frequencies interlace the free top's;
- forward whirl above backward, and the spin moves them apart from the frequency at rest;
- the gyroscopic matrix equals the Jacobian of the full nonlinear kinetic force at a rigid spin;
- the JSON has the issue's keys; crossings are found where a line crosses a known curve;
- the command line; the API verb ``drillopt.campbell`` gives the command line's JSON and names
  the argument of a bad input;
- the unbalance response of the reduced model (``drillopt.simulate``) peaks at the diagram's 1x
  crossing.
"""

from __future__ import annotations

import dataclasses
import json
import math
import pickle

import casadi as ca
import numpy as np
import pytest

from drillopt.cli import main
from drillopt.fe.assembly import assemble
from drillopt.fe.mesh import DOF
from drillopt.fe.nonlinear import nonlinear_data, nonlinear_functions
from drillopt.io.casefile import load_case
from drillopt.lateral import campbell, crossings, spinning_string, track_curves
from drillopt.lateral.diagram import CampbellDiagram, CriticalSpeed
from drillopt.reduced.modes import RIGID_FREQUENCY_HZ, compute_modes, reduce
from drillopt.reduced.prestress import critical_bit_force
from tests.test_fe_analytic import seed_like_case, timoshenko_ss_frequency, tube_case

TYPES = ("axial", "torsional", "lateral")


@pytest.fixture(scope="module")
def seed():
    return load_case("ritto2009")


@pytest.fixture(scope="module")
def small():
    """The seed's pipe + collar string, 160 m and 18 elements: quick."""
    return seed_like_case()


def _whirl_curves(diagram, whirl):
    curves = diagram.curves()
    n = max(i for (t, w, i) in curves if t == "lateral" and w == whirl)
    return np.array([curves[("lateral", whirl, i)] for i in range(1, n + 1)])


# -- (a) spinning simply supported shaft ----------------------------------------------------
def rayleigh_whirl(k: float, spin: float, section, sign: int) -> float:
    """Whirl frequency (rad/s) of mode k = n pi / L of a simply supported Rayleigh shaft.

    With v + i w = R sin(k x) e^{i s t} the equations of docs/lateral.md section 1 give
    w^2 -+ Omega g_n w - w_n^2 = 0 with g_n = rho I_p k^2 / (rho A + rho I k^2) and
    w_n^2 = E I k^4 / (rho A + rho I k^2) (Lalanne and Ferraris 1998, ch. 4; Genta, Dynamics of
    Rotating Systems, 2005, section 4.2): ``sign`` +1 is the forward root, -1 the backward one.
    """
    mat = section.material
    rho, E = mat.density, mat.youngs_modulus
    a = rho * section.area + rho * section.inertia * k * k
    g = rho * section.polar_inertia * k * k / a
    wn2 = E * section.inertia * k**4 / a
    return (sign * g * spin + math.sqrt((g * spin) ** 2 + 4 * wn2)) / 2


def timoshenko_whirl(k: float, spin: float, section, sign: int) -> float:
    """Lower whirl root (rad/s) of a simply supported spinning Timoshenko shaft.

    With r = v + i w = R sin(k x) e^{i s t} and beta = theta_z - i theta_y = B cos(k x) e^{i s t}
    in rho A r'' = k_s G A (r_xx - beta_x) and rho I beta'' - i Omega rho I_p beta' =
    E I beta_xx + k_s G A (r_x - beta) (docs/lateral.md section 1 in complex form), the
    determinant is (k_s G A k^2 - rho A s^2)(E I k^2 + k_s G A - rho I s^2 + Omega rho I_p s)
    - (k_s G A k)^2 = 0; s > 0 is forward, s < 0 backward. Its root lies below the Rayleigh
    root (shear lowers it) and above 0, where the determinant is k_s G A E I k^4 > 0.
    """
    from scipy.optimize import brentq

    mat = section.material
    rho, E = mat.density, mat.youngs_modulus
    A, I, Ip = section.area, section.inertia, section.polar_inertia
    ksga = mat.shear_factor * mat.shear_modulus * A

    def det(w: float) -> float:
        s = sign * w
        return (ksga * k * k - rho * A * s * s) * (
            E * I * k * k + ksga - rho * I * s * s + spin * rho * Ip * s
        ) - (ksga * k) ** 2

    hi = rayleigh_whirl(k, spin, section, sign)
    return brentq(det, 1e-9 * hi, hi, xtol=1e-15 * hi, rtol=4 * np.finfo(float).eps)


SHAFT_ELEMENTS = 24


@pytest.mark.parametrize(
    ("shear", "length", "spin_ratio"),
    [(False, 2.0, 6.0), (False, 10.0, 20.0), (True, 10.0, 20.0)],
    ids=["rayleigh-stocky", "rayleigh-slender", "timoshenko-slender"],
)
def test_spinning_shaft_against_closed_form(shear, length, spin_ratio):
    """Tube 0.2 m / 0.1 m, simply supported (v = w = 0 at both ends: the FE model's lateral
    boundary conditions), no gravity, no fluid, no axial force, spinning at spin_ratio times its
    first frequency; modes 1-3, forward and backward.

    Tolerances from the mesh (24 elements, h = L / 24):

    - at rest, Euler-Bernoulli Hermite cubics with consistent mass overestimate the frequency by
      the leading term (k h)^4 / 1440 of their error (order 4; measured here within 1 %, checked
      within 5 %); the Timoshenko element on a slender tube (L / D = 50, the shear correction
      1e-3 of the frequency) overestimates by more (measured 4.2 times that term), below 1e-4;
    - spinning, each frequency carries the discretisation error of its mode shape at rest, which
      the spin barely changes: |error| <= 1.25 |error at rest| (measured at most 1.06). A relative
      error of 1e-3 in G would move the split (1.2e-2 to 9.7e-2 of the frequency) by 1e-5 to
      1e-4, 40 times more than that allows.

    The brief's form w^2 -+ Omega g_n w - w_n^2 = 0 is the Rayleigh root; on the Timoshenko tube
    it is off by 1e-5 to 2e-4 (the shear in the gyroscopic coupling), so the Timoshenko
    determinant is the reference there.
    """
    case = dataclasses.replace(tube_case(length, elements=SHAFT_ELEMENTS), gravity=0.0)
    sec = case.sections[0]
    mat = sec.material
    w1 = (math.pi / length) ** 2 * math.sqrt(
        mat.youngs_modulus * sec.inertia / (mat.density * sec.area)
    )
    spin = spin_ratio * w1
    rpm = spin * 60 / (2 * math.pi)
    f_top = 1.2 * rayleigh_whirl(3 * math.pi / length, spin, sec, 1) / (2 * math.pi)
    d = campbell(case, [0.0, rpm], orders=(1,), max_frequency_hz=f_top, shear=shear)
    curves = d.curves()
    h = length / SHAFT_ELEMENTS
    for n in (1, 2, 3):
        k = n * math.pi / length
        if shear:
            rest = timoshenko_ss_frequency(n, length, sec)
            fwd = timoshenko_whirl(k, spin, sec, 1) / (2 * math.pi)
            bwd = timoshenko_whirl(k, spin, sec, -1) / (2 * math.pi)
        else:
            rest = rayleigh_whirl(k, 0.0, sec, 1) / (2 * math.pi)
            fwd = rayleigh_whirl(k, spin, sec, 1) / (2 * math.pi)
            bwd = rayleigh_whirl(k, spin, sec, -1) / (2 * math.pi)
        assert fwd / bwd - 1 > 1e-2  # a visible split
        for whirl in ("forward", "backward"):
            assert curves[("lateral", whirl, n)][0] == pytest.approx(
                curves[("lateral", "forward", n)][0], rel=1e-12
            )
        e_rest = curves[("lateral", "forward", n)][0] / rest - 1
        leading = (k * h) ** 4 / 1440
        if shear:
            assert 0 < e_rest < 1e-4
        else:
            assert e_rest == pytest.approx(leading, rel=0.05)
        e_fwd = curves[("lateral", "forward", n)][1] / fwd - 1
        e_bwd = curves[("lateral", "backward", n)][1] / bwd - 1
        assert abs(e_fwd) <= 1.25 * e_rest
        assert abs(e_bwd) <= 1.25 * e_rest


@pytest.mark.parametrize("shear", [False, True], ids=["euler-bernoulli", "timoshenko"])
def test_shaft_mode_n_couples_only_with_itself(shear):
    """On the shaft's modes at rest (sine shapes of the uniform simply supported mesh), the
    gyroscopic matrix couples each of the first ten pairs (mode n in the two planes) only with
    itself: the entries between different n are round-off (1e-10 of the largest; measured
    4e-13). The mesh's upper branch of modes (rotation-dominated, above 2 kHz here) shares
    wavenumbers with them and is coupled, as the second spectrum of a Timoshenko beam is; the
    closed form of the test above has one branch, and that coupling moves the first three modes
    by far less than their mesh error."""
    case = dataclasses.replace(tube_case(10.0, elements=SHAFT_ELEMENTS), gravity=0.0)
    string = spinning_string(assemble(case, shear=shear), 0.0)
    G = string.gyroscopic[:20, :20]
    pair = np.arange(20) // 2
    off = pair[:, None] != pair[None, :]
    assert np.all(np.abs(G[~off]).reshape(10, 4).max(axis=1) > 1e-3 * np.abs(G).max())
    assert np.abs(G[off]).max() <= 1e-10 * np.abs(G).max()


# -- (b) at rest: the modal analysis ------------------------------------------------------------
def test_at_rest_equals_the_modal_analysis(seed):
    """At 0 rpm with the top's torsion free, the Campbell frequencies are those of
    ``compute_modes`` (the seed's modes, same boundary conditions), type by type, to round-off;
    at 250 rpm the axial and torsional ones are unchanged (G does not reach them)."""
    f_max = 10.0
    d = campbell(seed, [0.0, 250.0], top="free", max_frequency_hz=f_max)
    fe = assemble(seed)
    ref = compute_modes(fe)
    keep = (ref.frequencies_hz >= RIGID_FREQUENCY_HZ) & (ref.frequencies_hz <= f_max)
    for kind in ("axial", "torsional", "lateral"):
        want = np.sort(
            [
                f
                for f, t, k in zip(ref.frequencies_hz, ref.types, keep, strict=True)
                if k and t == kind
            ]
        )
        got = np.sort([m.frequency_hz for m in d.modes[0] if m.type == kind])
        assert got.size == want.size > 0
        np.testing.assert_allclose(got, want, rtol=1e-10, atol=0)
        assert [m.frequency_hz for m in d.at_rest["free"] if m.type == kind] == list(got)
        if kind != "lateral":
            spun = [m.frequency_hz for m in d.modes[1] if m.type == kind]
            assert spun == [m.frequency_hz for m in d.modes[0] if m.type == kind]


def test_held_top_interlaces_free_top(seed):
    """Holding the top's torsion is one constraint on the torsional DOFs: by Cauchy's interlacing
    theorem the held frequencies lie between consecutive free ones (the free string's rigid
    rotation, 0 Hz, first). The first is docs/model.md section 7's 0.2315 Hz; the axial ones do
    not change (the top is free axially in both)."""
    d = campbell(seed, [0.0], max_frequency_hz=12.0)
    held = {t: [m.frequency_hz for m in d.at_rest["held"] if m.type == t] for t in TYPES}
    free = {t: [m.frequency_hz for m in d.at_rest["free"] if m.type == t] for t in TYPES}
    assert held["axial"] == free["axial"]
    assert held["lateral"] == free["lateral"]
    lower = [0.0, *free["torsional"]]
    n = min(len(held["torsional"]), len(free["torsional"]))
    assert n >= 8
    for j in range(n):
        assert lower[j] < held["torsional"][j] < lower[j + 1]
    assert held["torsional"][0] == pytest.approx(0.2315, abs=5e-5)
    assert [m.frequency_hz for m in d.modes[0]] == [m.frequency_hz for m in d.at_rest["held"]]


# -- (c) forward above backward ---------------------------------------------------------------
@pytest.mark.parametrize("case_name", ["seed", "small"])
def test_forward_above_backward(case_name, request):
    """For every pair at Omega > 0: backward < at rest < forward. In complex form the gyroscopic
    term is +-s Omega rho I_p int |beta|^2 dx, positive semi-definite, so it raises the k-th
    forward root and lowers the k-th backward one (docs/lateral.md section 3). The seed's split
    is small (5e-7 to 1e-3 of the frequency at 100-250 rpm) but far above the solver's round-off
    (1e-13 of the lowest frequency)."""
    case = request.getfixturevalue(case_name)
    d = campbell(case, [0.0, 100.0, 250.0], max_frequency_hz=12.0)
    fw, bw = _whirl_curves(d, "forward"), _whirl_curves(d, "backward")
    assert fw.shape == bw.shape and fw.shape[0] >= 20
    for j in (1, 2):
        ok = ~np.isnan(fw[:, j]) & ~np.isnan(bw[:, j])
        assert ok.sum() >= 20
        assert np.all(fw[ok, j] > bw[ok, j])
        assert np.all(fw[ok, j] > fw[ok, 0])
        assert np.all(bw[ok, j] < bw[ok, 0])
    # the split grows with the spin
    both = ~np.isnan(fw[:, 2]) & ~np.isnan(bw[:, 2])
    assert np.all((fw[both, 2] - bw[both, 2]) > (fw[both, 1] - bw[both, 1]))


# -- (d) the gyroscopic matrix against the full nonlinear kinetic force -------------------------
def test_gyroscopic_matrix_is_the_jacobian_of_f_ke_at_a_rigid_spin(seed):
    """On the seed's reduced basis, Omega phi^T G phi = -d f_ke / d v at the rigid spin
    (theta_x = alpha, theta_x' = Omega; docs/model.md section 2, consistent kinematics), to
    round-off, at two spin angles and two speeds. The strain force has no velocity dependence,
    so d (f_se + f_ke) / d v is that of f_ke."""
    fe = assemble(seed)
    red = reduce(fe)
    phi = red.phi
    n = red.n_modes
    G = phi.T @ (fe.gyroscopic() @ phi)
    assert np.abs(G + G.T).max() <= 1e-14 * np.abs(G).max()
    fun = nonlinear_functions(nonlinear_data(seed, phi))
    q, v, a = ca.SX.sym("q", n), ca.SX.sym("v", n), ca.SX.sym("a", n)
    jac = ca.Function("jv", [q, v, a], [ca.jacobian(fun.forces(q, v, a), v)])
    rt = next(
        i
        for i, (t, d) in enumerate(zip(red.types, red.directions, strict=True))
        if t == "rigid" and d == "torsional"
    )
    for alpha, spin in ((0.0, 10.5), (1.3, 26.2)):
        q0, v0 = np.zeros(n), np.zeros(n)
        q0[rt] = alpha / phi[DOF.TX, rt]
        v0[rt] = spin / phi[DOF.TX, rt]
        Jv = np.array(jac(q0, v0, np.zeros(n)))
        scale = np.abs(Jv).max()
        assert scale > 1e-6
        assert np.abs(-Jv - spin * G).max() <= 1e-10 * scale


def test_gyroscopic_matrix_couples_the_two_bending_planes_only(small):
    """G comes from the tilt fields theta_y (x-z plane: w, theta_y) and theta_z (x-y plane: v,
    theta_z; the interdependent interpolation makes the tilts depend on v, w too): its entries
    join a DOF of one plane with a DOF of the other, never an axial or torsional DOF, and it is
    exactly skew."""
    fe = assemble(small)
    G = fe.gyroscopic().tocoo()
    comps = {(int(r) % 6, int(c) % 6) for r, c, x in zip(G.row, G.col, G.data, strict=True) if x}
    xy, xz = {DOF.V, DOF.TZ}, {DOF.W, DOF.TY}
    across = {(a, b) for a in xy for b in xz} | {(b, a) for a in xy for b in xz}
    assert (DOF.TY, DOF.TZ) in comps
    assert comps <= across
    dense = G.toarray()
    assert np.abs(dense + dense.T).max() == 0.0


# -- (e) the JSON -------------------------------------------------------------------------------
def test_json_has_the_issue_keys(small):
    d = campbell(small, [0.0, 60.0, 120.0], orders=(1, 3))
    out = json.loads(json.dumps(d.to_dict()))
    assert set(out) == {"rpm", "modes", "critical_speeds", "at_rest"}
    assert out["rpm"] == [0.0, 60.0, 120.0]
    assert len(out["modes"]) == 3
    for row in out["modes"]:
        assert row and all(set(m) == {"frequency_hz", "type", "whirl"} for m in row)
        assert [m["frequency_hz"] for m in row] == sorted(m["frequency_hz"] for m in row)
        for m in row:
            assert m["type"] in TYPES
            assert (m["whirl"] in ("forward", "backward")) == (m["type"] == "lateral")
            assert m["frequency_hz"] <= d.max_frequency_hz
    assert out["critical_speeds"]
    for c in out["critical_speeds"]:
        assert set(c) == {"rpm", "order", "mode"}
        assert set(c["mode"]) == {"type", "whirl", "index"}
        assert c["order"] in (1, 3) and 0 <= c["rpm"] <= 120
    assert set(out["at_rest"]) == {"held", "free"}
    assert out["at_rest"]["held"] == out["modes"][0]
    assert pickle.loads(pickle.dumps(d)) == d
    assert d.max_frequency_hz == pytest.approx(1.25 * 3 * 120 / 60)


# -- (f) crossings ------------------------------------------------------------------------------
def test_crossing_of_a_synthetic_line_and_curve():
    """A curve f = 2 + 0.01 rpm (Hz) meets the 1x line rpm / 60 at rpm = 2 / (1/60 - 0.01) = 300
    and the 3x line at 2 / (3/60 - 0.01) = 50, between grid speeds; linear interpolation is exact
    for a curve linear in rpm. A curve that stays above a line gives nothing; one that touches a
    line at a grid speed gives one crossing there."""
    rpm = np.linspace(0.0, 420.0, 8)  # 0, 60, ..., 420: neither 50 nor 300 is a grid speed
    curves = {
        ("lateral", "forward", 1): 2.0 + 0.01 * rpm,
        ("axial", None, 1): np.full(rpm.size, 100.0),  # above every line of the grid
        ("torsional", None, 1): np.full(rpm.size, 3.0),  # 1x at 180 rpm, a grid speed
    }
    got = crossings(rpm, curves, (1, 3))
    want = {
        (1, "lateral", "forward", 1): 300.0,
        (3, "lateral", "forward", 1): 50.0,
        (1, "torsional", None, 1): 180.0,
        (3, "torsional", None, 1): 60.0,
    }
    assert len(got) == len(want)
    for c in got:
        assert c.rpm == pytest.approx(want[(c.order, c.type, c.whirl, c.index)], rel=1e-12)
    assert [c.rpm for c in got] == sorted(c.rpm for c in got)
    # the curve leaving the range (NaN) gives no crossing on that interval
    gap = {("lateral", "forward", 1): np.where(rpm > 250, np.nan, 2.0 + 0.01 * rpm)}
    assert [c.order for c in crossings(rpm, gap, (1, 3))] == [3]


def test_critical_speed_of_a_constant_curve_in_a_diagram(small):
    """An axial or torsional curve is flat: its 1x crossing is at 60 f exactly, f its frequency."""
    d = campbell(small, np.linspace(0.0, 600.0, 13), orders=(1,), max_frequency_hz=30.0)
    tors = [m.frequency_hz for m in d.at_rest["held"] if m.type == "torsional"]
    assert 60 * tors[0] < 600
    hits = [c for c in d.critical_speeds if c.type == "torsional" and c.index == 1]
    assert len(hits) == 1 and hits[0].whirl is None
    assert hits[0].rpm == pytest.approx(60 * tors[0], rel=1e-12)
    assert hits[0] == CriticalSpeed(hits[0].rpm, 1, "torsional", None, 1)


def test_curves_are_ranked_within_type_and_whirl(small):
    d = campbell(small, [0.0, 200.0], orders=(1,), max_frequency_hz=20.0)
    curves = track_curves(d.modes)
    assert curves.keys() == d.curves().keys()
    for (t, w, i), f in curves.items():
        nxt = curves.get((t, w, i + 1))
        if nxt is not None:
            ok = ~np.isnan(f) & ~np.isnan(nxt)
            assert np.all(f[ok] <= nxt[ok])


# -- errors, plot, command line ---------------------------------------------------------------
def test_bad_arguments_are_clear_errors(small):
    with pytest.raises(ValueError, match="rpm: got .*increasing"):
        campbell(small, [10.0, 5.0])
    with pytest.raises(ValueError, match="rpm: got .*>= 0"):
        campbell(small, [-1.0, 5.0])
    with pytest.raises(ValueError, match="orders: got"):
        campbell(small, [0.0, 5.0], orders=(0,))
    with pytest.raises(ValueError, match="orders: got"):
        campbell(small, [0.0, 5.0], orders=(1, 1))
    with pytest.raises(ValueError, match="top: got 'loose'"):
        campbell(small, [0.0, 5.0], top="loose")
    with pytest.raises(ValueError, match="max_frequency_hz: required"):
        campbell(small, [0.0])


def test_buckled_setpoint_names_the_critical_bit_force(small):
    fe = assemble(small)
    f_cr = critical_bit_force(fe, fe.fluid())
    with pytest.raises(ValueError, match=r"critical bit force") as err:
        campbell(small, [0.0, 100.0], bit_force=1.01 * f_cr)
    assert f"{f_cr:.6g}" in str(err.value)
    campbell(small, [0.0, 100.0], bit_force=0.99 * f_cr)  # just below: solved


def test_plot_writes_a_png(small, tmp_path):
    d = campbell(small, np.linspace(0.0, 300.0, 7), orders=(1, 3))
    png = tmp_path / "campbell.png"
    d.plot(png)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert png.stat().st_size > 20_000


def test_cli_json_and_plot(tmp_path, capsys):
    png = tmp_path / "c.png"
    code = main(["campbell", "--rpm", "20:250:3", "--orders", "1,3", "--json", "--plot", str(png)])
    assert code == 0
    out = json.loads(capsys.readouterr().out)
    assert out["rpm"] == [20.0, 135.0, 250.0]
    assert {c["order"] for c in out["critical_speeds"]} == {1, 3}
    assert all(20 <= c["rpm"] <= 250 for c in out["critical_speeds"])
    assert png.stat().st_size > 20_000


def test_cli_text_and_errors(capsys):
    assert main(["campbell", "--rpm", "0:120:3", "--top", "free"]) == 0
    text = capsys.readouterr().out
    assert "top torsion free" in text and "critical speeds" in text and "0.665" in text
    assert main(["campbell", "--orders", "1,x"]) == 2
    assert "--orders: got '1,x'" in capsys.readouterr().err
    assert main(["campbell", "--rpm", "100:20:5"]) == 2
    assert "--rpm: got '100:20:5'" in capsys.readouterr().err
    assert main(["campbell", "--rpm=-5:20:5"]) == 2
    assert "--rpm" in capsys.readouterr().err
    # the setpoint is checked as the other verbs check it (the seed's f_c,cr is 103.19 kN)
    assert main(["campbell", "--wob", "110 kN"]) == 2
    err = capsys.readouterr().err
    assert "--wob: got '110 kN'" in err and "f_c,cr = 103.1" in err


def test_cli_setpoint(capsys):
    assert main(["campbell", "--rpm", "0:60:2", "--hook-load", "900 kN", "--json"]) == 0
    below = json.loads(capsys.readouterr().out)
    assert main(["campbell", "--rpm", "0:60:2", "--json"]) == 0
    seed = json.loads(capsys.readouterr().out)
    # less bit force (85.4 kN against 100 kN): less compression, a stiffer collar mode
    f_below = below["at_rest"]["held"][0]["frequency_hz"]
    f_seed = seed["at_rest"]["held"][0]["frequency_hz"]
    assert f_below > 1.5 * f_seed


# -- the API verb -------------------------------------------------------------------------------
def test_api_equals_the_command_line(small, tmp_path, capsys):
    """``drillopt.campbell`` and ``drillopt campbell --json`` run the same function: the same
    numbers, key for key (the small string saved as a case file); ``--units field`` gives the
    same JSON (rpm and Hz in both systems) and its text prints the setpoint in field units."""
    import drillopt as do
    from drillopt.io.casefile import save_case

    path = tmp_path / "small.toml"
    save_case(small, path)
    d = do.campbell(path, rpm="20:250:3", orders="1,3", wob="15 kN")
    assert isinstance(d, CampbellDiagram)
    api = json.loads(json.dumps(d.to_dict()))
    argv = ["campbell", str(path), "--rpm", "20:250:3", "--orders", "1,3", "--wob", "15 kN"]
    assert main([*argv, "--json"]) == 0
    cli = json.loads(capsys.readouterr().out)
    assert cli == api
    assert set(api) >= {"rpm", "modes", "critical_speeds"} and api["critical_speeds"]
    assert api["rpm"] == [20.0, 135.0, 250.0] and d.bit_force_n == 15e3
    assert main([*argv, "--json", "--units", "field"]) == 0
    assert json.loads(capsys.readouterr().out) == api
    # a sequence of speeds and orders, and the units the other verbs read, give the same
    same = do.campbell(do.load_case(path), rpm=["20 rpm", 135, 250], orders=[1, 3], wob=15e3)
    assert same == d
    assert main([*argv, "--units", "field"]) == 0
    text = capsys.readouterr().out
    assert "bit force 3.372 klbf, inlet velocity 4.92 ft/s" in text
    assert main(argv) == 0
    assert "bit force 15 kN, inlet velocity 1.5 m/s" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"rpm": "-5:20:5"}, r"^rpm: got '-5\.0', expected a rotary speed >= 0"),
        ({"rpm": [-1.0, 5.0]}, r"^rpm: got -1\.0, expected a rotary speed >= 0"),
        ({"rpm": []}, r"^rpm: got an empty list, expected at least one value"),
        ({"rpm": "0:100:0"}, r"^rpm: got '0:100:0', expected the number of values N .* >= 1"),
        ({"rpm": [10, 5]}, r"^rpm: got \[10, 5\], expected increasing values"),
        ({"orders": 0}, r"^orders: got 0, expected distinct integers >= 1"),
        ({"orders": (1, 1)}, r"^orders: got \(1, 1\), expected distinct integers >= 1"),
        ({"orders": "1,x"}, r"^orders: got '1,x', expected distinct integers >= 1"),
        ({"top": "loose"}, r"^top: got 'loose', expected one of 'held', 'free'"),
        ({"max_frequency": -1}, r"^max_frequency: got -1, expected a frequency > 0 in Hz"),
        ({"rpm": 0}, r"^max_frequency: required when every rotary speed \(rpm\) is 0 rpm"),
        ({"wob": "110 kN"}, r"^wob: got '110 kN', expected a bit force below .* f_c,cr = 103\.1"),
        ({"flow": 3}, r"^flow: got 3, expected a flow rate .* a unit is required"),
        ({"case": "nope"}, r"case: got 'nope', expected a path to an existing case file"),
    ],
)
def test_api_refuses_bad_input_naming_the_argument(kwargs, message):
    """Every input is checked before anything is solved, as the other verbs check theirs: a
    ValueError naming the argument, the value and what was expected."""
    import drillopt as do

    with pytest.raises(ValueError, match=message):
        do.campbell(**kwargs)


# -- the unbalance response peaks at the crossing -----------------------------------------------
#: the run of each rotary speed (s): the frequency resolution of its response is 1 / T Hz, so
#: 60 / T rpm on the 1x line
RESPONSE_T_END = 10.0


def unbalanced_collar():
    """A 15 m drill collar alone (16 elements), 10 kN on the bit, a 0.1 mm mass eccentricity,
    the seed's damping and bit-rock law; a borehole 20 m wide so that the string never touches
    it (the linear lateral response, no contact). Its first lateral pair is at 2.18 Hz, 131 rpm
    on the 1x line, and the second at 8.7 Hz, 522 rpm: one critical speed in the scan below."""
    from drillopt.io.case import Basis, Excitation, Section
    from tests.test_fe_analytic import STEEL, build_case

    collar = Section("drill collar", 15.0, 0.2286, 0.0762, 16, STEEL)
    case = build_case((collar,), borehole_diameter=20.0, bit_force=10e3)
    return dataclasses.replace(
        case,
        excitation=Excitation(eccentricity=1e-4),
        basis=Basis(axial=4, torsional=4, lateral=4, rigid=2),
    )


def test_unbalance_response_peaks_at_the_campbell_crossing():
    """The reduced model's response to the collar's unbalance (``drillopt.simulate``, the linear
    forces, 10 s from the rigid spin) over 95-167 rpm every 6 rpm peaks where the Campbell
    diagram puts the 1x crossing of the first lateral mode (forward whirl: the unbalance force
    turns with the spin), within the runs' frequency resolution (1 / T Hz, 6 rpm). Measured:
    crossing 131.08 rpm; the largest lateral displacement 7.4 mm at 131 rpm against 0.36 mm at
    101 rpm and 0.95 mm at 155 rpm (a 3 rpm scan: 4.5 mm at 128, 5.0 mm at 134)."""
    import drillopt as do

    case = unbalanced_collar()
    d = do.campbell(case, rpm="0:300:7", orders=1, max_frequency=5)
    lateral = [c for c in d.critical_speeds if c.type == "lateral" and c.whirl == "forward"]
    assert len(lateral) == 1 and lateral[0].index == 1
    crossing = lateral[0].rpm
    assert 100 < crossing < 160
    rpm = np.arange(95.0, 168.0, 6.0)
    amp = np.array(
        [
            do.simulate(
                case, rpm=r, t_end=RESPONSE_T_END, nonlinear=False, compile=False
            ).metrics()["max_lateral_displacement_m"]
            for r in rpm
        ]
    )
    peak = int(np.argmax(amp))
    assert abs(rpm[peak] - crossing) <= 60.0 / RESPONSE_T_END
    away = np.abs(rpm - crossing) >= 0.15 * crossing
    assert away.sum() >= 4
    assert amp[peak] > 4.0 * amp[away].max()
    # it rises to the peak and falls after it
    assert np.all(np.diff(amp[: peak + 1]) > 0) and np.all(np.diff(amp[peak:]) < 0)
