"""One place that decides how the hot loop is compiled.

``njit`` compiles with numba and caches the machine code next to the sources
(``__pycache__``), so a second process starts without recompiling. With
``NUMBA_DISABLE_JIT=1`` in the environment numba returns the plain Python
functions and the same code runs uncompiled.
"""
from numba import njit as _numba_njit


def njit(fn=None, **kw):
    opts = {"cache": True, "nogil": True}
    opts.update(kw)
    if fn is None:
        return lambda f: _numba_njit(**opts)(f)
    return _numba_njit(**opts)(fn)
