"""What the verbs share: reading values with units, the case argument, progress, JSON."""

from __future__ import annotations

import argparse
import json
import math
import sys
import time

from drillopt.io.case import Case


def load_case_arg(case_arg: str, refine: int) -> Case:
    from drillopt.io.casefile import load_case

    case = load_case(case_arg)
    return case.refined(refine) if refine != 1 else case


def parse_seconds(text: str, option: str) -> float:
    """A time in seconds: a plain number, or a quantity with a time unit."""
    from drillopt.io.units import UnitError, parse_quantity

    try:
        value = float(text)
    except ValueError:
        value = parse_quantity(text, "s", option, example="0.5 s")
    if not (math.isfinite(value) and value > 0):
        raise UnitError(f"{option}: got {text!r}, expected a time > 0 s, for example 0.5")
    return value


def parse_force(text: str, option: str) -> float:
    from drillopt.io.units import UnitError, parse_quantity

    value = parse_quantity(text, "N", option, example="100 kN")
    if value < 0:
        raise UnitError(f"{option}: got {text!r}, expected a force >= 0, for example '100 kN'")
    return value


def parse_rotary_speed(text: str) -> float:
    """--rpm: a plain number is rpm; otherwise any angular speed."""
    from drillopt.io.units import UnitError, parse_quantity

    try:
        float(text)
    except ValueError:
        value = parse_quantity(text, "rad/s", "--rpm", example="120 rpm")
    else:
        value = parse_quantity(f"{text} rpm", "rad/s", "--rpm", example="120")
    if not value > 0:
        raise UnitError(f"--rpm: got {text!r}, expected a rotary speed > 0, for example 120")
    return value


def parse_inlet_velocity(text: str, case: Case) -> float:
    """--flow: a volumetric flow rate (U_i = Q / A_i of the top section) or a velocity."""
    from drillopt.io.units import UnitError, parse_quantity

    area = case.sections[0].inner_area
    try:
        value = parse_quantity(text, "m^3/s", "--flow", example="500 gpm") / area
    except UnitError as err_flow:
        try:
            value = parse_quantity(text, "m/s", "--flow", example="1.5 m/s")
        except UnitError:
            raise UnitError(
                f"{err_flow}; or an inlet velocity (units of m/s), for example '1.5 m/s'"
            ) from None
    if value < 0:
        raise UnitError(f"--flow: got {text!r}, expected a flow rate >= 0, for example '500 gpm'")
    return value


class RunProgress:
    """Simulated time, share and wall rate on stderr: one updated line on a terminal, a line
    every few seconds otherwise; silent for runs shorter than ``delay`` seconds of wall time."""

    def __init__(self, stream, delay: float = 0.5) -> None:
        self.stream = stream
        self.tty = bool(getattr(stream, "isatty", lambda: False)())
        self.start = time.perf_counter()
        self.delay = delay
        self.interval = 0.2 if self.tty else 5.0
        self.last = None
        self.shown = False

    def __call__(self, t: float, t_end: float) -> None:
        now = time.perf_counter()
        wall = now - self.start
        done = t >= t_end * (1 - 1e-12)
        if wall < self.delay and not (done and self.shown):
            return
        if self.last is not None and now - self.last < self.interval and not done:
            return
        self.last = now
        rate = t / wall if wall > 0 else float("inf")
        line = (
            f"simulated {t:8.3f} / {t_end:g} s ({100 * t / t_end:5.1f} %), "
            f"{rate:8.2f} simulated s per wall s, {wall:6.1f} s wall"
        )
        if self.tty:
            self.stream.write("\r" + line + ("\n" if done else ""))
        else:
            self.stream.write(line + "\n")
        self.stream.flush()
        self.shown = True

    def close(self) -> None:
        """End an unfinished terminal line (after an error)."""
        if self.tty and self.shown:
            self.stream.write("\n")
            self.stream.flush()
            self.shown = False


class RealisationProgress:
    """Realisations done, rate and ETA on stderr (one updated line on a terminal)."""

    def __init__(self, stream, start_done: int = 0) -> None:
        self.stream = stream
        self.tty = bool(getattr(stream, "isatty", lambda: False)())
        self.start = time.perf_counter()
        self.start_done = start_done
        self.last = 0.0
        self.shown = False

    def __call__(self, done: int, total: int, elapsed: float) -> None:
        now = time.perf_counter()
        if not self.tty and now - self.last < 5.0 and done < total:
            return
        self.last = now
        wall = now - self.start
        new = done - self.start_done
        rate = new / wall if wall > 0 else 0.0
        eta = (total - done) / rate if rate > 0 else math.inf
        width = 30
        fill = int(width * done / total)
        line = (
            f"[{'#' * fill}{'.' * (width - fill)}] {done}/{total} realisations, "
            f"{rate:5.2f} /s, ETA {eta:6.0f} s, {wall:6.0f} s wall"
        )
        self.stream.write(("\r" + line) if self.tty else line + "\n")
        if self.tty and done >= total:
            self.stream.write("\n")
        self.stream.flush()
        self.shown = True

    def close(self) -> None:
        if self.tty and self.shown:
            self.stream.write("\n")
            self.stream.flush()


def finite_or_none(value):
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def json_clean(obj):
    if isinstance(obj, dict):
        return {k: json_clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_clean(v) for v in obj]
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if hasattr(obj, "tolist"):
        return json_clean(obj.tolist())
    return obj


def load_study_arg(path: str):
    from drillopt.optim.study import load_study
    from drillopt.reduced.model import build_model

    study = load_study(path)
    # the dynamics refuse buckled setpoints: check the bit-force bound against the model's
    from drillopt.reduced.critical import CriticalBitForce

    crit = CriticalBitForce(build_model(study.case), study.inlet_velocity.upper * 1.05)
    return load_study(path, critical_bit_force=crit)


def say_to_stderr(quiet: bool):
    def say(msg: str) -> None:
        if not quiet:
            print(f"drillopt: {msg}", file=sys.stderr, flush=True)

    return say


def emit(data: dict, args: argparse.Namespace, text) -> None:
    """Write ``data`` to --out, print it with --json, else print ``text()``."""
    if args.out:
        with open(args.out, "w") as fh:
            json.dump(data, fh, indent=2)
    print(json.dumps(data, indent=2) if args.json else text())


def add_model_arguments(parser: argparse.ArgumentParser) -> None:
    """--nonlinear/--no-nonlinear and --kinematics (default None: the case's [model] table)."""
    from drillopt.fe.nonlinear import KINEMATICS

    parser.add_argument(
        "--nonlinear",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="switch on (--no-nonlinear: off) the full nonlinear forces f_ke and f_se "
        "(default: the case's model.nonlinear_forces)",
    )
    parser.add_argument(
        "--kinematics",
        choices=KINEMATICS,
        default=None,
        help="kinematics of the nonlinear forces (default the case's model.kinematics; see "
        "drillopt.fe.nonlinear)",
    )


def add_case_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "case",
        nargs="?",
        default="ritto2009",
        help="built-in case name or path to a case TOML file (default ritto2009)",
    )
    parser.add_argument(
        "--refine",
        type=int,
        default=1,
        metavar="K",
        help="multiply every section's element count by K",
    )
