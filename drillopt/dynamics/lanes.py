"""C for an SX Function evaluated on L lanes at once (structure of arrays, batch innermost).

:func:`lane_function` turns the algorithm of a scalar CasADi SX Function (its instruction list:
``Function.instruction_id``, ``instruction_input``, ``instruction_output``,
``instruction_constant``) into a C function that evaluates it for ``L`` columns together: every
per-column input and output holds its nonzero ``k`` of lane ``l`` at ``k * L + l``, and the
inputs named shared (the matrices of a batch) hold their nonzeros once, as CasADi passes them.
The body is one loop over the lanes around the straight-line code of the algorithm, so that the
C compiler vectorises it across the lanes (AVX: 4 or 8 lanes per instruction); the instructions
are those of CasADi's code generator, one for one (the same operations in the same order), so a
lane gets the numbers CasADi's generated code would give for that column, and a column the
same bits whatever the other lanes hold.

Two operations are written so that the compiler can vectorise them with the same results as the
C library: fmin and fmax as comparisons that return the other operand when one is NaN (C99's
fmin/fmax), and the square root (compiled with ``-fno-math-errno``, which changes nothing but the
setting of ``errno``).
"""

from __future__ import annotations

import casadi as ca

#: C of the unary operations (operand A)
_UNARY = {
    ca.OP_ASSIGN: "{A}",
    ca.OP_NEG: "(-{A})",
    ca.OP_EXP: "exp({A})",
    ca.OP_LOG: "log({A})",
    ca.OP_SQRT: "sqrt({A})",
    ca.OP_SQ: "(({A})*({A}))",
    ca.OP_TWICE: "(2.*({A}))",
    ca.OP_SIN: "sin({A})",
    ca.OP_COS: "cos({A})",
    ca.OP_TAN: "tan({A})",
    ca.OP_ASIN: "asin({A})",
    ca.OP_ACOS: "acos({A})",
    ca.OP_ATAN: "atan({A})",
    ca.OP_NOT: "(({A})==0. ? 1. : 0.)",
    ca.OP_FLOOR: "floor({A})",
    ca.OP_CEIL: "ceil({A})",
    ca.OP_FABS: "fabs({A})",
    ca.OP_SIGN: "(({A})<0 ? -1. : ({A})>0 ? 1. : ({A}))",
    ca.OP_ERF: "erf({A})",
    ca.OP_INV: "(1./({A}))",
    ca.OP_SINH: "sinh({A})",
    ca.OP_COSH: "cosh({A})",
    ca.OP_TANH: "tanh({A})",
    ca.OP_ASINH: "asinh({A})",
    ca.OP_ACOSH: "acosh({A})",
    ca.OP_ATANH: "atanh({A})",
    ca.OP_LOG1P: "log1p({A})",
    ca.OP_EXPM1: "expm1({A})",
}
#: C of the binary operations (operands A, B); truth values as selects of doubles (C's
#: truthiness: nonzero and NaN are true), which the compiler vectorises as compares and blends;
#: "and" and "or" as sums and products of 0 / 1 (GCC 12 does not vectorise nested selects)
_BINARY = {
    ca.OP_ADD: "(({A})+({B}))",
    ca.OP_SUB: "(({A})-({B}))",
    ca.OP_MUL: "(({A})*({B}))",
    ca.OP_DIV: "(({A})/({B}))",
    ca.OP_POW: "pow({A},{B})",
    ca.OP_CONSTPOW: "pow({A},{B})",
    ca.OP_LT: "(({A})<({B}) ? 1. : 0.)",
    ca.OP_LE: "(({A})<=({B}) ? 1. : 0.)",
    ca.OP_EQ: "(({A})==({B}) ? 1. : 0.)",
    ca.OP_NE: "(({A})!=({B}) ? 1. : 0.)",
    ca.OP_AND: "((({A})!=0. ? 1. : 0.)*(({B})!=0. ? 1. : 0.))",
    ca.OP_OR: "(((({A})!=0. ? 1. : 0.)+(({B})!=0. ? 1. : 0.))>0. ? 1. : 0.)",
    ca.OP_FMOD: "fmod({A},{B})",
    ca.OP_COPYSIGN: "copysign({A},{B})",
    ca.OP_IF_ELSE_ZERO: "(({A})!=0. ? ({B}) : 0.)",
    # C99 fmin/fmax: the other operand when one is NaN (vectorisable as compares and blends)
    ca.OP_FMIN: "((({A})<({B}) || ({B})!=({B})) ? ({A}) : ({B}))",
    ca.OP_FMAX: "((({A})>({B}) || ({B})!=({B})) ? ({A}) : ({B}))",
    ca.OP_ATAN2: "atan2({A},{B})",
    ca.OP_HYPOT: "hypot({A},{B})",
}


def c_double(value: float) -> str:
    """A double as an exact C constant (C99 hexadecimal), NaN and infinities by name."""
    value = float(value)
    if value != value:
        return "NAN"
    if value in (float("inf"), float("-inf")):
        return "INFINITY" if value > 0 else "(-INFINITY)"
    return f"({value.hex()})"


def passes_through(fun: ca.Function, out: int, inp: int) -> bool:
    """Whether output ``out`` of the SX Function ``fun`` is its input ``inp`` unchanged (the
    same sparsity, nonzero k written from nonzero k as read), from its instruction list."""
    if not fun.is_a("SXFunction") or fun.sparsity_out(out) != fun.sparsity_in(inp):
        return False
    slot: dict[int, tuple[int, int]] = {}  # work slot -> the input nonzero it holds
    for k in range(fun.n_instructions()):
        op, ins, outs = fun.instruction_id(k), fun.instruction_input(k), fun.instruction_output(k)
        if op == ca.OP_OUTPUT:
            if outs[0] == out and slot.get(ins[0]) != (inp, outs[1]):
                return False
        elif op == ca.OP_INPUT:
            slot[outs[0]] = (ins[0], ins[1])
        else:
            slot.pop(outs[0], None)
    return True


def lane_function(
    fun: ca.Function,
    name: str,
    shared: frozenset[int] | set[int] = frozenset(),
    hoist: bool = True,
    skip: frozenset[int] | set[int] = frozenset(),
) -> str:
    """C of ``fun`` (an SX Function) for ``L`` lanes: ``static void name(arg, res)``.

    Parameters
    ----------
    fun : casadi.Function
        An SX Function (expanded: no calls).
    name : str
        The C function's name.
    shared : set of int
        The inputs that are the same for every lane (their nonzeros once); the others hold
        ``nnz * L`` values, nonzero-major (nonzero k of lane l at ``k * L + l``).
    hoist : bool
        Read the shared inputs once into local constants before the loop over the lanes (True),
        or where they are used, inside it (False). Which is faster depends on the Function
        (:mod:`drillopt.dynamics.lanekernel` chooses per Function, by measurement): GCC keeps
        the hoisted values broadcast to vectors, so a Function with hundreds of them (a
        matrix-vector product) spills them all to the stack and reloads them; read inside the
        loop, a shared value that decides a select makes the select's condition
        loop-invariant, which GCC 12 does not vectorise.
    skip : set of int
        Outputs not written (``res[i]`` is not read for them): outputs the caller has already,
        such as an input passed through unchanged.

    Returns
    -------
    str
        C source that needs ``L`` defined (the lanes, a compile-time constant) and
        ``<math.h>``. No ``arg[i]`` or ``res[i]`` may be NULL, and no output may overlap an
        input or another output (the pointers are ``restrict``).
    """
    if not fun.is_a("SXFunction"):
        raise ValueError(f"fun: got a {fun.class_name()} ({fun.name()}), expected an SX Function")
    nw = max(int(fun.sz_w()), 1)
    body: list[str] = []
    hoisted: dict[tuple[int, int], str] = {}  # the shared inputs, read once before the loop
    for k in range(fun.n_instructions()):
        op = fun.instruction_id(k)
        ins, outs = fun.instruction_input(k), fun.instruction_output(k)
        if op == ca.OP_INPUT:
            i, nz = ins
            if i in shared and hoist:
                src = hoisted.setdefault((i, nz), f"s{i}_{nz}")
            elif i in shared:
                src = f"a{i}[{nz}]"
            else:
                src = f"a{i}[{nz}*L+l]"
            body.append(f"w{outs[0]}={src};")
        elif op == ca.OP_OUTPUT:
            i, nz = outs
            if i not in skip:
                body.append(f"r{i}[{nz}*L+l]=w{ins[0]};")
        elif op == ca.OP_CONST:
            body.append(f"w{outs[0]}={c_double(fun.instruction_constant(k))};")
        elif op in _UNARY:
            body.append(f"w{outs[0]}=" + _UNARY[op].format(A=f"w{ins[0]}") + ";")
        elif op in _BINARY:
            expr = _BINARY[op].format(A=f"w{ins[0]}", B=f"w{ins[1]}")
            body.append(f"w{outs[0]}={expr};")
        else:
            raise ValueError(
                f"fun: instruction {k} of {fun.name()} has the operation {op}, which the lane "
                "code does not support (expand the Function to elementary SX operations)"
            )
    decl = ", ".join(f"w{i}" for i in range(nw))
    # the pointers once, restrict: the lanes' loads and stores do not alias, so the compiler
    # vectorises the loop
    ptrs = [f"  const double* restrict a{i} = arg[{i}];" for i in range(fun.n_in())]
    ptrs += [f"  double* restrict r{i} = res[{i}];" for i in range(fun.n_out()) if i not in skip]
    ptrs += [f"  const double {v} = a{i}[{nz}];" for (i, nz), v in sorted(hoisted.items())]
    lines = [
        f"/* {fun.name()} on L lanes: {fun.n_instructions()} instructions */",
        # not inlined: inlined into a caller that fills a per-lane input with one value, GCC
        # sees the value shared, makes a select's condition loop-invariant and then does not
        # vectorise the select (GCC 12)
        "#if defined(__GNUC__)",
        "__attribute__((noinline))",
        "#endif",
        f"static void {name}(const double* const* arg, double* const* res) {{",
        *ptrs,
        # the lanes are independent (the restrict pointers alone do not convince GCC 12)
        "#pragma GCC ivdep",
        "  for (int l = 0; l < L; ++l) {",
        f"    double {decl};",
        *(f"    {s}" for s in body),
        "  }",
        "}",
        "",
    ]
    return "\n".join(lines)


__all__ = ["c_double", "lane_function", "passes_through"]
