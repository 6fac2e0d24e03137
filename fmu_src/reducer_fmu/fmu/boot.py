"""Bootstrap shipped in every Python FMU's resources as ``_reducer_fmu_boot.py``.

Puts a ``reducer_fmu`` on sys.path for the FMU's slave script:

- if the host process has already imported ``reducer_fmu`` (the project's
  own tests or co-simulation master), that copy is used as it is;
- if the environment has ``reducer_fmu`` installed with the very sources the
  FMU carries (same hash of the Python and C sources, ``engine_hash.txt``;
  found on sys.path or, for an editable install, through its import hook),
  that installation is used;
- otherwise the copy bundled in the FMU's resources: the Python sources and
  the C core library built from them.
"""
import hashlib
import importlib.machinery
import os
import sys
from pathlib import Path

HERE = os.path.dirname(os.path.abspath(__file__))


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
        # ahead of the FMU's own resources folder, where importers put the bundled copy
        sys.path.insert(0, installed)
        return installed
    sys.path.insert(0, HERE)
    return HERE


ENGINE_PATH = activate()
