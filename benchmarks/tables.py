"""What the benchmarks share: the best of N timings and the printed table."""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from typing import Any


def best(fn: Callable[[], Any], repeat: int) -> tuple[float, Any]:
    """(the shortest wall time of ``repeat`` calls of fn, the last call's result)."""
    shortest, out = float("inf"), None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        shortest = min(shortest, time.perf_counter() - t0)
    return shortest, out


def print_table(rows: Sequence[tuple[str, str, str]], rule: bool = False) -> None:
    """Rows (quantity, value, note) as aligned columns, with a rule under the header if asked."""
    w0 = max(len(r[0]) for r in rows)
    w1 = max(len(r[1]) for r in rows)
    print(f"{'quantity':<{w0}}  {'value':>{w1}}  note")
    if rule:
        print(f"{'-' * w0}  {'-' * w1}  {'-' * 40}")
    for name, value, note in rows:
        print(f"{name:<{w0}}  {value:>{w1}}  {note}")
