"""Compile CasADi Functions to C once and keep the shared library on disk.

CasADi's virtual machine evaluates the per-point kernel's Hessian about ten times slower
than the same code compiled (51 points: 28.7 ms against 2.8 ms at ``-O1``, measured
here). The library's name is the hash of the generated C, the compiler and its flags, so
a changed model or kernel can never load a stale library, and concurrent processes that
compile the same kernel write the same file (the last atomic rename wins).

Cache directory: ``$GAITTUNE_CACHE`` or ``~/.cache/gaittune``. Compiler: ``$CC`` or the
first of ``cc``, ``gcc``, ``clang`` on the PATH. Without one the kernels run in CasADi's
virtual machine (slower, same results) and a warning says so.
"""

from __future__ import annotations

import hashlib
import logging
import os
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

import casadi as ca

log = logging.getLogger("gaittune.codegen")

#: ``-O1``: 18 s to compile the kernel here against 67 s at ``-O2``, and as fast to run.
FLAGS = ("-O1", "-fPIC", "-shared")


def cache_dir() -> Path:
    """Where compiled libraries are kept."""
    return Path(os.environ.get("GAITTUNE_CACHE", Path.home() / ".cache" / "gaittune"))


def _writable(folder: Path) -> Path:
    """``folder``, created if need be, or a per-user temporary folder when it cannot be
    written (a read-only home): a warning says which."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
        if os.access(folder, os.W_OK):
            return folder
    except OSError:
        pass
    fallback = Path(tempfile.gettempdir()) / f"gaittune-cache-{os.getuid()}"
    fallback.mkdir(parents=True, exist_ok=True)
    log.warning("cache %s is not writable; compiled kernels go to %s", folder, fallback)
    return fallback


def find_compiler() -> str | None:
    """The C compiler to use, or ``None`` when there is none."""
    env = os.environ.get("CC")
    if env:
        return shutil.which(env)
    for name in ("cc", "gcc", "clang"):
        path = shutil.which(name)
        if path:
            return path
    return None


def compile_functions(
    functions: tuple[ca.Function, ...], name: str
) -> tuple[ca.Function, ...] | None:
    """The same Functions, compiled and loaded from the disk cache.

    The loaded Functions have finite-difference derivatives only, so that CasADi can
    *build* derivative graphs through them; the gait problem builds one (IPOPT's
    interface asks for the Lagrangian's gradient) and never evaluates it, since every
    derivative it uses is a compiled kernel of its own.

    Returns ``None`` (and logs a warning) when no C compiler is available; raises
    ``RuntimeError`` with the compiler's message when compilation fails.
    """
    compiler = find_compiler()
    if compiler is None:
        log.warning("no C compiler found ($CC, cc, gcc, clang): %s runs uncompiled", name)
        return None
    cg = ca.CodeGenerator(f"{name}.c", {"with_header": False})
    for f in functions:
        cg.add(f)
    source = cg.dump()
    key = hashlib.sha256(
        "\n".join([source, os.path.basename(compiler), *FLAGS, ca.CasadiMeta.version()]).encode()
    ).hexdigest()[:20]
    library = _writable(cache_dir()) / f"{name}-{key}.so"
    if not library.exists():
        log.info("compiling %s (once per model and version, about 20 s)", name)
        t0 = time.perf_counter()
        with tempfile.TemporaryDirectory(dir=library.parent) as tmp:
            c_file = Path(tmp) / f"{name}.c"
            c_file.write_text(source)
            built = Path(tmp) / library.name
            run = subprocess.run(
                [compiler, *FLAGS, str(c_file), "-o", str(built), "-lm"],
                capture_output=True,
                text=True,
            )
            if run.returncode != 0:
                raise RuntimeError(f"compiling {name} failed:\n{run.stderr[-2000:]}")
            os.replace(built, library)
        log.info("compiled %s in %.1f s: %s", name, time.perf_counter() - t0, library)
    return tuple(ca.external(f.name(), str(library), {"enable_fd": True}) for f in functions)
