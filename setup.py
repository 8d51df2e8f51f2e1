"""Build step of the wheel: the shipped ``config/`` and ``aircraft/`` go into the package as ``motioncue/_data/``.

Everything else is declared in pyproject.toml. A source checkout and an editable install read
``config/`` and ``aircraft/`` at the project root; a wheel (``pip install .``) carries copies in
``motioncue/_data/``, where :func:`motioncue.config.config_dir` and
:func:`motioncue.config.aircraft_dir` look next. ``MANIFEST.in`` puts both folders in the sdist,
so that a wheel built from the sdist has them too. ``tests/test_packaging.py`` builds the
wheel, installs it in a fresh virtualenv and flies from outside the source tree.
"""

import shutil
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

ROOT = Path(__file__).resolve().parent
DATA = ("config", "aircraft")


class build_py_with_data(build_py):
    """``build_py`` that also copies the shipped data folders into ``motioncue/_data/``."""

    def run(self):
        super().run()
        if getattr(self, "editable_mode", False):
            return                     # an editable install reads them at the project root
        for name in DATA:
            src = ROOT / name
            if not src.is_dir():
                raise FileNotFoundError(f"{src}: the wheel must carry {name}/ (is MANIFEST.in complete?)")
            dst = Path(self.build_lib) / "motioncue" / "_data" / name
            if dst.exists():
                shutil.rmtree(dst)
            shutil.copytree(src, dst, ignore=shutil.ignore_patterns("__pycache__", "*.pyc", "*.part"))


setup(cmdclass={"build_py": build_py_with_data})
