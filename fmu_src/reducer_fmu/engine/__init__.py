"""The shared lumped-parameter reducer engine (model/data split, numba kernel)."""
