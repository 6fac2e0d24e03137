"""Dask clients for the analysis tools' task graphs (bifurcation sweeps,
calibration): an embedded LocalCluster or an existing cluster's scheduler."""
from __future__ import annotations

import contextlib
import logging
import os
import sys


@contextlib.contextmanager
def _own_package_first():
    """Spawned workers get this process's sys.path; an FMU loaded here puts
    its bundled copy of reducer_fmu first (fmu/boot.py), which may be another
    version of the package than this process runs. Put the folder of the
    reducer_fmu this process runs first while they start."""
    import reducer_fmu
    root = os.path.dirname(os.path.dirname(os.path.abspath(reducer_fmu.__file__)))
    sys.path.insert(0, root)
    try:
        yield
    finally:
        sys.path.remove(root)


@contextlib.contextmanager
def dask_client(scheduler: str | None = None, workers: int | None = None):
    """A Dask client: an embedded LocalCluster of ``workers`` single-threaded
    processes (default every core) when ``scheduler`` is None, else the
    cluster at that address; closed on exit."""
    from dask.distributed import Client, LocalCluster
    cluster = None
    if scheduler is None:
        n = workers or os.cpu_count() or 1
        if not (isinstance(n, int) and n >= 1):
            raise ValueError(f"workers = {workers!r} must be a whole number >= 1")
        with _own_package_first():
            cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                   dashboard_address=None, silence_logs=logging.ERROR)
        client = Client(cluster)
    else:
        client = Client(scheduler)
    try:
        yield client
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
