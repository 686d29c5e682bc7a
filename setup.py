"""Builds the native module facetween._facetween with the project's CMake for pip.

The version is the CMake project's (CMakeLists.txt, project(... VERSION x.y.z)), the one
`facetween --version` prints. The build goes into $FACETWEEN_BUILD_DIR (default build/ beside
this file, the folder scripts/setup.sh builds into, so an existing build is reused); only the
target facetween_python is built there. $CMAKE_ARGS are passed to the configure step.
"""

import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext

ROOT = Path(__file__).resolve().parent


def project_version():
    text = (ROOT / "CMakeLists.txt").read_text()
    match = re.search(r"project\(\s*facetween\s+VERSION\s+([0-9.]+)", text)
    if not match:
        raise RuntimeError("CMakeLists.txt: no project(facetween VERSION x.y.z)")
    return match.group(1)


class CMakeBuild(build_ext):
    def build_extension(self, ext):
        build_dir = Path(os.environ.get("FACETWEEN_BUILD_DIR", ROOT / "build")).resolve()
        if not (build_dir / "CMakeCache.txt").exists():
            subprocess.check_call(
                ["cmake", "-S", str(ROOT), "-B", str(build_dir), "-G", "Ninja",
                 "-DCMAKE_BUILD_TYPE=Release", f"-DPython3_EXECUTABLE={sys.executable}",
                 "-DFACETWEEN_BUILD_PYTHON=ON", *shlex.split(os.environ.get("CMAKE_ARGS", ""))])
        subprocess.check_call(["cmake", "--build", str(build_dir), "--target", "facetween_python"])
        built = sorted((build_dir / "python" / "facetween").glob("_facetween*.so"))
        if not built:
            raise RuntimeError(f"no _facetween*.so in {build_dir}/python/facetween")
        target = Path(self.get_ext_fullpath(ext.name))
        target.parent.mkdir(parents=True, exist_ok=True)
        self.copy_file(str(built[-1]), str(target))


setup(
    version=project_version(),
    ext_modules=[Extension("facetween._facetween", sources=[])],
    cmdclass={"build_ext": CMakeBuild},
    options={"build": {"build_base": str(Path("build") / "pip")}},
)
