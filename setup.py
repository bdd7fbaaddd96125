"""The package list, which pyproject.toml (the project's metadata) cannot express.

The MJCF models live in the repository's top-level ``models/``, a model folder readable
without the Python package, and install as the package data ``platform_sim.models``;
``platform_sim.mjcf`` finds them there with ``importlib.resources``. pyproject.toml's
``packages.find`` table cannot add a package from outside ``src/``, hence this file.
"""

from setuptools import find_packages, setup

setup(
    packages=[*find_packages("src"), "platform_sim.models"],
    package_dir={"": "src", "platform_sim.models": "models"},
    package_data={"platform_sim.models": ["*.xml", "*.png", "README.md"]},
)
