"""Builds the extension epc._epc with the project's CMake build (pyproject.toml holds the metadata).

The CMake tree is build/python-<tag> in the source folder, so a second `pip install .` is
incremental, and with ccache (found on PATH) the objects of `make build` are reused: the library
compiles with the same flags at the same depth below the source folder.
"""

import os
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext

SOURCE = Path(__file__).resolve().parent
# What the installed module reads at run time, copied into the package as epc/data/ (the module
# looks there first: python/src/scenario_directory.cpp).
DATA = {
    "scenarios": ["*.yaml"],
    "scripts": ["plot_run.py", "plot_overlay.py", "plot_calibration.py"],
    "embedded": ["**/*"],
}


class CMakeExtension(Extension):
    """The extension built by the CMake target epc_python (python/CMakeLists.txt)."""

    def __init__(self, name):
        super().__init__(name, sources=[])


class CMakeBuild(build_ext):
    """Configures and builds the CMake target epc_python, then places the module and its data."""

    def build_extension(self, ext):
        tree = SOURCE / "build" / f"python-{sys.implementation.cache_tag}"
        env = dict(os.environ)
        configure = [
            "cmake", "-S", str(SOURCE), "-B", str(tree),
            "-DCMAKE_BUILD_TYPE=Release",
            f"-DEPC_PYTHON={sys.executable}",
            "-DEPC_BUILD_PYTHON=ON", "-DEPC_BUILD_TESTS=OFF", "-DEPC_BUILD_BENCH=OFF",
            "-DEPC_BUILD_APPS=OFF",
        ]
        ccache = shutil.which("ccache")
        if ccache:
            configure += [f"-DCMAKE_CXX_COMPILER_LAUNCHER={ccache}",
                          f"-DCMAKE_C_COMPILER_LAUNCHER={ccache}"]
            # Paths relative to this source folder (an sdist's unpacked copy too), as the
            # Makefile sets them: cache hits across build folders and clones.
            env["CCACHE_BASEDIR"] = str(SOURCE)
            env.setdefault("CCACHE_NOHASHDIR", "1")
        jobs = env.get("CMAKE_BUILD_PARALLEL_LEVEL") or str(os.cpu_count() or 1)
        subprocess.run(configure, check=True, env=env)
        subprocess.run(["cmake", "--build", str(tree), "--target", "epc_python", "-j", jobs],
                       check=True, env=env)

        built = tree / "python" / "epc"
        module = next(built.glob("_epc*" + (sysconfig.get_config_var("EXT_SUFFIX") or ".so")))
        target = Path(self.get_ext_fullpath(ext.name))
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(module, target)
        _copy_data(target.parent / "data")


def _copy_data(data):
    if data.exists():
        shutil.rmtree(data)
    for folder, patterns in DATA.items():
        for pattern in patterns:
            for f in (SOURCE / folder).glob(pattern):
                if f.is_file():
                    dest = data / folder / f.relative_to(SOURCE / folder)
                    dest.parent.mkdir(parents=True, exist_ok=True)
                    shutil.copy2(f, dest)


# The egg-info goes below build/ rather than into the source folder.
(SOURCE / "build").mkdir(exist_ok=True)
setup(
    ext_modules=[CMakeExtension("epc._epc")],
    cmdclass={"build_ext": CMakeBuild},
    options={"egg_info": {"egg_base": "build"}},
)
