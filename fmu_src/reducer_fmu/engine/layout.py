"""Model arrays packed into two flat buffers, the form the C core (and the
C core takes a model in: one float64 buffer ``F`` and one
int64 buffer ``I``, so a compiled call gets two pointers instead of 55 arrays.

Layout: ``I[3k:3k+3]`` = (offset, length, buffer: 0 = F, 1 = I) of field k in
the order of RC_MODEL_FIELDS (csrc/reducer_fields.h, where the fields and
their C types are declared once; ``ModelArrays`` must hold them in that
order); the fields' data follow. ``rc_unpack`` in csrc/reducer_core.c reads it.
"""
from __future__ import annotations

import numpy as np

from .ccore import MODEL_FIELDS
from .model import ModelArrays

N_FIELDS = len(MODEL_FIELDS)
if ModelArrays._fields != tuple(name for name, _ in MODEL_FIELDS):
    raise ImportError("engine/model.py's ModelArrays does not hold the fields of csrc/reducer_fields.h "
                      "in their order")


def pack(arrays: ModelArrays):
    """(F, I) buffers holding every field of ``arrays``."""
    header = []
    fdata, idata = [], []
    f_len, i_len = 0, 3 * N_FIELDS
    for a, (name, dtype) in zip(arrays, MODEL_FIELDS):
        flat = np.ascontiguousarray(a).ravel()
        if a.dtype.kind != np.dtype(dtype).kind:
            raise TypeError(f"model field {name} is {a.dtype}, the C core reads {np.dtype(dtype)}")
        if a.dtype.kind == "f":
            header += [f_len, flat.size, 0]
            fdata.append(flat.astype(np.float64))
            f_len += flat.size
        else:
            header += [i_len, flat.size, 1]
            idata.append(flat.astype(np.int64))
            i_len += flat.size
    F = np.concatenate(fdata) if fdata else np.zeros(0)
    I = np.concatenate([np.array(header, dtype=np.int64)] + idata)
    F.setflags(write=False)
    I.setflags(write=False)
    return F, I


def field(F, I, k: int) -> np.ndarray:
    """Flat data of field ``k`` (in ``ModelArrays._fields`` order) from the buffers."""
    off, length, buf = (int(x) for x in I[3 * k:3 * k + 3])
    return (F if buf == 0 else I)[off:off + length]
