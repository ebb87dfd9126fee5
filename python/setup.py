"""Puts the engine's shared library inside the package (speechface/_lib/) when the wheel is built:
SPEECHFACE_LIBRARY, else the source tree's build/libspeechface.so.0 (scripts/ci/setup.sh builds it).
The wheel is tagged py3-none-<platform>: it carries a binary, but no extension module, so any
CPython 3.8+ on that platform loads it."""
import os
import shutil

from setuptools import setup
from setuptools.command.build_py import build_py

try:
    from wheel.bdist_wheel import bdist_wheel
except ImportError:  # pip install without the wheel package: no wheel to tag
    bdist_wheel = None

HERE = os.path.dirname(os.path.abspath(__file__))


def library():
    path = os.environ.get("SPEECHFACE_LIBRARY") or os.path.join(HERE, "..", "build", "libspeechface.so.0")
    if not os.path.exists(path):
        raise SystemExit("speechface: no engine library at %s: build it first (bash scripts/ci/setup.sh) or set SPEECHFACE_LIBRARY" % path)
    return os.path.realpath(path)


class BuildPy(build_py):
    def run(self):
        super().run()
        dest = os.path.join(self.build_lib, "speechface", "_lib")
        os.makedirs(dest, exist_ok=True)
        src = library()
        name = "speechface.dll" if src.endswith(".dll") else "libspeechface.so.0"
        shutil.copy2(src, os.path.join(dest, name))


cmdclass = {"build_py": BuildPy}
if bdist_wheel is not None:
    class BdistWheel(bdist_wheel):
        def finalize_options(self):
            super().finalize_options()
            self.root_is_pure = False  # a platform wheel: the library inside is this platform's

        def get_tag(self):
            return ("py3", "none", super().get_tag()[2])

    cmdclass["bdist_wheel"] = BdistWheel

setup(cmdclass=cmdclass)
