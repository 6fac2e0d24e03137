"""Bootstrap shipped in every FMU's resources as ``_reducer_fmu_boot.py``.

Importers extract an FMU to a fresh temporary folder each time, so numba's
on-disk cache (kept in ``__pycache__`` next to the sources) would be cold on
every run. On first import this copies the bundled ``reducer_fmu`` sources,
once per engine version (the hash in ``engine_hash.txt``), to
``$REDUCER_FMU_CACHE`` or ``~/.cache/reducer_fmu/engine-<hash>/`` and imports
them from there; numba's cache then lives beside that copy and stays warm
across extractions and processes. If the cache folder cannot be written, the
FMU runs from its extraction folder and compiles on every start.

If the host process has already imported ``reducer_fmu`` (for example the
project's own tests or co-simulation master), that copy is used as it is.
"""
import os
import shutil
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))


def cache_root() -> str:
    return os.environ.get("REDUCER_FMU_CACHE") or os.path.join(
        os.path.expanduser("~"), ".cache", "reducer_fmu")


def activate() -> str:
    if "reducer_fmu" in sys.modules:
        return os.path.dirname(os.path.dirname(sys.modules["reducer_fmu"].__file__))
    with open(os.path.join(HERE, "engine_hash.txt")) as f:
        tag = f.read().strip()
    root = cache_root()
    dst = os.path.join(root, "engine-" + tag)
    path = HERE
    try:
        if not os.path.isdir(os.path.join(dst, "reducer_fmu")):
            os.makedirs(root, exist_ok=True)
            tmp = tempfile.mkdtemp(prefix="tmp-", dir=root)
            shutil.copytree(os.path.join(HERE, "reducer_fmu"), os.path.join(tmp, "reducer_fmu"))
            try:
                os.rename(tmp, dst)
            except OSError:  # another process installed it first
                shutil.rmtree(tmp, ignore_errors=True)
        path = dst
    except OSError:
        path = HERE
    sys.path.insert(0, path)
    return path


ENGINE_PATH = activate()
