"""Builds hill_mj's compiled Hill update (hill_mj/engine/_kernel.c) and marker plugin (hill_mj/engine/_plugin.c) against MuJoCo's headers.

Everything else about the package is in pyproject.toml. Both extensions are optional: without the
kernel hill_mj falls back to its pure-Python callback, without the plugin its models carry no marker.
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
            "hill_mj.engine._kernel",
            ["hill_mj/engine/_kernel.c"],
            extra_compile_args=["-O2", "-ffp-contract=off"],
            libraries=["m"],
            optional=True,
        ),
        Extension(
            "hill_mj.engine._plugin",
            ["hill_mj/engine/_plugin.c"],
            extra_compile_args=["-O2", "-fexceptions"],
            libraries=["m"],
            optional=True,
        ),
    ],
    cmdclass={"build_ext": BuildWithMujocoHeaders},
)
