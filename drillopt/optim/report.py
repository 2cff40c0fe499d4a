"""The comparison of nominal and robust setpoints as a table (what ``drillopt compare`` prints)."""

from __future__ import annotations

from drillopt.io.reportunits import TextUnits, one_key_per_quantity, report_unit

__all__ = ["compare_table"]


def compare_table(cmp: dict, units: str = "si") -> str:
    """The comparison (:func:`drillopt.optim.run.compare`) as a Markdown table.

    Parameters
    ----------
    cmp : dict
        The comparison, in SI (as :func:`~drillopt.optim.run.compare` returns it, or with one
        key per quantity: :func:`drillopt.io.reportunits.one_key_per_quantity`).
    units : {"si", "field"}
        The units of the table (:class:`drillopt.io.reportunits.TextUnits`): kN, rpm, L/min, m/h,
        MPa, kN m; or klbf, rpm, gpm, ft/h, psi, kft lbf.

    Returns
    -------
    str
    """
    cmp = one_key_per_quantity(cmp)
    u = TextUnits(units)
    pressure_fmt = "{:.3f}" if u.system == "si" else "{:.0f}"
    rows = [
        ("bit force", "bit_force_n", "force", "{:.2f}"),
        ("top drive", "rotary_speed_rad_per_s", "angular speed", "{:.1f}"),
        ("flow", "flow_rate_m3_per_s", "flow rate", "{:.0f}"),
        ("E[ROP] out of sample", "expected_rop_m_per_s", "rate of penetration", "{:.3f}"),
        ("P(severity > limit)", "p_stick_slip", None, "{:.3f}"),
        ("P(WOBmax > f_c,cr)", "p_buckling", None, "{:.3f}"),
        ("hole-cleaning margin", "hole_cleaning_margin", None, "{:.4f}"),
        ("pump margin", "pump_margin_pa", "pressure", pressure_fmt),
        ("max top-drive torque", "max_top_drive_torque_n_m", "torque", "{:.2f}"),
        ("mean MSE", "mean_mse_pa", "pressure", "{:.1f}" if u.system == "si" else "{:.0f}"),
        ("solver status", "solver_status", None, "{}"),
    ]
    # the top drive's gains, when they are decisions
    for key, label in (
        ("top_drive_kp_n_m_s_per_rad", "top drive k_p"),
        ("top_drive_ki_n_m_per_rad", "top drive k_i"),
    ):
        if key in cmp["robust"]:
            rows.insert(3, (label, key, report_unit(key).quantity, "{:.4g}"))
    oos = cmp["robust"]["out_of_sample"]
    lines = [
        f"{cmp['study']}: nominal vs robust ({cmp['solver']}), out of sample on "
        f"{oos['samples']} draws, seed {oos['seed']}",
        "| quantity | nominal | robust |",
        "|---|---|---|",
    ]
    for label, key, quantity, fmt in rows:
        a, b = cmp["nominal"][key], cmp["robust"][key]
        if quantity is not None:
            a, b = u(a, quantity), u(b, quantity)
            label = f"{label} ({u.unit(quantity)})"
        lines.append(f"| {label} | {fmt.format(a)} | {fmt.format(b)} |")
    # the limits at their bounds at each optimum (docs/optimization.md "Active limits")
    act = [", ".join(cmp[k].get("active_limits", [])) or "none" for k in ("nominal", "robust")]
    lines.append(f"| active limits | {act[0]} | {act[1]} |")
    if "verification" in cmp:
        v = cmp["verification"]
        lines.append("")
        lines.append(
            f"verification: {v['grid_shape']} grid + {v['slice_shape']} slice, "
            f"{v['simulations']} simulations: "
            + (
                "a grid point beats the optimum"
                if v["any_grid_point_beats_optimum"]
                else "no grid point beats the robust optimum"
            )
        )
    return "\n".join(lines)
