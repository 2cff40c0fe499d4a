"""The code cache under concurrency: processes that need the same library compile it once."""

from __future__ import annotations

import multiprocessing

import casadi as ca
import pytest

from drillopt.dynamics.compile import compiled, find_compiler

pytestmark = pytest.mark.skipif(find_compiler() is None, reason="no C compiler")


def _tiny() -> ca.Function:
    x = ca.SX.sym("x", 3)
    # a few hundred operations: compiling takes a noticeable fraction of a second
    y = x
    for k in range(200):
        y = ca.sin(y + k) * ca.cos(y - k) + y * 1e-3
    return ca.Function("tiny_cache_test", [x], [ca.sum1(y)])


def _worker(cache: str, queue) -> None:
    import os

    os.environ["DRILLOPT_CACHE_DIR"] = cache
    cf = compiled(_tiny())
    queue.put((cf.backend, cf.cached, cf.library, float(cf.function([1.0, 2.0, 3.0]))))


def test_concurrent_processes_compile_once(tmp_path):
    ctx = multiprocessing.get_context("spawn")
    queue = ctx.Queue()
    procs = [ctx.Process(target=_worker, args=(str(tmp_path), queue)) for _ in range(3)]
    for p in procs:
        p.start()
    out = [queue.get(timeout=120) for _ in procs]
    for p in procs:
        p.join(timeout=60)
        assert p.exitcode == 0
    assert all(backend == "compiled" for backend, *_ in out)
    # exactly one process compiled; the others waited for the lock and loaded its library
    assert sorted(cached for _, cached, _, _ in out) == [False, True, True]
    assert len({lib for _, _, lib, _ in out}) == 1
    assert len(list(tmp_path.glob("*/*.so"))) == 1
    expected = float(_tiny()([1.0, 2.0, 3.0]))
    assert all(value == expected for *_, value in out)
