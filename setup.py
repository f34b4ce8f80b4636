"""Builds hill_mj's compiled Hill update (hill_mj/_kernel.c) against the installed MuJoCo's headers.

Everything else about the package is in pyproject.toml. The extension is optional: if it cannot be
built, hill_mj falls back to its pure-Python callback.
"""

import os

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext


class BuildWithMujocoHeaders(build_ext):
    def finalize_options(self):
        super().finalize_options()
        import mujoco  # a build requirement (pyproject.toml), for its C headers

        self.include_dirs.append(os.path.join(os.path.dirname(mujoco.__file__), "include"))


setup(
    ext_modules=[
        Extension(
            "hill_mj._kernel",
            ["hill_mj/_kernel.c"],
            extra_compile_args=["-O2", "-ffp-contract=off"],
            libraries=["m"],
            optional=True,
        )
    ],
    cmdclass={"build_ext": BuildWithMujocoHeaders},
)
