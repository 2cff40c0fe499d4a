"""Time to load the seed case, assemble, solve the prestress, the buckling limit and the modes.

Run: ``python benchmarks/bench_model.py [--repeat N]``. Prints the best of N wall times (s) of each
stage for 56 and 560 elements (the seed mesh and ten times finer). No timing is asserted anywhere.
"""

from __future__ import annotations

import argparse

from tables import best

from drillopt.fe import assemble
from drillopt.io.casefile import load_case
from drillopt.reduced.modes import compute_modes, reduce
from drillopt.reduced.prestress import critical_bit_force, prestress


def run(refine: int, repeat: int) -> dict[str, float]:
    t_load, base = best(lambda: load_case("ritto2009"), repeat)
    case = base.refined(refine)
    t_asm, fe = best(lambda: assemble(case), repeat)
    t_pre, _ = best(lambda: prestress(fe), repeat)
    t_cr, _ = best(lambda: critical_bit_force(fe, fe.fluid()), repeat)
    t_modes, modes = best(lambda: compute_modes(fe), repeat)
    t_red, _ = best(lambda: reduce(fe, modes=modes), repeat)
    return {
        "elements": case.n_elements,
        "dofs": fe.n_dofs,
        "load_case_s": t_load,
        "assemble_s": t_asm,
        "prestress_s": t_pre,
        "critical_bit_force_s": t_cr,
        "modes_s": t_modes,
        "reduce_s": t_red,
    }


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeat", type=int, default=3)
    args = p.parse_args()
    keys = [
        "load_case_s",
        "assemble_s",
        "prestress_s",
        "critical_bit_force_s",
        "modes_s",
        "reduce_s",
    ]
    print(f"{'elements':>8} {'dofs':>6} " + " ".join(f"{k:>21}" for k in keys) + f" {'total_s':>9}")
    for refine in (1, 10):
        r = run(refine, args.repeat)
        total = sum(r[k] for k in keys)
        print(
            f"{r['elements']:8d} {r['dofs']:6d} "
            + " ".join(f"{r[k]:21.4f}" for k in keys)
            + f" {total:9.3f}"
        )


if __name__ == "__main__":
    main()
