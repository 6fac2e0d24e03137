"""The shared lumped-parameter reducer engine (model/data split, C core in csrc/)."""
