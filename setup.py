"""Builds the one extension module, fluidgrip_env._kernels: the env's numba kernels compiled ahead
of time (`fluidgrip_env/compiled/build.py`). Everything else is in pyproject.toml.

Where it cannot be built (no C compiler, no numba in the build environment) the install goes on
without it and the env compiles its kernels with numba's JIT on first use, as it always can.
"""

import sys
from pathlib import Path

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext

ROOT = Path(__file__).resolve().parent


class BuildKernels(build_ext):
    def build_extensions(self):
        self.not_built = []
        super().build_extensions()
        # what was not built is no output (an editable install copies every output)
        self.extensions = [e for e in self.extensions if e not in self.not_built]

    def build_extension(self, ext):
        sys.path.insert(0, str(ROOT))
        try:
            from fluidgrip_env.compiled.build import build

            build(Path(self.get_ext_fullpath(ext.name)))
        except Exception as e:  # noqa: BLE001 - any failure leaves the JIT, which always works
            self.not_built.append(ext)
            self.warn(f"fluidgrip_env: the ahead-of-time kernels were not built ({e!r}); the "
                      "env will compile them with numba's JIT on first use (~25 s, then cached)")
        finally:
            sys.path.remove(str(ROOT))


setup(ext_modules=[Extension("fluidgrip_env._kernels", sources=[])],
      cmdclass={"build_ext": BuildKernels})
