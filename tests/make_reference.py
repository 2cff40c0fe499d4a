"""Regenerate tests/data/ritto2009_reference.json (run by hand, then review the diff).

The stored figures were checked before they were stored: weights against docs/model.md section 5
(1163.4 kN, 985.6 kN), f_c,cr against its Euler-Bernoulli range (103-105 kN), axial and torsional
frequencies against the stepped rod and shaft (tests/test_seed.py), mode types by energy share.
"""

import json
import pathlib

from drillopt.io.casefile import load_case
from drillopt.reduced.model import build_model, summarize

PATH = pathlib.Path(__file__).parent / "data" / "ritto2009_reference.json"


def reference() -> dict:
    s = summarize(build_model(load_case("ritto2009")))
    return s.to_dict()


if __name__ == "__main__":
    PATH.write_text(json.dumps(reference(), indent=2) + "\n")
    print(f"wrote {PATH}")
