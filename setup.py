"""Builds the engine's C core (fmu_src/reducer_fmu/engine/csrc) into the package
as a plain shared library that engine/ccore.py loads with ctypes; everything
else is declared in pyproject.toml."""
import glob

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext


class BuildCore(build_ext):
    """The core has no Python module init: it is a C library, not an extension."""

    def get_export_symbols(self, ext):
        return []


CORE = Extension(
    "reducer_fmu.engine._reducer_core",
    # every C file of csrc/, as engine/ccore.py's SOURCES for the native FMUs
    sources=sorted(glob.glob("fmu_src/reducer_fmu/engine/csrc/*.c")),
    depends=sorted(glob.glob("fmu_src/reducer_fmu/engine/csrc/*.h")),
    # no FMA contraction: the package's core and a native FMU's (compiled by
    # fmu/native.py with the same flag) give the same results bit for bit
    extra_compile_args=["-std=c99", "-O2", "-ffp-contract=off"],
    libraries=["m"],
)

setup(ext_modules=[CORE], cmdclass={"build_ext": BuildCore})
