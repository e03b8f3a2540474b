"""The package build: pyproject.toml says what is built; this adds the kernels compiled for the machine.

After setuptools has copied the sources into the build folder, ``python -m ahrs_viz.precompile``
runs on that copy and writes the compiled kernels beside their sources (``_compiled/`` folders, in
the wheel with them): the first run after ``pip install .`` loads them instead of compiling (about
25 s of CPU here, at install time, instead of 9 s on the default filter's first use and more on the
others'). If that fails (numba missing from the build environment, an unsupported machine) the
package is built without them and compiles on first use, as a source checkout does;
``AHRS_VIZ_NO_PRECOMPILE=1`` builds it so on purpose (a wheel for other machines, a quick build).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys

from setuptools import setup
from setuptools.command.build_py import build_py


class BuildPyWithKernels(build_py):
    def run(self) -> None:
        super().run()
        if self.editable_mode or os.environ.get("AHRS_VIZ_NO_PRECOMPILE"):
            return  # an editable install runs the sources in place: they compile on first use there
        for folder, dirs, _ in os.walk(self.build_lib):  # a previous build's, for other sources
            if "_compiled" in dirs:
                shutil.rmtree(os.path.join(folder, "_compiled"))
        path = os.pathsep.join([os.path.abspath(self.build_lib)] + [p for p in [os.environ.get("PYTHONPATH")] if p])
        env = dict(os.environ, PYTHONPATH=path, AHRS_VIZ_COMPILE_INTO_PACKAGE="1")
        env.pop("NUMBA_CACHE_DIR", None)
        r = subprocess.run([sys.executable, "-m", "ahrs_viz.precompile"], env=env, cwd=self.build_lib)
        if r.returncode != 0:
            print("ahrs-viz: the kernels were not precompiled; they compile on first use", file=sys.stderr)


setup(cmdclass={"build_py": BuildPyWithKernels})
