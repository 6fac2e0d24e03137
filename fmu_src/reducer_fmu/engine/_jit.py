"""One place that decides how the hot loop is compiled.

``njit`` compiles with numba and caches the machine code on disk, so a second
process starts without recompiling. With ``NUMBA_DISABLE_JIT=1`` numba returns
the plain Python functions and the same code runs uncompiled.

Why the cache lives in a folder named after the engine's source hash: numba
validates a cached function only against its *own* file's timestamp, not
against the compiled functions it inlines from other files. After an edit to
``laws.py`` a cached ``stepping.advance`` would silently keep the old law.
Keying the folder (``$REDUCER_FMU_CACHE`` or ``~/.cache/reducer_fmu``, then
``numba-<hash of every engine source>``) makes any source change start a fresh
cache. An explicit ``NUMBA_CACHE_DIR`` from the user is respected as it is.
"""
import hashlib
import os
from pathlib import Path

import numba
from numba import njit as _numba_njit

_HERE = Path(__file__).resolve().parent


def _engine_tag() -> str:
    h = hashlib.sha256()
    for p in sorted(_HERE.glob("*.py")):
        h.update(p.name.encode())
        h.update(p.read_bytes())
    return h.hexdigest()[:16]


def cache_root() -> str:
    return os.environ.get("REDUCER_FMU_CACHE") or os.path.join(
        os.path.expanduser("~"), ".cache", "reducer_fmu")


CACHE_DIR = os.environ.get("NUMBA_CACHE_DIR") or os.path.join(cache_root(), f"numba-{_engine_tag()}")


def njit(fn=None, **kw):
    opts = {"cache": True, "nogil": True}
    opts.update(kw)

    def decorate(f):
        saved = numba.config.CACHE_DIR
        numba.config.CACHE_DIR = CACHE_DIR  # read once, when the dispatcher's cache is created
        try:
            return _numba_njit(**opts)(f)
        finally:
            numba.config.CACHE_DIR = saved

    return decorate if fn is None else decorate(fn)
