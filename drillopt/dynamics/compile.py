"""Compile CasADi Functions to C, cached by a hash of the generated code.

:func:`compiled` generates C for a Function with CasADi's code generator, compiles it with the
machine's C compiler into ``<cache>/<key>/<name>.so`` and loads it with ``casadi.external``; the
key is a hash of the generated code, the compiler and its flags, CasADi's version and the
machine's fingerprint (:func:`machine_fingerprint`). A second call with the same code loads the
cached library without compiling. When no compiler is found (or ``DRILLOPT_NO_COMPILE=1``), or
compiling fails, it returns the Function itself, evaluated by CasADi's virtual machine, and says so
in ``CompiledFunction.backend``.

The cache directory is ``$DRILLOPT_CACHE_DIR`` or ``codegen`` in the user's cache directory
(``platformdirs.user_cache_dir("drillopt", appauthor=False)``: ``~/.cache/drillopt``, or
``$XDG_CACHE_HOME/drillopt``, on Linux; ``~/Library/Caches/drillopt`` on macOS;
``%LOCALAPPDATA%\\drillopt\\Cache`` on Windows). Processes that need the same library at the same
time (the workers of a Monte Carlo study) take a lock on its cache entry (``filelock``, on every
platform): one compiles, the others wait for it and load its library.

``$DRILLOPT_OPT_LEVEL`` (-O0 to -O3) replaces the -O3 of :data:`CFLAGS`
(:func:`optimisation_level`): faster compiling, the same numbers, slower runs.

Faults of the cache: a library is compiled under a temporary name and renamed into place, beside
a record of its SHA-256 (``<name>.so.sha256``), so a crashed build never leaves a half-written
library under the final name. A library is loaded only if its bytes match the record (checked
before the loader maps it: a truncated library can kill the process instead of raising), it loads
and it holds the Function's signature; otherwise it is removed and rebuilt once, with a warning
naming it, and if the rebuild fails too the Function runs on the virtual machine. A cache that
cannot be written (a folder that cannot be created, a read-only folder, a file in its place) still
serves the libraries it holds; new ones are compiled into ``drillopt-codegen-<uid>`` in the
temporary directory (a folder only this user can write), or, if that fails too, the Function runs
on the virtual machine: one warning per process for each cache folder, not one per Function.
"""

from __future__ import annotations

import errno
import functools
import hashlib
import logging
import os
import platform
import shutil
import stat
import subprocess
import tempfile
import time
import uuid
from dataclasses import dataclass
from pathlib import Path

import casadi as ca
from filelock import FileLock
from platformdirs import user_cache_dir

log = logging.getLogger(__name__)

#: Flags of the C compiler (part of the cache key). -march=native tunes for this processor
#: (the cache key holds a fingerprint of it); -ffp-contract=off keeps IEEE rounding identical to
#: CasADi's virtual machine (no fused multiply-add); no -ffast-math, so NaN stays NaN.
CFLAGS = (
    "-O3",
    "-march=native",
    "-ffp-contract=off",
    "-fPIC",
    "-shared",
    "-fvisibility=hidden",
    "-DGCC_HASCLASSVISIBILITY",
    "-fno-semantic-interposition",
)

#: The optimisation levels ``$DRILLOPT_OPT_LEVEL`` may give (:func:`optimisation_level`).
OPT_LEVELS = ("-O0", "-O1", "-O2", "-O3")


def optimisation_level() -> str:
    """The C compiler's optimisation level in place of the -O3 of :data:`CFLAGS`:
    ``$DRILLOPT_OPT_LEVEL`` (one of :data:`OPT_LEVELS`), -O3 when it is unset or empty.

    The flags are part of the cache key, so each level has libraries of its own. Every level
    gives the same numbers (-ffp-contract=off, no -ffast-math: the compiler keeps IEEE
    semantics; the lane kernels and the rollout give the virtual machine's bits at -O0 and -O1,
    measured with GCC 12); a lower one compiles faster (a lane kernel of 1.7 MB: 10.6 s at -O3,
    3.9 s at -O1) and runs slower. Functions compiled with a level of their own (the setup and
    the start of a run: -O1) keep it.

    Raises
    ------
    ValueError
        For another value, naming the variable, the value and the levels expected.
    """
    value = os.environ.get("DRILLOPT_OPT_LEVEL", "").strip()
    if value == "":
        return "-O3"
    if value not in OPT_LEVELS:
        raise ValueError(
            f"DRILLOPT_OPT_LEVEL: got {value!r}, expected one of {', '.join(OPT_LEVELS)} (the C "
            "compiler's optimisation level; unset: -O3)"
        )
    return value


def compiler_flags(flags: tuple[str, ...] = ()) -> tuple[str, ...]:
    """:data:`CFLAGS` with -O3 replaced by :func:`optimisation_level`, then ``flags``."""
    level = optimisation_level()
    return (*(level if f == "-O3" else f for f in CFLAGS), *flags)


#: Cache folders this process found it cannot write, and why: tried once, then skipped.
_UNWRITABLE: dict[Path, str] = {}
#: Faults this process has reported, by (cause, cache folder): each is logged once, not once
#: per compiled Function.
_REPORTED: set[tuple[str, Path]] = set()
#: Why a library without a checksum record is rebuilt (not a fault: no warning).
_NO_RECORD = "no checksum record (built by an earlier drillopt)"


@dataclass
class CompiledFunction:
    """A Function ready to call, and how it came to be.

    Attributes
    ----------
    function : casadi.Function
        The compiled (external) Function, or the original on the virtual machine.
    backend : str
        "compiled" or "vm".
    compile_time_s : float
        Code generation plus compilation time (0 when loaded from the cache).
    cached : bool
        True if the library came from the cache.
    library : str
        Path of the shared library ("" on the virtual machine).
    reason : str
        Why the virtual machine is used, if it is.
    """

    function: ca.Function
    backend: str
    compile_time_s: float = 0.0
    cached: bool = False
    library: str = ""
    reason: str = ""


def cache_dir() -> Path:
    """The code-generation cache directory (created if missing): ``$DRILLOPT_CACHE_DIR`` if set,
    else ``codegen`` in the user's cache directory for drillopt.

    Raises
    ------
    OSError
        If it cannot be created (:func:`compiled` then compiles into a temporary folder).
    """
    d = _configured_root()
    d.mkdir(parents=True, exist_ok=True)
    return d


def machine_fingerprint() -> str:
    """Processor model and instruction-set flags (a library built with -march=native runs only on
    a processor like the one that built it)."""
    info = platform.machine() + platform.processor()
    try:
        text = Path("/proc/cpuinfo").read_text()
        for line in text.splitlines():
            if line.startswith(("model name", "flags", "Features")):
                info += line
                if line.startswith(("flags", "Features")):
                    break
    except OSError:
        pass
    return hashlib.sha256(info.encode()).hexdigest()[:16]


@functools.cache
def cpu_flags() -> frozenset[str]:
    """The processor's instruction-set flags (``flags`` or ``Features`` of /proc/cpuinfo; empty
    where there is none)."""
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        return frozenset()
    for line in text.splitlines():
        if line.startswith(("flags", "Features")):
            return frozenset(line.partition(":")[2].split())
    return frozenset()


def find_compiler() -> str | None:
    """Path of the C compiler ($CC, cc, gcc or clang), or None."""
    if os.environ.get("DRILLOPT_NO_COMPILE", "") not in ("", "0"):
        return None
    for cand in (os.environ.get("CC"), "cc", "gcc", "clang"):
        if cand and shutil.which(cand):
            return shutil.which(cand)
    return None


@functools.cache
def compiler_family(cc: str) -> str:
    """ "gcc", "clang" or "other": what ``cc --version`` says the compiler is."""
    try:
        out = subprocess.run([cc, "--version"], capture_output=True, text=True, timeout=30)
    except (OSError, subprocess.SubprocessError):
        return "other"
    text = (out.stdout + out.stderr).lower()
    if "clang" in text:
        return "clang"
    if "free software foundation" in text or "gcc" in text:
        return "gcc"
    return "other"


def generate_code(fun: ca.Function) -> str:
    """C source of ``fun`` from CasADi's code generator."""
    with tempfile.TemporaryDirectory() as tmp:
        name = f"{fun.name()}.c"
        cg = ca.CodeGenerator(name, {"with_header": False})
        cg.add(fun)
        cwd = os.getcwd()
        try:
            os.chdir(tmp)
            cg.generate()
        finally:
            os.chdir(cwd)
        return (Path(tmp) / name).read_text()


def compiled(
    fun: ca.Function,
    compiler: str | None = "auto",
    code: str | None = None,
    flags: tuple[str, ...] = (),
    fallback: str = "the CasADi virtual machine",
) -> CompiledFunction:
    """Compile ``fun`` to C (cached), or fall back to the virtual machine.

    A cached library is loaded only if its bytes match the checksum recorded when it was built
    and it holds ``fun``'s signature; otherwise it is removed and rebuilt once. When the cache
    cannot be written, the library is built in a private temporary folder instead, or ``fun``
    runs on the virtual machine; each such fault is logged once per process.

    Parameters
    ----------
    fun : casadi.Function
        Any code-generatable Function.
    compiler : str or None
        "auto" finds one (:func:`find_compiler`); None forces the virtual machine.
    code : str, optional
        C source to compile instead of CasADi's generated code: it must define ``fun``'s name
        with CasADi's calling convention and ``fun``'s signature (checked when it is loaded);
        the fallback is still ``fun`` on the virtual machine.
    flags : tuple of str
        Compiler flags added to :data:`CFLAGS` (part of the cache key); the level of -O3 in
        :data:`CFLAGS` is ``$DRILLOPT_OPT_LEVEL``'s (:func:`optimisation_level`).
    fallback : str
        What the caller uses when this cannot be compiled, for the warnings (the returned
        Function is ``fun`` on the virtual machine either way).

    Returns
    -------
    CompiledFunction
    """
    cc = find_compiler() if compiler == "auto" else compiler
    if cc is None:
        return CompiledFunction(fun, "vm", reason="no C compiler found")
    cflags = compiler_flags(flags)  # a bad $DRILLOPT_OPT_LEVEL is refused before any work
    t0 = time.perf_counter()
    code = generate_code(fun) if code is None else code
    salt = "\0".join([" ".join(cflags), cc, machine_fingerprint(), ca.__version__])
    key = hashlib.sha256((code + "\0" + salt).encode()).hexdigest()[:32]
    root = _configured_root()
    lib = root / key / f"{fun.name()}.so"
    problem = ""
    if _exists(lib):
        # no lock and no write: a read-only cache still serves the libraries it holds
        fn, problem = _load(fun, lib)
        if fn is not None:
            return CompiledFunction(fn, "compiled", 0.0, True, str(lib))
    if root not in _UNWRITABLE:
        try:
            return _build(fun, code, cc, root / key, t0, cflags, fallback)
        except OSError as err:
            note = f"; its library {lib} is unusable: {problem}" if problem else ""
            _UNWRITABLE[root] = f"{err}{note}"
    spare_path = _spare_path()
    spare = _private_folder(spare_path)
    if spare is not None:
        _warn_once(
            ("spare", root),
            "the code cache %s cannot be written (%s); compiling into %s instead "
            "(set DRILLOPT_CACHE_DIR to a writable folder)",
            root,
            _UNWRITABLE[root],
            spare,
        )
        try:
            return _build(fun, code, cc, spare / key, t0, cflags, fallback)
        except OSError as err:
            _UNWRITABLE[spare] = str(err)
    _warn_once(
        ("vm", root),
        "the code cache %s cannot be written (%s), nor the temporary folder %s (%s); "
        "using the CasADi virtual machine",
        root,
        _UNWRITABLE[root],
        spare_path,
        _UNWRITABLE[spare_path],
    )
    return CompiledFunction(fun, "vm", reason=f"no writable code cache: {_UNWRITABLE[root]}")


def _configured_root() -> Path:
    default = Path(user_cache_dir("drillopt", appauthor=False)) / "codegen"
    return Path(os.environ.get("DRILLOPT_CACHE_DIR", default))


def _spare_path() -> Path:
    """The per-user folder in the temporary directory used when the cache cannot be written."""
    user = str(os.getuid()) if hasattr(os, "getuid") else "user"  # Windows: %TEMP% is per user
    return Path(tempfile.gettempdir()) / f"drillopt-codegen-{user}"


def _private_folder(path: Path) -> Path | None:
    """``path``, created if missing, if it is a folder that only this user can write; else None.

    A shared temporary directory lets anyone create a folder of this name first and place a
    library in it that this process would load: such a folder is refused.
    """
    if path in _UNWRITABLE:
        return None
    try:
        path.mkdir(mode=0o700, parents=True, exist_ok=True)
        info = path.lstat()
        foreign = hasattr(os, "getuid") and (
            info.st_uid != os.getuid() or info.st_mode & (stat.S_IWGRP | stat.S_IWOTH)
        )
        if not stat.S_ISDIR(info.st_mode) or foreign:
            raise PermissionError(errno.EACCES, "not a private folder of this user", str(path))
    except OSError as err:
        _UNWRITABLE[path] = str(err)
        return None
    return path


def _warn_once(cause: tuple[str, Path], message: str, *args: object) -> None:
    if cause not in _REPORTED:
        _REPORTED.add(cause)
        log.warning(message, *args)


def _exists(path: Path) -> bool:
    try:
        return path.exists()
    except OSError:  # a folder on the way that this user may not search
        return False


def _record(lib: Path) -> Path:
    """The file that holds the SHA-256 of ``lib``'s bytes, written when ``lib`` was built."""
    return lib.with_name(lib.name + ".sha256")


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _one_line(text: str, limit: int = 300) -> str:
    return " ".join(str(text).split())[:limit]


def _load(fun: ca.Function, lib: Path) -> tuple[ca.Function | None, str]:
    """The Function in ``lib``, or None and why it cannot be used.

    The checksum comes before the loader: mapping a truncated library can kill the process
    (SIGBUS) instead of raising.
    """
    try:
        recorded = _record(lib).read_text().strip()
    except FileNotFoundError:
        return None, _NO_RECORD
    except OSError as err:
        return None, f"its checksum record cannot be read: {err}"
    try:
        actual = _digest(lib)
    except OSError as err:
        return None, f"it cannot be read: {err}"
    if actual != recorded:
        return None, "truncated or corrupt: its SHA-256 differs from the one recorded at build"
    try:
        ext = ca.external(fun.name(), str(lib))
    except RuntimeError as err:
        return None, f"loading it failed: {_one_line(err)}"
    same = (
        ext.n_in() == fun.n_in()
        and ext.n_out() == fun.n_out()
        and all(ext.sparsity_in(i) == fun.sparsity_in(i) for i in range(fun.n_in()))
        and all(ext.sparsity_out(i) == fun.sparsity_out(i) for i in range(fun.n_out()))
    )
    if not same:
        return None, f"it does not hold the signature of {fun.name()}"
    return ext, ""


def _remove(lib: Path) -> None:
    # the library before its record: a reader never finds a record without its library's bytes
    lib.unlink(missing_ok=True)
    _record(lib).unlink(missing_ok=True)


def _build(
    fun: ca.Function,
    code: str,
    cc: str,
    folder: Path,
    t0: float,
    cflags: tuple[str, ...] = CFLAGS,
    fallback: str = "the CasADi virtual machine",
) -> CompiledFunction:
    """The library of ``fun`` in the cache entry ``folder``: loaded if another process built it,
    else (re)built. Raises OSError when ``folder`` cannot be written."""
    lib = folder / f"{fun.name()}.so"
    folder.mkdir(parents=True, exist_ok=True)
    # one compiler per cache entry: the processes that wait here load the library it wrote
    with FileLock(folder / ".lock"):
        problem = ""
        if lib.exists():
            fn, problem = _load(fun, lib)
            if fn is not None:
                return CompiledFunction(fn, "compiled", 0.0, True, str(lib))
            _remove(lib)
        return _compile(fun, code, cc, lib, t0, problem, cflags, fallback)


def _compile(
    fun: ca.Function,
    code: str,
    cc: str,
    lib: Path,
    t0: float,
    problem: str,
    cflags: tuple[str, ...] = CFLAGS,
    fallback: str = "the CasADi virtual machine",
) -> CompiledFunction:
    """Compile ``code`` into ``lib`` (the caller holds the entry's lock). ``problem`` says why a
    library that was there has been removed ("" if there was none)."""
    name = fun.name()
    src = lib.with_suffix(".c")
    src.write_text(code)
    tmp = lib.with_name(f".{name}.{os.getpid()}.{uuid.uuid4().hex[:8]}.tmp")
    tmp_record = tmp.with_name(tmp.name + ".sha256")
    try:
        subprocess.run(
            [cc, *cflags, str(src), "-o", str(tmp), "-lm"],
            check=True,
            capture_output=True,
            text=True,
        )
    except (subprocess.CalledProcessError, OSError) as err:
        tmp.unlink(missing_ok=True)
        msg = getattr(err, "stderr", "") or str(err)
        if problem and problem != _NO_RECORD:
            log.warning(
                "the cached library %s was unusable (%s) and rebuilding it failed (%s); using %s",
                lib,
                problem,
                _one_line(msg),
                fallback,
            )
        else:
            log.warning("compiling %s failed, using %s: %s", name, fallback, msg)
        return CompiledFunction(fun, "vm", reason=f"compilation failed: {msg[:500]}")
    try:
        # the record, then the library, each renamed atomically: a crashed or concurrent build
        # never leaves a half-written library under the final name
        tmp_record.write_text(_digest(tmp) + "\n")
        os.replace(tmp_record, _record(lib))
        os.replace(tmp, lib)
    finally:
        tmp.unlink(missing_ok=True)
        tmp_record.unlink(missing_ok=True)
    fn, bad = _load(fun, lib)
    if fn is None:
        _remove(lib)
        log.warning(
            "the library %s %s cannot be used (%s); using %s",
            lib,
            "rebuilt after a fault" if problem else "just built",
            bad,
            fallback,
        )
        return CompiledFunction(fun, "vm", reason=f"the library built cannot be used: {bad}")
    if problem == _NO_RECORD:
        log.info("rebuilt %s: %s", lib, problem)
    elif problem:
        log.warning("the cached library %s was unusable (%s); rebuilt it", lib, problem)
    elapsed = time.perf_counter() - t0
    return CompiledFunction(fn, "compiled", elapsed, False, str(lib))
