"""The lane kernel (drillopt.dynamics.lanes, lanekernel): C with the batch innermost.

- every SX operation the emitter knows, on L lanes, against CasADi's virtual machine, NaN and
  infinities included (the selects, fmin / fmax, the truth values);
- the compiled lane kernel against the same kernel on CasADi's virtual machine: every series
  and metric the same bits (impacts with the unbalance, a controlled top drive; the seed run's
  lane kernel is every other test's default engine, against the stored references in
  test_acceptance.py);
  with the full nonlinear forces (slow tier) against CasADi's compiled code within 1e-13 (their
  MX wrapper is expanded to SX: the same operations regrouped);
- a column gets the same bits alone (1 lane) and in any block (4 or 8 lanes, padded).

The full basis (32 modes) is compiled once (5 columns on 8 lanes, soft top drive and impacts);
the other lane kernels are of the seed case on a basis of 6 modes (:data:`SMALL_BASIS`), which
compile in a third of the time with the same code paths.
"""

from __future__ import annotations

import dataclasses

import casadi as ca
import numpy as np
import pytest

from drillopt.dynamics.compile import compiled, find_compiler
from drillopt.dynamics.engine import LANES, Engine, auto_lanes
from drillopt.dynamics.lanekernel import lane_flags, lane_kernel_code
from drillopt.dynamics.lanes import lane_function, passes_through
from drillopt.dynamics.simulation import simulator
from drillopt.dynamics.system import DynamicsOptions
from drillopt.io.case import Basis
from drillopt.io.casefile import load_case
from drillopt.reduced.model import build_model

needs_cc = pytest.mark.skipif(find_compiler() is None, reason="no C compiler")

SERIES = (
    "rop",
    "bit_speed",
    "force_on_bit",
    "torque_on_bit",
    "top_drive_torque",
    "mse",
    "iterations",
    "converged",
    "max_lateral_displacement",
    "max_contact_force",
    "lateral_displacement",
    "contact_force",
    "state",
)


def _lanes_external(
    fun: ca.Function, lanes: int, shared: frozenset[int] = frozenset(), hoist: bool = True
) -> ca.Function:
    """``fun`` on ``lanes`` lanes as a compiled Function: inputs and outputs lanes x nnz (so
    that CasADi's column-major layout is the lane layout, nonzero k of lane l at k L + l); the
    ``shared`` inputs 1 x nnz (once for every lane)."""
    ins = [
        ca.MX.sym(f"i{i}", 1 if i in shared else lanes, fun.nnz_in(i)) for i in range(fun.n_in())
    ]
    outs = [ca.MX.zeros(lanes, fun.nnz_out(i)) for i in range(fun.n_out())]
    name = f"lanes_{fun.name()}_{lanes}_{'h' if hoist else 'n'}"
    sig = ca.Function(name, ins, outs)
    code = "\n".join(
        [
            "#include <math.h>",
            f"#define L {lanes}",
            lane_function(fun, "body", shared, hoist),
            '__attribute__((visibility("default")))',
            f"int {name}(const double** arg, double** res, long long* iw, double* w, int m)",
            "{ body(arg, res); return 0; }",
            *(
                f'__attribute__((visibility("default"))) {decl}'
                for decl in [
                    f"long long {name}_n_in(void) {{ return {fun.n_in()}; }}",
                    f"long long {name}_n_out(void) {{ return {fun.n_out()}; }}",
                ]
            ),
            *_sparsities(sig, name),
        ]
    )
    out = compiled(sig, find_compiler(), code, lane_flags(find_compiler()))
    assert out.backend == "compiled", out.reason
    return out.function


def _sparsities(sig: ca.Function, name: str) -> list[str]:
    lines = []
    for kind, count, sp in (
        ("in", sig.n_in(), sig.sparsity_in),
        ("out", sig.n_out(), sig.sparsity_out),
    ):
        for i in range(count):
            data = ", ".join(str(int(v)) for v in sp(i).compress())
            lines.append(f"static const long long sp_{kind}{i}[] = {{{data}}};")
        cases = " ".join(f"case {i}: return sp_{kind}{i};" for i in range(count))
        lines.append(
            f'__attribute__((visibility("default"))) const long long* {name}_sparsity_{kind}'
            f"(long long i) {{ switch (i) {{ {cases} default: return 0; }} }}"
        )
    return lines


@needs_cc
def test_every_operation_on_lanes_equals_casadi():
    """Each operation of the emitter on 8 lanes of awkward values (zeros of both signs,
    infinities, NaN, ties) against CasADi's virtual machine, bit for bit (NaN as NaN)."""
    x, y = ca.SX.sym("x"), ca.SX.sym("y")
    pos = ca.fabs(x) + 0.5  # inside the domains of log, sqrt, acosh
    unit = ca.tanh(x)  # inside (-1, 1): asin, acos, atanh
    exprs = [
        x + y, x - y, x * y, x / y, -x, ca.exp(unit), ca.log(pos), ca.power(pos, y),
        x**3, ca.sqrt(pos), x * x, 2 * x, ca.sin(unit), ca.cos(unit), ca.tan(unit),
        ca.asin(unit), ca.acos(unit), ca.atan(x), x < y, x <= y, x == y, x != y,
        ca.logic_not(x), ca.logic_and(x, y), ca.logic_or(x, y), ca.floor(x), ca.ceil(x),
        ca.fmod(x, y + 7.5), ca.fabs(x), ca.sign(x), ca.if_else(x, y, 0), ca.erf(unit),
        ca.fmin(x, y), ca.fmax(x, y), 1 / x, ca.sinh(unit), ca.cosh(unit), ca.tanh(x),
        ca.asinh(x), ca.acosh(pos + 1), ca.atanh(0.5 * unit), ca.atan2(x, y),
        ca.if_else(x < y, x * y, x - y),
    ]  # fmt: skip
    fun = ca.Function("ops", [x, y], [ca.vertcat(*exprs)])
    ops = {fun.instruction_id(k) for k in range(fun.n_instructions())}
    assert {ca.OP_FMIN, ca.OP_FMAX, ca.OP_AND, ca.OP_OR, ca.OP_NOT, ca.OP_IF_ELSE_ZERO} <= ops
    vals = [0.0, -0.0, 1.5, -2.25, np.inf, -np.inf, np.nan, 3.0]
    pairs = [(a, b) for a in vals for b in vals]
    ext = _lanes_external(fun, 8)
    for start in range(0, len(pairs), 8):
        chunk = pairs[start : start + 8]
        X = np.array([[a] for a, _ in chunk])
        Y = np.array([[b] for _, b in chunk])
        got = np.array(ext(X, Y))  # 8 x len(exprs)
        for lane, (a, b) in enumerate(chunk):
            ref = np.array(fun(a, b)).ravel()
            assert np.array_equal(got[lane], ref, equal_nan=True), (a, b, got[lane], ref)


@needs_cc
@pytest.mark.parametrize("hoist", [True, False])
def test_shared_inputs_hoisted_or_read_in_the_loop_equal_casadi(hoist):
    """A shared sparse matrix times per-lane vectors, and a select decided by a shared value
    (the two cases behind ``hoist``, lanes.lane_function): on 4 lanes against CasADi's virtual
    machine, bit for bit, the shared inputs read before the loop or inside it."""
    rng = np.random.default_rng(5)
    sp = ca.Sparsity.lower(5)
    A, x, c = ca.SX.sym("A", sp), ca.SX.sym("x", 5), ca.SX.sym("c")
    fun = ca.Function("mv", [A, x, c], [ca.mtimes(A, x) + ca.if_else(c > 0, x, -2 * x)])
    ext = _lanes_external(fun, 4, frozenset({0, 2}), hoist)
    a = rng.normal(size=sp.nnz())
    X = rng.normal(size=(4, 5))
    for cv in (1.0, -1.0):
        got = np.array(ext(a[None, :], X, cv))
        for lane in range(4):
            ref = np.array(fun(ca.DM(sp, a), X[lane], cv)).ravel()
            assert np.array_equal(got[lane], ref), (hoist, cv, lane)


def test_passes_through_reads_the_instruction_list():
    """An output that is an input unchanged (the observation's state, not copied by the lane
    code) is told from a permutation, a computed output and another input's."""
    x, y = ca.SX.sym("x", 3), ca.SX.sym("y")
    f = ca.Function("f", [x, y], [x, x * y, ca.vertcat(x[1], x[0], x[2]), x + 0 * y])
    assert passes_through(f, 0, 0) and passes_through(f, 3, 0)  # x + 0 y is x itself in SX
    assert not passes_through(f, 1, 0) and not passes_through(f, 2, 0)
    assert not passes_through(f, 0, 1)  # another input (and another sparsity)


#: impacts from the first steps (a 3 cm initial deflection) and the collar's unbalance
CONTACT = DynamicsOptions(t_end=0.4, initial_deflection=0.03, eccentricity=5e-3)
#: the seed case on a basis of 6 modes (1 axial, 1 torsional, 2 lateral, 2 rigid): the lane
#: kernels of 1, 4 and 8 lanes compile in 2.5-4.5 s each at -O3, against about 10 s on the full
#: basis of 32 modes (the bits of a lane kernel against the virtual machine are a property of
#: the code path, not of the model's size: the full basis is compared in
#: test_lane_kernel_equals_the_casadi_kernel_bit_for_bit)
SMALL_BASIS = Basis(axial=1, torsional=1, lateral=2, rigid=2)


@pytest.fixture(scope="module")
def seed_model():
    case = load_case("ritto2009")
    return case, build_model(case)


@pytest.fixture(scope="module")
def small_model(seed_model):
    case = seed_model[0].replace(basis=SMALL_BASIS)
    return case, build_model(case)


def _pair(model, opts, batch, lanes, series=SERIES, reference=None):
    """The lane kernel and the CasADi kernel it replaces, on CasADi's virtual machine (the
    reference: no compile) or compiled from CasADi's code (``reference="auto"``)."""
    case, mdl = model
    sim = simulator(case, opts, model=mdl, compile_rollout=False)
    sys_, sym, setup = sim.system, sim.symbolic, sim.setup
    ref = Engine(sys_, sym, setup, batch, 100, series, compiler=reference, lanes=None)
    new = Engine(sys_, sym, setup, batch, 100, series, lanes=lanes)
    assert new.compiled.backend == "compiled" and new.lanes == lanes
    return sim, ref, new


def _columns(sim, count):
    return np.stack(
        [
            sim.parameters(rotary_speed=10.0 + 0.5 * k, hook_load_deviation=(-1) ** k * 1e3 * k)
            for k in range(count)
        ]
    )


@pytest.fixture(scope="module")
def contact_engines(small_model):
    """The impacts case on the small basis (:data:`SMALL_BASIS`): the kernel of 5 columns on
    CasADi's virtual machine and on 8 lanes (one padded block), and lane kernels of 1 and 4
    columns."""
    case, mdl = small_model
    sim = simulator(case, CONTACT, model=mdl, compile_rollout=False)
    sys_, sym, setup = sim.system, sim.symbolic, sim.setup
    return sim, {
        "vm": Engine(sys_, sym, setup, 5, 100, SERIES, compiler=None),
        1: Engine(sys_, sym, setup, 1, 100, SERIES),
        4: Engine(sys_, sym, setup, 4, 100, SERIES),
        8: Engine(sys_, sym, setup, 5, 100, SERIES, lanes=8),
    }


def _same_runs(a, b, j=slice(None), k=slice(None)):
    for name in SERIES:
        assert np.array_equal(a.series[name][j], b.series[name][k], equal_nan=True), name
    for name in a.metrics:
        assert np.array_equal(a.metrics[name][j], b.metrics[name][k], equal_nan=True), name
    assert np.array_equal(a.status[j], b.status[k]) and np.array_equal(a.state[j], b.state[k])


@needs_cc
@pytest.mark.parametrize(
    "opts",
    [dataclasses.replace(CONTACT, top_drive="soft")],
    ids=["soft-top-drive-impacts"],
)
def test_lane_kernel_equals_the_casadi_kernel_bit_for_bit(seed_model, opts):
    """The seed case on its full basis, a controlled (soft) top drive, impacts and the
    collar's unbalance, a padded block (5 columns on 8 lanes): every series and metric of the
    same kernel on CasADi's virtual machine, every bit."""
    sim, ref, new = _pair(seed_model, opts, 5, 8)
    P = _columns(sim, 5)
    a = ref.run(P)
    _same_runs(a, new.run(P))
    assert np.nanmax(a.metrics["max_contact_force_n"]) > 1e3  # the impacts are there


@needs_cc
def test_lane_kernel_with_impacts_equals_the_casadi_kernel(contact_engines):
    """The small basis (:data:`SMALL_BASIS`), impacts, 5 columns on 8 lanes: the virtual
    machine's bits."""
    sim, eng = contact_engines
    assert eng[8].lanes == 8
    P = _columns(sim, 5)
    ref = eng["vm"].run(P)
    _same_runs(ref, eng[8].run(P))
    assert np.nanmax(ref.metrics["max_contact_force_n"]) > 1e3  # the impacts are there


@needs_cc
@pytest.mark.slow
def test_full_nonlinear_forces_on_lanes(seed_model):
    """With the full nonlinear forces the body's MX wrapper is expanded to SX: the same
    operations, some regrouped; the runs agree to 1e-13 relative (state and series). Slow:
    the expanded forces take minutes to compile (why "auto" does not choose lanes for them)."""
    opts = DynamicsOptions(t_end=0.2, eccentricity=5e-3, nonlinear=True)
    series = ("rop", "bit_speed", "state")
    sim, ref, new = _pair(seed_model, opts, 2, 2, series, reference="auto")
    P = _columns(sim, 2)
    a, b = ref.run(P), new.run(P)
    for name in series:
        scale = np.nanmax(np.abs(a.series[name]))
        assert np.nanmax(np.abs(a.series[name] - b.series[name])) <= 1e-13 * scale, name
    assert np.array_equal(a.status, b.status)


def test_auto_lanes_leave_the_full_nonlinear_forces_to_casadi_code(seed_model):
    case, mdl = seed_model
    opts = DynamicsOptions(t_end=0.1, nonlinear=True)
    sim = simulator(case, opts, model=mdl, compiler=None, compile_rollout=False)
    eng = Engine(sim.system, sim.symbolic, sim.setup, 4, 10, ("rop",), compiler=None)
    assert eng.lanes is None


@needs_cc
def test_a_column_gets_its_own_bits_in_any_block(contact_engines):
    """Alone (1 lane, scalar code) and in blocks of 4 and 8 lanes with other columns and
    padding: the same bits, with impacts."""
    sim, eng = contact_engines
    assert (eng[1].lanes, eng[4].lanes, eng[8].lanes) == (1, 4, 8)
    P = _columns(sim, 6)
    alone = [eng[1].run(P[k : k + 1]) for k in range(6)]
    for lanes, cols in ((4, range(2, 6)), (8, range(0, 5))):
        run = eng[lanes].run(P[list(cols)])
        for j, k in enumerate(cols):
            _same_runs(run, alone[k], j, 0)


@needs_cc
def test_batches_written_into_one_store_are_the_batches_alone(contact_engines):
    """Two batches of the 4-lane kernel written into one shared store (the second padded) give
    each batch's own bits, as views of the store; CasADi's virtual machine has no store, and
    a store or column that does not fit is refused."""
    sim, eng = contact_engines
    P = _columns(sim, 6)
    e4 = eng[4]
    store = e4.series_store(6)
    assert store["rop"].shape[1] == 8  # two batches of 4
    runs = [e4.run(P[:4], store=store, column=0), e4.run(P[4:], store=store, column=4)]
    for run, rows in zip(runs, (slice(0, 4), slice(4, 6)), strict=True):
        _same_runs(e4.run(P[rows]), run)
        assert np.shares_memory(run.series["rop"], store["rop"])
    assert eng["vm"].series_store(6) is None
    with pytest.raises(ValueError, match="column: got 6, expected 0 to 4"):
        e4.run(P[:2], store=store, column=6)
    with pytest.raises(ValueError, match=r"store\['rop'\]: got \(3, 8, 1\)"):
        e4.run(P[:2], store={**store, "rop": np.empty((3, 8, 1))})
    with pytest.raises(ValueError, match="expected 0 without a store"):
        e4.run(P[:2], column=4)


def test_lanes_choice_and_refusals(seed_model):
    want = {4: [1, 2, 4, 4, 4, 4, 4], 8: [1, 2, 4, 8, 8, 8, 8]}[LANES]
    assert [auto_lanes(b) for b in (1, 2, 3, 5, 8, 16, 64)] == want
    case, mdl = seed_model
    sim = simulator(case, DynamicsOptions(t_end=0.1), model=mdl, compiler=None)
    eng = Engine(sim.system, sim.symbolic, sim.setup, 2, 10, ("rop",), compiler=None)
    assert eng.compiled.backend == "vm"  # no compiler: CasADi's virtual machine, no lane code
    with pytest.raises(ValueError, match="lanes: got 0, expected an integer >= 1"):
        lane_kernel_code(sim.system, sim.symbolic, eng.kernel, 0)
    xm = ca.MX.sym("x")
    mx = ca.Function("m", [xm], [2 * xm])
    with pytest.raises(ValueError, match="expected an SX Function"):
        lane_function(mx, "m")


@needs_cc
def test_lane_code_that_does_not_compile_falls_back_to_casadi_code(seed_model, monkeypatch, caplog):
    """A lane kernel the compiler refuses (here: an unknown flag): the engine compiles CasADi's
    code of the kernel instead, and the warning says so (not "the virtual machine")."""
    import drillopt.dynamics.engine as engine_module

    monkeypatch.setattr(
        engine_module, "lane_flags", lambda cc, lanes=1: ("-fno-such-flag-drillopt",)
    )
    # what is compiled is not compared here: at -O0 (tests/conftest.py's DRILLOPT_OPT_LEVEL)
    # CasADi's code of the fallback compiles in 1 s, not 3.7 s
    monkeypatch.setenv("DRILLOPT_OPT_LEVEL", "-O0")
    # the seed case on a basis of 6 modes: its CasADi code compiles in a fraction of the full
    # basis' time (the fallback is the same); the setup on the virtual machine (no library)
    case = seed_model[0].replace(basis=SMALL_BASIS)
    sim = simulator(case, DynamicsOptions(t_end=0.1), compiler=None, compile_rollout=False)
    with caplog.at_level("WARNING"):
        eng = Engine(sim.system, sim.symbolic, sim.setup, 2, 10, ("rop",))
    assert eng.lanes is None and eng.compiled.backend == "compiled"
    assert "using CasADi's code instead" in caplog.text
    assert "virtual machine" not in caplog.text
