"""The seed case's model: modes, weight, hook load, buckling limit and their mesh convergence.

Run: ``python studies/seed_model.py [--plot-dir DIR] [--json FILE]``

Prints, for the built-in case ``ritto2009`` on 56, 112 and 224 elements (the seed's 42 + 14 split
refined by 1, 2, 4): the first three frequencies of each type, the model's weight w_2 (bit off
bottom, with and without flow), the hook load at f_c = 100 kN, and the critical bit force f_c,cr at
zero flow and at the seed's flow (docs/model.md sections 5 and 7).
"""

from __future__ import annotations

import argparse
import json
import pathlib

from drillopt.io.casefile import load_case
from drillopt.reduced.model import build_model, summarize


def convergence_table(refinements=(1, 2, 4)) -> list[dict]:
    """Summary figures of the seed case for each refinement factor."""
    base = load_case("ritto2009")
    rows = []
    for k in refinements:
        model = build_model(base.refined(k))
        s = summarize(model)
        first = {}
        for t in ("axial", "torsional", "lateral"):
            f = sorted({round(m.frequency_hz, 12) for m in s.modes if m.type == t})
            first[t] = f[:3]
        rows.append(
            {
                "elements": s.n_elements,
                "first_frequencies_hz": first,
                "weight_kn": s.weight_n / 1e3,
                "weight_no_flow_kn": s.weight_no_flow_n / 1e3,
                "hook_load_kn": s.hook_load_n / 1e3,
                "critical_bit_force_no_flow_kn": s.critical_bit_force_no_flow_n / 1e3,
                "critical_bit_force_kn": s.critical_bit_force_n / 1e3,
                "_model": model,
            }
        )
    return rows


def format_table(rows: list[dict]) -> str:
    """Markdown table of :func:`convergence_table`'s rows."""
    head = "| quantity | " + " | ".join(f"{r['elements']} el." for r in rows) + " |"
    lines = [head, "|---|" + "---|" * len(rows)]
    for t in ("axial", "torsional", "lateral"):
        for i in range(3):
            vals = " | ".join(f"{r['first_frequencies_hz'][t][i]:.5f}" for r in rows)
            lines.append(f"| {t} mode {i + 1} (Hz) | {vals} |")
    for key, label in (
        ("weight_no_flow_kn", "weight w_2, no flow (kN)"),
        ("weight_kn", "weight w_2, seed flow (kN)"),
        ("hook_load_kn", "hook load at f_c = 100 kN (kN)"),
        ("critical_bit_force_no_flow_kn", "f_c,cr, no flow (kN)"),
        ("critical_bit_force_kn", "f_c,cr, seed flow U_i = 1.5 m/s (kN)"),
    ):
        lines.append(f"| {label} | " + " | ".join(f"{r[key]:.3f}" for r in rows) + " |")
    return "\n".join(lines)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--plot-dir", type=pathlib.Path, help="write the modes figure per mesh here")
    p.add_argument("--json", type=pathlib.Path, help="write the table as JSON")
    args = p.parse_args()
    rows = convergence_table()
    print(format_table(rows))
    if args.plot_dir:
        from drillopt.reduced.plots import plot_modes

        args.plot_dir.mkdir(parents=True, exist_ok=True)
        for r in rows:
            m = r["_model"]
            path = args.plot_dir / f"seed_modes_{r['elements']}.png"
            plot_modes(m.modes, m.reduced, path, title=f"ritto2009, {r['elements']} elements")
            print(f"wrote {path}")
    if args.json:
        args.json.write_text(
            json.dumps([{k: v for k, v in r.items() if k != "_model"} for r in rows], indent=2)
        )


if __name__ == "__main__":
    main()
