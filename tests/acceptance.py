"""Behaviour fingerprint of the command line: what a refactoring must leave unchanged.

The fingerprint is taken through the installed ``drillopt`` console script only (no import of
the package), so that it can be taken of any version of the code, before and after a change
of layout, and compared:

    python tests/acceptance.py capture before.json [--full] [--drillopt PATH]
    python tests/acceptance.py compare before.json after.json

What it holds:

- ``drillopt modes --json`` (the seed case's model: modes, weights, hook load, f_c,cr);
- ``drillopt simulate --json``: the 20 s seed run, a steady start at another setpoint, and a
  short run with the full nonlinear forces;
- ``drillopt montecarlo --json``: 16 draws, sigma 5 kN, seed 1 (dispersions, metric moments);
- ``drillopt optimize`` and ``drillopt compare --json`` on a reduced copy of the shipped study
  (3 s runs, 2 Gauss nodes, 2 x 2 x 2 grid) for every key they print;
- with ``--full``: ``drillopt compare`` on the shipped study ``studies/robust_vs_nominal.toml``
  (the robust-versus-nominal table; about 5 minutes on two cores).

Timings, file paths and the backend are left out; everything else, floats included, must be
identical. ``tests/test_acceptance.py`` compares a fresh capture with the stored
``tests/data/acceptance_reference.json``. It was taken at commit 1d3d02e, before the package was
laid out by stage, and taken again with the batch kernel of issue 11, which changes results on
purpose: the contact ramp of compact support makes the contact force out of contact exactly 0
(it was 7e-6 N), the window metrics are accumulated inside the kernel, and the optimiser's
gradients are forward sensitivities (the same derivative summed in another order). Against the
first reference every other float agreed within 4e-12 relative, except the SCP solver's
trust-region diagnostics, which are differences of nearly equal numbers (up to 1.9e-7 relative;
the solutions within 1e-15): ``python tests/acceptance.py compare OLD NEW --rtol 4e-12``.
The quick commands were taken again with the top drive of issue 12 (new keys of
``simulate --json``: top_drive, rated_torque_n_m, rated_power_w, max_top_drive_power_w,
mean_mse_pa; every other value within 1e-9 of the old reference, the round-off of another
NumPy/SciPy build, which tests/test_acceptance.py tolerates). They were taken again for the
hook loads of issue 15 item 6: ``hook_load_n`` and ``hook_load_kn`` of ``simulate --json`` are the
model's hook load (they were w_2 - f_c), the hook-load law moves to ``hook_load_law`` (it replaces
``hook_load_min_n``, ``hook_load_max_n`` and the Monte Carlo's ``hook_load_mean_n``,
``hook_load_std_n``), ``weight_n`` is new, and the Monte Carlo's metrics gain the
``max_top_drive_power_w`` and ``mean_mse_pa`` its store keeps since store version 2; every other
value was identical to the old reference. With issue 15 item 8 (one key per quantity, SI with
the unit in the key) the reference's keys were mapped, its values left as they were:
``wob_n`` -> ``bit_force_n`` and ``flow_m3_per_s`` -> ``flow_rate_m3_per_s``; left out where the
SI key is beside them, ``mean_rop_m_per_h``, ``rop_m_per_h``, ``expected_rop_m_per_h``,
``mean_wob_kn``, ``hook_load_kn``, ``wob_kn``, ``wob_klbf``, ``rpm``, ``flow_gpm`` and
``flow_l_per_min``. A fresh capture of the quick commands equalled the mapped reference bit for
bit. The optimiser's commands were taken again after that (issues 12 and 15 item 6 in the
optimiser): new keys (the out-of-sample top-drive torque and power and their probabilities, the
MSE, ``weight_n``, ``hook_load_law``), ``hook_load_n`` the model's hook load W - f_c (it was
w_2 - f_c); every other value within 1e-9 relative, except the SCP solver's trust-region
diagnostics of its last iterations (differences of nearly equal numbers, up to 6.2e-6
relative), the solutions and E[ROP] within 1e-9. The optimiser's commands and the shipped
study's compare were taken again after issue 13 (the slow tier had not been run since): new keys
(each limit's ``unit``, ``constraint_value`` and ``active``, the optima's ``active_limits``, the
out-of-sample contact force and its probability; in the shipped compare also those of issues 12
and 15 item 6, which the earlier retake had left out of it), the shipped compare's
``hook_load_n`` the model's hook load (885.19 kN nominal, where it was w_0 = 978.00 kN, now in
``hook_load_law``); every other value within 1e-9 relative, except the SCP diagnostics of its
last iterations (up to 1.9e-7 relative); the same capture with one and with two BLAS threads.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
STUDY = ROOT / "studies" / "robust_vs_nominal.toml"
REFERENCE = ROOT / "tests" / "data" / "acceptance_reference.json"

# keys whose values depend on the machine, the clock or the caller's paths
VOLATILE = re.compile(
    r"(^|_)(time|times)(_s)?$|^(wall|build|compile|compute)_time|^(out|plot|plots|store|backend)$"
)

SMALL_STUDY = {
    r'^t_end = "30 s"': 't_end = "3 s"',
    r'^window_start = "20 s"': 'window_start = "1.5 s"',
    r"^n = 5 ": "n = 2 ",
    r"^grid = \[5, 3, 5\]": "grid = [2, 2, 2]",
    r"^slice = \[21, 21\]": "slice = [2, 2]",
    r"^out_of_sample = 200": "out_of_sample = 4",
}


def small_study(folder: Path) -> Path:
    """The shipped study, shortened by text substitution (layout-independent)."""
    text = STUDY.read_text()
    for pattern, repl in SMALL_STUDY.items():
        text, n = re.subn(pattern, repl, text, count=1, flags=re.M)
        if n != 1:
            raise SystemExit(f"acceptance: the shipped study has no line matching {pattern!r}")
    path = folder / "small.toml"
    path.write_text(text)
    return path


def strip(obj: Any) -> Any:
    """The JSON without its volatile entries."""
    if isinstance(obj, dict):
        return {k: strip(v) for k, v in obj.items() if not VOLATILE.search(k)}
    if isinstance(obj, list):
        return [strip(v) for v in obj]
    return obj


def run(exe: str, args: list[str], env: dict[str, str], cwd: Path) -> Any:
    proc = subprocess.run(
        [exe, *args], capture_output=True, text=True, env=env, cwd=cwd, check=False
    )
    if proc.returncode not in (0, 1):
        raise SystemExit(
            f"acceptance: drillopt {' '.join(args)} exited {proc.returncode}:\n"
            f"{proc.stderr[-2000:]}"
        )
    return {"exit": proc.returncode, "json": strip(json.loads(proc.stdout))}


def commands(folder: Path, full: bool) -> dict[str, list[str]]:
    study = str(small_study(folder))
    cmds = {
        "modes": ["modes", "--json"],
        "simulate_seed": ["simulate", "--json", "--quiet"],
        "simulate_steady": [
            "simulate",
            "--json",
            "--quiet",
            "--start",
            "steady",
            "--wob",
            "80 kN",
            "--rpm",
            "150",
            "--flow",
            "400 gpm",
            "--t-end",
            "10",
        ],
        "simulate_nonlinear": ["simulate", "--json", "--quiet", "--nonlinear", "--t-end", "2"],
        "montecarlo": [
            "montecarlo",
            "--json",
            "--quiet",
            "--samples",
            "16",
            "--sigma",
            "5 kN",
            "--seed",
            "1",
            "--workers",
            "1",
            "--t-end",
            "10",
        ],
        "optimize_nominal": ["optimize", study, "--nominal", "--json", "--quiet"],
        "optimize_robust_scp": [
            "optimize",
            study,
            "--robust",
            "--solver",
            "scp",
            "--json",
            "--quiet",
        ],
        "compare_small": ["compare", study, "--json", "--quiet", "--workers", "1"],
    }
    if full:
        cmds["compare_shipped"] = ["compare", str(STUDY), "--json", "--quiet", "--workers", "1"]
    return cmds


def capture(
    exe: str, full: bool, only: list[str] | None = None, compile: bool = True
) -> dict[str, Any]:
    """The fingerprint of the commands (``only`` those named); ``compile=False`` runs them on
    CasADi's virtual machine (``DRILLOPT_NO_COMPILE=1``), whose numbers are the compiled
    kernels' bit for bit (tests/test_dynamics_consistency.py, tests/test_lane_kernel.py) and
    whose name, the volatile ``backend``, the fingerprint leaves out."""
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        # the caller's code cache if it names one (the test session's), else a fresh one
        cache = os.environ.get("DRILLOPT_CACHE_DIR") or str(folder / "codegen")
        env = dict(os.environ, DRILLOPT_CACHE_DIR=cache, MPLBACKEND="Agg")
        env.pop("DRILLOPT_NO_COMPILE", None)
        if not compile:
            env["DRILLOPT_NO_COMPILE"] = "1"
        out = {}
        for name, args in commands(folder, full).items():
            if only and name not in only:
                continue
            print(f"acceptance: {name}", file=sys.stderr, flush=True)
            out[name] = run(exe, args, env, folder)
        return out


def differences(a: Any, b: Any, path: str = "", rtol: float = 0.0) -> list[str]:
    """Every place where two fingerprints differ (keys and values; floats exactly, or beyond
    ``rtol`` relative to the larger of the two when it is given)."""
    if isinstance(a, dict) and isinstance(b, dict):
        out = [f"{path}/{k}: only in the first" for k in a.keys() - b.keys()]
        out += [f"{path}/{k}: only in the second" for k in b.keys() - a.keys()]
        for k in a.keys() & b.keys():
            out += differences(a[k], b[k], f"{path}/{k}", rtol)
        return out
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return [f"{path}: lengths {len(a)} and {len(b)}"]
        return [
            d
            for i, (x, y) in enumerate(zip(a, b, strict=True))
            for d in differences(x, y, f"{path}[{i}]", rtol)
        ]
    if rtol > 0 and isinstance(a, float) and isinstance(b, float):
        if abs(a - b) <= rtol * max(abs(a), abs(b)) or (a != a and b != b):
            return []
        return [f"{path}: {a!r} != {b!r} (relative {abs(a - b) / max(abs(a), abs(b)):.1e})"]
    return [] if a == b and type(a) is type(b) else [f"{path}: {a!r} != {b!r}"]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="verb", required=True)
    c = sub.add_parser("capture", help="write the fingerprint of the installed drillopt")
    c.add_argument("out")
    c.add_argument("--full", action="store_true", help="also the shipped robust study")
    c.add_argument("--only", nargs="*", help="names of the commands to run")
    c.add_argument(
        "--drillopt",
        default=shutil.which("drillopt") or "drillopt",
        help="the console script to fingerprint",
    )
    d = sub.add_parser("compare", help="list the differences of two fingerprints")
    d.add_argument("first")
    d.add_argument("second")
    d.add_argument(
        "--rtol", type=float, default=0.0, help="floats equal within this relative difference"
    )
    args = ap.parse_args(argv)
    if args.verb == "capture":
        data = capture(args.drillopt, args.full, args.only)
        Path(args.out).write_text(json.dumps(data, indent=1, sort_keys=True) + "\n")
        print(f"acceptance: wrote {args.out}", file=sys.stderr)
        return 0
    a = json.loads(Path(args.first).read_text())
    b = json.loads(Path(args.second).read_text())
    common = a.keys() & b.keys()
    diffs = differences({k: a[k] for k in common}, {k: b[k] for k in common}, rtol=args.rtol)
    for line in diffs:
        print(line)
    print(
        f"acceptance: {len(common)} commands compared, {len(diffs)} differences"
        + (f"; only in one: {sorted(a.keys() ^ b.keys())}" if a.keys() ^ b.keys() else "")
    )
    return 1 if diffs else 0


if __name__ == "__main__":
    sys.exit(main())
