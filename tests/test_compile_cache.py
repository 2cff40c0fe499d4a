"""The code cache: where it lives, its switches, and processes that need the same library at once
(they compile it once and all get a working library)."""

from __future__ import annotations

import multiprocessing
import sys

import casadi as ca
import pytest

from drillopt.dynamics.compile import cache_dir, compiled, find_compiler

needs_compiler = pytest.mark.skipif(find_compiler() is None, reason="no C compiler")


def _tiny() -> ca.Function:
    x = ca.SX.sym("x", 3)
    # a few hundred operations: compiling takes a noticeable fraction of a second
    y = x
    for k in range(200):
        y = ca.sin(y + k) * ca.cos(y - k) + y * 1e-3
    return ca.Function("tiny_cache_test", [x], [ca.sum1(y)])


def _worker(cache: str, barrier, queue) -> None:
    import os

    os.environ["DRILLOPT_CACHE_DIR"] = cache
    fun = _tiny()
    barrier.wait(timeout=120)  # every process has started: they ask for the library together
    cf = compiled(fun)
    queue.put((cf.backend, cf.cached, cf.library, float(cf.function([1.0, 2.0, 3.0]))))


@needs_compiler
def test_concurrent_processes_compile_once(tmp_path):
    ctx = multiprocessing.get_context("spawn")
    queue = ctx.Queue()
    barrier = ctx.Barrier(3)
    procs = [ctx.Process(target=_worker, args=(str(tmp_path), barrier, queue)) for _ in range(3)]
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


def test_cache_dir_from_the_environment(tmp_path, monkeypatch):
    monkeypatch.setenv("DRILLOPT_CACHE_DIR", str(tmp_path / "mine"))
    assert cache_dir() == tmp_path / "mine"
    assert (tmp_path / "mine").is_dir()  # created


@pytest.mark.skipif(sys.platform != "linux", reason="the XDG base directories are Linux's")
def test_cache_dir_default_is_the_user_cache(tmp_path, monkeypatch):
    monkeypatch.delenv("DRILLOPT_CACHE_DIR", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert cache_dir() == tmp_path / "xdg" / "drillopt" / "codegen"
    assert cache_dir().is_dir()
    monkeypatch.delenv("XDG_CACHE_HOME")
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert cache_dir() == tmp_path / "home" / ".cache" / "drillopt" / "codegen"


@pytest.mark.parametrize("value", ["1", "yes"])
def test_no_compile_switch(tmp_path, monkeypatch, value):
    monkeypatch.setenv("DRILLOPT_CACHE_DIR", str(tmp_path))
    monkeypatch.setenv("DRILLOPT_NO_COMPILE", value)
    assert find_compiler() is None
    cf = compiled(_tiny())
    assert cf.backend == "vm" and cf.library == "" and "no C compiler" in cf.reason
    assert cf.function([1.0, 2.0, 3.0]) == _tiny()([1.0, 2.0, 3.0])
    assert list(tmp_path.iterdir()) == []  # nothing generated, nothing cached


@needs_compiler
@pytest.mark.parametrize("value", ["", "0"])
def test_no_compile_switch_off(monkeypatch, value):
    monkeypatch.setenv("DRILLOPT_NO_COMPILE", value)
    assert find_compiler() is not None
