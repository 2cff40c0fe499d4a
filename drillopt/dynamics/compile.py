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
"""

from __future__ import annotations

import hashlib
import logging
import os
import platform
import shutil
import subprocess
import tempfile
import time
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
    else ``codegen`` in the user's cache directory for drillopt."""
    default = Path(user_cache_dir("drillopt", appauthor=False)) / "codegen"
    d = Path(os.environ.get("DRILLOPT_CACHE_DIR", default))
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


def find_compiler() -> str | None:
    """Path of the C compiler ($CC, cc, gcc or clang), or None."""
    if os.environ.get("DRILLOPT_NO_COMPILE", "") not in ("", "0"):
        return None
    for cand in (os.environ.get("CC"), "cc", "gcc", "clang"):
        if cand and shutil.which(cand):
            return shutil.which(cand)
    return None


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


def compiled(fun: ca.Function, compiler: str | None = "auto") -> CompiledFunction:
    """Compile ``fun`` to C (cached), or fall back to the virtual machine.

    Parameters
    ----------
    fun : casadi.Function
        Any code-generatable Function.
    compiler : str or None
        "auto" finds one (:func:`find_compiler`); None forces the virtual machine.

    Returns
    -------
    CompiledFunction
    """
    cc = find_compiler() if compiler == "auto" else compiler
    if cc is None:
        return CompiledFunction(fun, "vm", reason="no C compiler found")
    t0 = time.perf_counter()
    code = generate_code(fun)
    salt = "\0".join([" ".join(CFLAGS), cc, machine_fingerprint(), ca.__version__])
    key = hashlib.sha256((code + "\0" + salt).encode()).hexdigest()[:32]
    folder = cache_dir() / key
    lib = folder / f"{fun.name()}.so"
    if lib.exists():
        return CompiledFunction(ca.external(fun.name(), str(lib)), "compiled", 0.0, True, str(lib))
    folder.mkdir(parents=True, exist_ok=True)
    # one compiler per cache entry: the processes that wait here load the library it wrote
    with FileLock(folder / ".lock"):
        if lib.exists():
            fn = ca.external(fun.name(), str(lib))
            return CompiledFunction(fn, "compiled", 0.0, True, str(lib))
        return _compile(fun, code, cc, folder, lib, t0)


def _compile(fun: ca.Function, code: str, cc: str, folder: Path, lib: Path, t0: float):
    src = folder / f"{fun.name()}.c"
    src.write_text(code)
    tmp_lib = folder / f".{fun.name()}.{os.getpid()}.so"
    try:
        subprocess.run(
            [cc, *CFLAGS, str(src), "-o", str(tmp_lib), "-lm"],
            check=True,
            capture_output=True,
            text=True,
        )
    except (subprocess.CalledProcessError, OSError) as err:
        msg = getattr(err, "stderr", "") or str(err)
        log.warning("compiling %s failed, using the CasADi virtual machine: %s", fun.name(), msg)
        return CompiledFunction(fun, "vm", reason=f"compilation failed: {msg[:500]}")
    os.replace(tmp_lib, lib)  # atomic: concurrent processes never load a half-written library
    elapsed = time.perf_counter() - t0
    return CompiledFunction(ca.external(fun.name(), str(lib)), "compiled", elapsed, False, str(lib))
