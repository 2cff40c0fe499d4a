"""Write the case-file and study-file reference pages from their schemas.

Run ``python docs/gen_reference.py`` after changing a schema (:mod:`drillopt.io.caseschema`,
:mod:`drillopt.optim.studyschema`) or a shipped example file; ``tests/test_reference_docs.py``
fails while the committed pages differ from what this script writes.
"""

from __future__ import annotations

from pathlib import Path

from drillopt.io.caseschema import CASE_SCHEMA
from drillopt.io.schema import render_markdown
from drillopt.optim.studyschema import STUDY_SCHEMA

ROOT = Path(__file__).resolve().parents[1]
REFERENCE = ROOT / "docs" / "reference"
CASE_EXAMPLE = ROOT / "drillopt" / "cases" / "ritto2009.toml"
STUDY_EXAMPLE = ROOT / "studies" / "robust_vs_nominal.toml"

UNITS = """\
## Values and units

Quantities are strings holding a number and a unit, `"<number> <unit>"`: any unit of the right
kind is accepted (`"9 in"`, `"1400 m"`, `"100 rpm"`, `"2 rad/s"`, `"220 klbf"`, `"100 kN"`,
`"500 gpm"`, `"17.5 MN/m"`, `"1200 kg/m^3"`; powers may be written `m^3` or `m3`), and drillopt
converts every value to SI when it loads the file: the column "Unit (SI)" below gives the unit a
value is stored in, not the unit it must be written in. A radian counts as dimensionless, so a
torque may be written `"N*m"` or `"N*m/rad"`; hertz is refused for angular speeds (1 Hz is not
1 rad/s). Dimensionless values are plain numbers (`0.29`, no quotes), integers are plain
integers and booleans are `true` or `false` (no quotes).

Every problem of a file is reported at once, one line each, in the form
`field.path: got VALUE, expected WHAT` (with a "did you mean" for a misspelt key or choice).
Intervals are written `]a, b[` (bounds excluded) and `[a, b]` (bounds included).
"""

CASE_INTRO = f"""\
A case file describes one drill string and its setting: the steel and the tubular sections from
the top to the bit, the hole, the stabilizers, the drilling fluid, the bit-rock law, the borehole
contact, the damping, the operating point, the support of the random hook load, the reduced
basis and the optional excitation and nonlinear forces (the model is described in
`docs/model.md`). It is a TOML file, loaded and validated by `drillopt.io.casefile.load_case`
and accepted by every command of `drillopt` in place of a built-in case name; the built-in case
`ritto2009`, the data of Ritto, Soize and Sampaio (2009), is the default everywhere.

A case may also declare uncertain inputs as `[[uncertain]]` tables (each a `parameter` and what
is known of it: `support`, `mean`, `std` or `cv`; or `delta_M`, `delta_C`, `delta_K` for random
matrices). They are kept as written and read into maximum-entropy laws by the studies of the
case (`drillopt montecarlo`, `drillopt sensitivity`, the optimiser), where a study's own
`[[uncertain]]` table of the same parameter replaces the case's; the keys and where each
parameter enters the model are in `docs/uncertainty.md` (section 6).

{UNITS}
## Example

The built-in case `ritto2009` (`drillopt/cases/ritto2009.toml`):

```toml
{CASE_EXAMPLE.read_text(encoding="utf-8").rstrip()}
```
"""

STUDY_INTRO = f"""\
A study file states a robust setpoint optimisation (`docs/optimization.md`): the case, the three
decision variables (bit force or mean hook load, flow, rotary speed) and their bounds, the
uncertainty of the hook load, the simulation window, the rule of the expectation over the random
hook load, the objective, the limits, the solver settings and the verification of an optimum.
It is a TOML file, loaded and validated by `drillopt.optim.studyfile.load_study` and read by
`drillopt optimize` and `drillopt compare`. Every table but `[decision]` and `[uncertainty]` may
be left out; its defaults then apply. Whatever units the file uses, the decisions are stored in
the order (bit force in N, inlet velocity in m/s, rotary speed in rad/s).

Other uncertain inputs (bit-rock constants, a formation strength, friction, damping, the
stabilizer's stiffness, the eccentricity) may be listed as `[[uncertain]]` tables, each with
`parameter` and what is known of it (`support`, `mean`, `std` or `cv`): they become scenario
variables beside the hook load. Their keys, laws and where each enters the model are in
`docs/uncertainty.md` (sections 6 and 9); random matrices (`model_matrices`) are refused here.

{UNITS}
## Example

The shipped study of the seed case (`studies/robust_vs_nominal.toml`):

```toml
{STUDY_EXAMPLE.read_text(encoding="utf-8").rstrip()}
```
"""


def pages() -> dict[Path, str]:
    """The reference pages, by path.

    Returns
    -------
    dict of pathlib.Path to str
        ``docs/reference/case-file.md`` and ``docs/reference/study-file.md`` with their text.
    """
    return {
        REFERENCE / "case-file.md": render_markdown(CASE_SCHEMA, "Case file reference", CASE_INTRO),
        REFERENCE / "study-file.md": render_markdown(
            STUDY_SCHEMA, "Study file reference", STUDY_INTRO
        ),
    }


def main() -> None:
    """Write the pages."""
    REFERENCE.mkdir(parents=True, exist_ok=True)
    for path, text in pages().items():
        path.write_text(text, encoding="utf-8")
        print(f"wrote {path.relative_to(ROOT)}")


if __name__ == "__main__":
    main()
