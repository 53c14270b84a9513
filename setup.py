"""Packaging beyond what ``pyproject.toml`` can say statically: the top-level ``conf/`` and ``zoo/`` ride in the wheel.

The repository keeps its configs and model zoo at the top level (that is the
layout users edit and ``hypermd.publish`` writes to); an installed package
finds them as package data of ``hypermd._conf`` and ``hypermd._zoo``
(:mod:`hypermd._resources`). Everything else is in ``pyproject.toml``.
"""

from setuptools import find_packages, setup

setup(
    packages=[*find_packages(include=["hypermd", "hypermd.*"]), "hypermd._conf", "hypermd._zoo"],
    package_dir={"hypermd._conf": "conf", "hypermd._zoo": "zoo"},
    package_data={"hypermd._conf": ["*.yaml", "**/*.yaml"], "hypermd._zoo": ["index.json", "*.pt"]},
)
