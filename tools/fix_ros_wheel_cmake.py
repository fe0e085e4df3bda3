"""Point the ROS wheels' exported CMake files at this interpreter's Python and numpy headers.

The ros-jazzy-* wheels were built in a manylinux container, and their *Export.cmake files name
that container's include directories (/opt/python/cpXY-cpXY/...). CMake builds of our interface
package fail on those paths; this rewrites them in <prefix>/share/**/*.cmake. Idempotent.
Usage: python tools/fix_ros_wheel_cmake.py <venv prefix>
"""

from __future__ import annotations

import re
import sys
import sysconfig
from pathlib import Path

import numpy

PYTHON_INCLUDE = re.compile(r"/opt/python/cp\d+-cp\d+[^;\"\s]*/include/python3\.\d+")
NUMPY_INCLUDE = re.compile(r"/opt/python/cp\d+-cp\d+/lib/python3\.\d+/site-packages/numpy/(_core|core)/include")


def main(prefix: str) -> int:
    py_include = sysconfig.get_paths()["include"]
    np_include = numpy.get_include()
    changed = 0
    for path in Path(prefix, "share").rglob("*.cmake"):
        text = path.read_text()
        if "/opt/python/" not in text:
            continue
        new = NUMPY_INCLUDE.sub(np_include, text)
        new = PYTHON_INCLUDE.sub(py_include, new)
        if new != text:
            path.write_text(new)
            changed += 1
    print(f"fix_ros_wheel_cmake: {changed} CMake files pointed at {py_include} and {np_include}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1] if len(sys.argv) > 1 else sys.prefix))
