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
project's own tests or co-simulation master), that copy is used as it is;
if the environment has ``reducer_fmu`` installed with the very sources the
FMU carries (same hash; found on sys.path or, for an editable install,
through its import hook), that installation is used, so the FMU and the
project share one warm numba cache (``fmpy simulate`` in the project's
environment compiles nothing the project has compiled).
"""
import hashlib
import importlib.machinery
import os
import shutil
import sys
import tempfile
from pathlib import Path

HERE = os.path.dirname(os.path.abspath(__file__))


def cache_root() -> str:
    return os.environ.get("REDUCER_FMU_CACHE") or os.path.join(
        os.path.expanduser("~"), ".cache", "reducer_fmu")


def sources_hash(package_dir) -> str:
    """The hash ``reducer_fmu.fmu.build.engine_hash`` writes into the FMU."""
    package_dir = Path(package_dir)
    h = hashlib.sha256()
    files = [p for pat in ("*.py", "*.c", "*.h") for p in package_dir.rglob(pat)]
    for p in sorted(p for p in files if "__pycache__" not in p.parts):
        h.update(str(p.relative_to(package_dir)).encode())
        h.update(p.read_bytes())
    return h.hexdigest()[:16]


def _editable_spec():
    """``reducer_fmu``'s spec from an import hook other than the path finder:
    an editable install (``pip install -e``) registers such a finder in
    sys.meta_path instead of a sys.path entry."""
    for finder in sys.meta_path:
        if finder is importlib.machinery.PathFinder:
            continue
        find = getattr(finder, "find_spec", None)
        try:
            spec = find("reducer_fmu", None) if find is not None else None
        except Exception:       # a foreign hook that cannot answer: not ours
            spec = None
        if spec is not None and spec.origin:
            return spec
    return None


def _installed_with(tag: str):
    """The folder holding an installed ``reducer_fmu`` with these sources, or
    None. The FMU's own resources folder (where the bundled copy is) is not
    searched: importers put it on sys.path first."""
    paths = [p for p in sys.path if os.path.abspath(p or ".") != HERE]
    try:
        spec = _editable_spec() or importlib.machinery.PathFinder.find_spec("reducer_fmu", paths)
    except (ImportError, ValueError):
        return None
    if spec is None or not spec.origin:
        return None
    pkg = os.path.dirname(spec.origin)
    try:
        return os.path.dirname(pkg) if sources_hash(pkg) == tag else None
    except OSError:
        return None


def activate() -> str:
    if "reducer_fmu" in sys.modules:
        return os.path.dirname(os.path.dirname(sys.modules["reducer_fmu"].__file__))
    with open(os.path.join(HERE, "engine_hash.txt")) as f:
        tag = f.read().strip()
    installed = _installed_with(tag)
    if installed is not None:
        # ahead of the FMU's own resources folder, where importers put the
        # bundled copy (a fresh path per extraction: a cold numba cache)
        sys.path.insert(0, installed)
        return installed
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
