"""The numba reference kernel's view of the packed model buffers (layout.py).

Two costs made a tuple of 49 numpy arrays slow in the hot loop: unboxing each
array when Python calls a compiled function, and reference counting each
array every time the tuple is handed to a compiled function that is not
inlined (about 600 ns per call, seven calls per integrator step). The model
therefore also keeps its arrays packed into one float64 and one int64 buffer;
compiled entry points take ``(F, I)`` and rebuild the tuple inside compiled
code as raw views (``numba.carray`` on the buffers' memory) that carry no
reference count. The views are valid while ``F`` and ``I`` are alive, i.e.
for the duration of the compiled call that received them.

The layout is :mod:`layout`'s (the C core reads the same buffers).
"""
from __future__ import annotations

import numpy as np
from numba import carray, types
from numba.core import config as numba_config
from numba.core import cgutils
from numba.extending import intrinsic

from ._jit import njit
from .layout import N_FIELDS, pack  # noqa: F401
from .model import ModelArrays


@intrinsic
def _as_pointer(typingctx, address):
    """Integer address -> void pointer (for numba.carray)."""
    sig = types.voidptr(address)

    def codegen(context, builder, signature, args):
        return builder.inttoptr(args[0], cgutils.voidptr_t)

    return sig, codegen


@njit
def _f(F, I, k):
    return carray(_as_pointer(F.ctypes.data + 8 * I[3 * k]), I[3 * k + 1], np.float64)


@njit
def _f2(F, I, k, ncol):
    return carray(_as_pointer(F.ctypes.data + 8 * I[3 * k]), (I[3 * k + 1] // ncol, ncol), np.float64)


@njit
def _i(I, k):
    return carray(_as_pointer(I.ctypes.data + 8 * I[3 * k]), I[3 * k + 1], np.int64)


@njit
def _i2(I, k, ncol):
    return carray(_as_pointer(I.ctypes.data + 8 * I[3 * k]), (I[3 * k + 1] // ncol, ncol), np.int64)


if numba_config.DISABLE_JIT:  # uncompiled runs: plain slices of the buffers
    def _f(F, I, k):  # noqa: F811
        return F[I[3 * k]:I[3 * k] + I[3 * k + 1]]

    def _f2(F, I, k, ncol):  # noqa: F811
        return _f(F, I, k).reshape((-1, ncol))

    def _i(I, k):  # noqa: F811
        return I[I[3 * k]:I[3 * k] + I[3 * k + 1]]

    def _i2(I, k, ncol):  # noqa: F811
        return _i(I, k).reshape((-1, ncol))


@njit
def unpack(F, I):
    """The :class:`ModelArrays` views of packed buffers (compiled code only)."""
    return ModelArrays(
        mass=_f(F, I, 0),
        mfull=_f2(F, I, 1, I[1]),
        minv=_f2(F, I, 2, I[1]),
        lin_K=_f2(F, I, 3, I[1]),
        lin_C=_f2(F, I, 4, I[1]),
        prescribed=_i(I, 5),
        pos_scale=_f(F, I, 6),
        vel_scale=_f(F, I, 7),
        cmb_ptr=_i(I, 8),
        cmb_dof=_i(I, 9),
        cmb_coef=_f(F, I, 10),
        cmb_off=_f(F, I, 11),
        el_ptr=_i(I, 12),
        el_dof=_i(I, 13),
        el_coef=_f(F, I, 14),
        el_drive=_i(I, 15),
        el_k=_f2(F, I, 16, 3),
        el_s=_f2(F, I, 17, 2),
        el_gap=_f(F, I, 18),
        el_damp=_f(F, I, 19),
        el_e0=_f(F, I, 20),
        el_eta=_f(F, I, 21),
        el_feps=_f(F, I, 22),
        el_veps=_f(F, I, 23),
        el_phase=_i(I, 24),
        el_rp_ptr=_i(I, 25),
        el_te_ptr=_i(I, 26),
        el_ycmb=_i(I, 27),
        rp_el=_i(I, 28),
        rp_order=_f(F, I, 29),
        rp_amp=_f(F, I, 30),
        rp_ph=_f(F, I, 31),
        te_el=_i(I, 32),
        te_cmb=_i(I, 33),
        te_order=_f(F, I, 34),
        te_amp=_f(F, I, 35),
        te_ph=_f(F, I, 36),
        fr_ptr=_i(I, 37),
        fr_dof=_i(I, 38),
        fr_coef=_f(F, I, 39),
        fr_cv=_f(F, I, 40),
        fr_tc=_f(F, I, 41),
        fr_ueps=_f(F, I, 42),
        fm_x=_i(I, 43),
        fm_y=_i(I, 44),
        fm_mass=_f(F, I, 45),
        fm_ox=_f(F, I, 46),
        fm_oy=_f(F, I, 47),
        fm_cmb=_i(I, 48),
        el_kind=_i(I, 49),
        el_par=_f2(F, I, 50, 3),
        el_ref=_i2(I, 51, 3),
        bias=_f(F, I, 52),
    )
