"""The lockstep batch kernel in C with the batch innermost (structure of arrays, L lanes).

The same step as :func:`drillopt.dynamics.kernel.batch_kernel` (docs/model.md section 7; the
kernel's module docstring), written for the C compiler to vectorise across the columns: the
batch is cut into blocks of ``L`` lanes (the last block padded with copies of its last column,
whose results are dropped), and each block advances through the chunk's steps with its state
held nonzero-major (entry i of lane l at ``i * L + l``). Every per-column part of the step is an
SX Function of one column, emitted by :func:`drillopt.dynamics.lanes.lane_function` as one loop
over the lanes:

- ``pre``: the predictors q~, v~, the right-hand side g = f_const (+ the controller's terms)
  + f_unbalance - C v~ - K q~ and the linear solution P g, Pl g (C, K, P, Pl shared);
- ``measure``: the contact-free measure of :class:`~drillopt.dynamics.newmark.ContactFreeBound`
  at q~ + beta h^2 a_k; when its largest value over the block is below the bound no lane can
  touch the wall and the contact-free body is used (exact: the contact forces are zeros);
- ``body`` / ``body_free``: one correction iteration with ``freeze``
  (:func:`~drillopt.dynamics.newmark.correction_body`); the iterations stop when every lane of
  the block has converged (a lane that has keeps exactly its iterate);
- ``post``: q_{n+1}, v_{n+1} and the top-drive torque;
- ``lateral`` (skipped, its outputs exactly zero, when every lateral coordinate of the block is
  exactly zero) and ``observe`` (:func:`~drillopt.dynamics.kernel.observe_function`: the failure
  test, the series and the window reductions).

The decisions taken per block (stop iterating, skip the contact law, skip the lateral outputs)
select between results that are the same bits for every lane, so a column gets the same numbers
whatever block and batch it is in. The C function has the signature of the CasADi chunk it
replaces (the same inputs and outputs, sparsities included), so the engine loads it as that
Function (``casadi.external``) and the CasADi chunk stays the fallback where nothing can be
compiled.
"""

from __future__ import annotations

from importlib.resources import files
from string import Template

import casadi as ca
import numpy as np

from drillopt.dynamics.compile import compiler_family
from drillopt.dynamics.kernel import (
    ACCUMULATORS,
    NODE_SERIES,
    SCALAR_SERIES,
    BatchKernel,
    lateral_function,
    observe_function,
)
from drillopt.dynamics.lanes import c_double, lane_function, passes_through
from drillopt.dynamics.newmark import (
    BETA,
    CONSTANTS,
    FREE_MARGIN,
    GAMMA,
    SymbolicSystem,
    contact_free_bound,
    correction_body,
    unbalance_force,
)
from drillopt.dynamics.system import N_PARAMETERS, ReducedSystem
from drillopt.dynamics.topdrive import controller_terms, controller_torque

#: flags added to the compiler's for the lane kernel: sqrt without errno (vectorisable; the
#: values are the same), and no floating-point traps, without which GCC does not if-convert
#: the selects of the correction and the observation (an operation it has sunk into one arm
#: "could trap"), so does not vectorise them (the values are the same: only the exceptions'
#: flags may differ; bit-identical, tests/test_lane_kernel.py)
LANE_FLAGS = ("-fno-math-errno", "-fno-trapping-math")
#: and for GCC: the vectoriser's dependence analysis over the whole loop body (it gives up at
#: 1000 data references by default), and no RTL combine pass, which on the long straight-line
#: loops of the lane code took two thirds of the compile time (the seed kernel 9.5 -> 3.3 s;
#: the run time is the same, benchmarks/bench_throughput.py)
GCC_LANE_FLAGS = ("--param=loop-max-datarefs-for-datadeps=100000", "-fdisable-rtl-combine")
#: and for GCC on more than one lane: no jump threading, which copies the frozen lanes'
#: selects (the same condition on every output) into branches that the vectoriser then turns
#: into masked stores, slow on AMD processors (lane_body_free 17 % faster without them; on one
#: lane the threaded branches are faster, so scalar code keeps them)
GCC_VECTOR_FLAGS = ("-fno-thread-jumps",)


def lane_flags(cc: str | None, lanes: int = 1) -> tuple[str, ...]:
    """The flags of the lane kernel of ``lanes`` lanes for the compiler ``cc``
    (:data:`LANE_FLAGS`; with GCC :data:`GCC_LANE_FLAGS`, and :data:`GCC_VECTOR_FLAGS` when
    ``lanes`` > 1)."""
    if not (cc and compiler_family(cc) == "gcc"):
        return LANE_FLAGS
    return (*LANE_FLAGS, *GCC_LANE_FLAGS, *(GCC_VECTOR_FLAGS if lanes > 1 else ()))


def _sx(fun: ca.Function) -> ca.Function:
    """``fun`` as an SX Function (MX wrappers of SX code expanded)."""
    return fun if fun.is_a("SXFunction") else fun.expand()


def step_functions(rs: ReducedSystem, sym: SymbolicSystem) -> dict[str, ca.Function]:
    """The per-column SX Functions of one step (module docstring), by name."""
    n, opts = rs.n, rs.options
    h = opts.dt
    sp = {nm: sym.setup.sparsity_out(nm) for nm in CONSTANTS}
    ctl_on = rs.top_drive is not None
    x, t1 = ca.SX.sym("x", 3 * n), ca.SX.sym("t1")
    ps = ca.SX.sym("p", N_PARAMETERS)
    f_const = ca.SX.sym("f_const", sp["f_const"].size1())
    mats = {nm: ca.SX.sym(nm, sp[nm]) for nm in ("C", "K", "P", "Pl")}
    # -- the predictor and the linear solution (kernel.batch_kernel, one column)
    q, v, a = x[:n], x[n : 2 * n], x[2 * n :]
    qt = q + h * v + h * h * (0.5 - BETA) * a
    vt = v + h * (1 - GAMMA) * a
    forces_const = f_const[:n] if ctl_on else f_const
    tlin = ca.SX(0)
    if ctl_on:
        g_ctl, tlin = controller_terms(rs.rows["top_torsion"], qt, vt, t1, ps, f_const[n])
        forces_const = forces_const + g_ctl
    unb = unbalance_force(rs, t1, ps)
    g = forces_const + unb - ca.mtimes(mats["C"], vt) - ca.mtimes(mats["K"], qt)
    al = ca.mtimes(mats["P"], g)
    ll = ca.mtimes(mats["Pl"], g)
    pre = ca.Function(
        "pre", [x, t1, ps, f_const, *mats.values()], [qt, vt, al, ll, ca.densify(tlin)]
    )
    out = {"pre": pre}
    # -- the correction
    nl = sym.nonlinear
    out["body"] = _sx(correction_body(rs, sp, nl, with_contact=True, freeze=True))
    if opts.contact:
        out["body_free"] = _sx(correction_body(rs, sp, nl, with_contact=False, freeze=True))
        bound = contact_free_bound(rs)
        qs, aks = ca.SX.sym("q_t", n), ca.SX.sym("a", n)
        out["measure"] = ca.Function(
            "measure", [qs, aks], [ca.densify(bound.measure(qs + BETA * h * h * aks))]
        )
    # -- the end of the step
    qs, vs, aks, fks = (ca.SX.sym(nm, n) for nm in ("q_t", "v_t", "a", "f"))
    lls, tls = ca.SX.sym("ll"), ca.SX.sym("tlin")
    q1 = qs + BETA * h * h * aks
    v1 = vs + GAMMA * h * aks
    if ctl_on:
        lam = controller_torque(
            rs.rows["top_torsion"],
            (GAMMA * h, BETA * h * h),
            rs.top_drive.rated_torque,
            tls,
            aks,
            ps,
        )
    else:
        lam = lls + ca.mtimes(mats["Pl"], fks)
    out["post"] = ca.Function(
        "post", [qs, vs, aks, fks, lls, tls, ps, mats["Pl"]], [ca.vertcat(q1, v1, aks), lam]
    )
    out["lateral"] = lateral_function(rs)
    out["observe"] = observe_function(rs)
    return out


#: the inputs of each lane function that are shared by the lanes (the matrices, the time, the
#: control vector), by the Function's name
SHARED = {
    "pre": {1, 4, 5, 6, 7},
    "body": {5, 6, 7},
    "body_free": {5, 6, 7},
    "measure": set(),
    "post": {7},
    "lateral": set(),
    "observe": set(),
}
#: the lane functions whose shared inputs are read where they are used, not hoisted before
#: the loop over the lanes (:func:`~drillopt.dynamics.lanes.lane_function`): the predictor's
#: three sparse matrix-vector products (876 matrix entries in the seed case; hoisted, GCC spills
#: them as vectors: lane_pre took 2 times as long, benchmarks/bench_throughput.py)
NOT_HOISTED = frozenset({"pre"})
#: on at most this many lanes the predictor's matrices C, K and P are copied once per chunk
#: into one value per lane (entry i of lane l at i * L + l), so that the products read whole
#: vectors instead of broadcasting each entry (AVX2 has no broadcast memory operand): lane_pre
#: 23 % faster on 4 lanes. On more lanes (AVX-512, which has broadcast operands) the copies
#: would outgrow the level-1 cache (3 x 292 entries x 8 lanes: 56 KB in the seed case).
REPLICATE_MAX_LANES = 4
#: the inputs of ``pre`` that are the matrices C, K and P (step_functions), the ones copied
PRE_MATRICES = frozenset({4, 5, 6})
#: the driver of the chunk, C with $-fields (lane_driver.c beside this module)
_DRIVER = (files("drillopt.dynamics") / "lane_driver.c").read_text()


def _sparsity_c(name: str, sp: ca.Sparsity) -> str:
    data = [int(v) for v in sp.compress()]
    return f"static const casadi_int {name}[{len(data)}] = {{{', '.join(map(str, data))}}};"


def _doubles(name: str, values) -> str:
    vals = ", ".join(float(v).hex() for v in np.asarray(values, float).ravel()) or "0"
    return f"static const double {name}[] = {{{vals}}};"


def lane_kernel_code(
    rs: ReducedSystem, sym: SymbolicSystem, kernel: BatchKernel, lanes: int
) -> str:
    """C source of ``kernel.chunk`` (same name and signature) on blocks of ``lanes`` lanes.

    Parameters
    ----------
    rs, sym : ReducedSystem, SymbolicSystem
        The system the kernel was built for.
    kernel : BatchKernel
        The CasADi kernel (:func:`drillopt.dynamics.kernel.batch_kernel`) this replaces.
    lanes : int
        Lanes per block (1 gives scalar code; 4 or 8 fill a vector register of AVX / AVX-512).
    """
    if not (isinstance(lanes, int) and lanes >= 1):
        raise ValueError(f"lanes: got {lanes!r}, expected an integer >= 1")
    fun, n, opts = kernel.chunk, rs.n, rs.options
    fns = step_functions(rs, sym)
    bound = contact_free_bound(rs)
    lat_cols = sorted(set(bound.columns_v) | set(bound.columns_w))
    arg = {nm: 7 + i for i, nm in enumerate(kernel.shared)}  # the shared inputs' positions
    free_bound = FREE_MARGIN * bound.s_max
    defines = {
        "L": lanes,
        "NB": kernel.batch,
        "STEPS": kernel.steps,
        "N": n,
        "N3": 3 * n,
        "NA": len(ACCUMULATORS),
        "NF": fun.size1_in(6),
        "NP": N_PARAMETERS,
        "NN": fns["lateral"].size1_out(0),
        "N_SCALAR": len(SCALAR_SERIES),
        "MAX_ITER": int(opts.max_iter),
        "TOL": c_double(opts.tol),
        "FREE_BOUND": c_double(free_bound),
        "WITH_CONTACT": int("body_free" in fns),
        "N_LAT": len(lat_cols),
        "N_IN": fun.n_in(),
        "N_OUT": fun.n_out(),
        "BODY_TLIN": "TL," if rs.top_drive is not None else "",
        **{f"ARG_{nm.upper()}": arg[nm] for nm in ("P", "Pl", "C", "K", "PB", "G")},
        **{f"NNZ_{nm.upper()}": fun.nnz_in(arg[nm]) for nm in ("P", "C", "K")},
        "REPLICATE": int(lanes <= REPLICATE_MAX_LANES),
    }
    parts = [
        "/* drillopt lane kernel (drillopt.dynamics.lanekernel): generated, do not edit */",
        "#include <math.h>",
        "#include <string.h>",
        "#define casadi_int long long int",
        "#if defined(__GNUC__)",
        '#define EXPORT __attribute__((visibility("default")))',
        "#else",
        "#define EXPORT",
        "#endif",
        *(f"#define {k} {v}" for k, v in defines.items()),
    ]
    # the observation's state output is its input x1 unchanged: not copied, the driver takes
    # the end of the step's buffer as the next state
    if not passes_through(fns["observe"], 0, 0):
        raise AssertionError("observe: its first output is not its first input unchanged")
    skip = {"observe": {0}}
    replicate = lanes <= REPLICATE_MAX_LANES
    shared = dict(SHARED, pre=SHARED["pre"] - PRE_MATRICES) if replicate else SHARED
    for nm, fn in fns.items():
        parts.append(
            lane_function(
                fn, f"lane_{nm}", shared[nm], hoist=nm not in NOT_HOISTED, skip=skip.get(nm, ())
            )
        )
    parts.append(_doubles("HK", opts.dt * np.arange(1, kernel.steps + 1)))
    parts.append(f"static const int LAT_COLS[] = {{{', '.join(map(str, lat_cols)) or '0'}}};")
    sp_in = [f"sp_in{i}" for i in range(fun.n_in())]
    sp_out = [f"sp_out{i}" for i in range(fun.n_out())]
    for nm, sp in zip(sp_in, (fun.sparsity_in(i) for i in range(fun.n_in())), strict=True):
        parts.append(_sparsity_c(nm, sp))
    for nm, sp in zip(sp_out, (fun.sparsity_out(i) for i in range(fun.n_out())), strict=True):
        parts.append(_sparsity_c(nm, sp))
    parts.append(f"static const casadi_int* SP_IN[] = {{{', '.join(sp_in)}}};")
    parts.append(f"static const casadi_int* SP_OUT[] = {{{', '.join(sp_out)}}};")
    names_in = ", ".join(f'"{fun.name_in(i)}"' for i in range(fun.n_in()))
    names_out = ", ".join(f'"{fun.name_out(i)}"' for i in range(fun.n_out()))
    parts.append(f"static const char* NAMES_IN[] = {{{names_in}}};")
    parts.append(f"static const char* NAMES_OUT[] = {{{names_out}}};")
    parts.append(
        Template(_DRIVER).substitute(name=fun.name(), writes=_series_writes(kernel.series))
    )
    return "\n".join(parts)


def _series_writes(series: tuple[str, ...]) -> str:
    """The driver's statements that store the block's ``r`` real lanes (columns b0 + l) of
    step k of each series: a scalar series' lanes side by side (one vector store on a full
    block), a node series or the state lane by lane."""
    out = []
    for j, s in enumerate(series):
        o = 3 + j  # the chunk's outputs: x, acc, alive, then the series
        if s == "state":
            src, width = "X1", "N3"
        elif s in NODE_SERIES:
            src, width = ("LAT" if s == "lateral_displacement" else "FN"), "NN"
        else:
            i = list(SCALAR_SERIES).index(s)
            out.append(
                f"      if (res[{o}]) {{ double* restrict d = res[{o}] + k*RS + b0; "
                f"for (int l = 0; l < r; ++l) d[l] = OBS[{i}][l]; }}"
            )
            continue
        out.append(
            f"      if (res[{o}]) for (int l = 0; l < r; ++l) for (int i = 0; i < {width}; ++i) "
            f"res[{o}][(k*RS+b0+l)*{width}+i] = {src}[i*L+l];"
        )
    return "\n".join(out)


__all__ = [
    "GCC_LANE_FLAGS",
    "GCC_VECTOR_FLAGS",
    "LANE_FLAGS",
    "REPLICATE_MAX_LANES",
    "lane_flags",
    "lane_kernel_code",
    "step_functions",
]
