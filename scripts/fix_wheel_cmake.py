"""Point the include paths baked into the ROS wheels' CMake files at this venv.

The ros-jazzy-* wheels were built under /opt/python/cp3XX-cp3XX; their
exported CMake targets name that prefix's include/python3.X and its numpy
_core/include directory, which do not exist elsewhere, and CMake refuses
imported targets with non-existent include directories. This rewrites those
two paths, inside the venv only, to the running interpreter's include
directory and the installed numpy's. Idempotent: a second run finds nothing.

Usage: python scripts/fix_wheel_cmake.py VENV
"""

import os
import re
import sys
import sysconfig
from pathlib import Path

import numpy

BUILD_PREFIX = r"/opt/python/cp3\d+-cp3\d+"
PY_INCLUDE = re.compile(BUILD_PREFIX + r"/include/python3\.\d+")
NUMPY_INCLUDE = re.compile(BUILD_PREFIX + r"/lib/python3\.\d+/site-packages/numpy/_core/include")


def fix_file(path: Path, py_include: str, np_include: str) -> bool:
    text = path.read_text(encoding="utf-8")
    new = NUMPY_INCLUDE.sub(np_include, text)
    new = PY_INCLUDE.sub(py_include, new)
    if new == text:
        return False
    tmp = path.with_name(path.name + ".symrl-tmp")
    tmp.write_text(new, encoding="utf-8")
    os.replace(tmp, path)
    return True


def main(argv):
    if len(argv) != 2:
        sys.exit(__doc__.strip().splitlines()[-1])
    venv = Path(argv[1])
    py_include = sysconfig.get_paths()["include"]
    np_include = numpy.get_include()
    if not Path(py_include, "Python.h").is_file():
        sys.exit(
            f"fix_wheel_cmake: no Python.h in {py_include}; install the Python "
            "development headers (e.g. python3-dev) so rosidl can build the interfaces"
        )
    fixed = 0
    for path in venv.glob("share/*/cmake/*.cmake"):
        fixed += fix_file(path, py_include, np_include)
    print(f"[setup] CMake include paths fixed in {fixed} file(s) "
          f"(python: {py_include}, numpy: {np_include})")


if __name__ == "__main__":
    main(sys.argv)
