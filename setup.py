"""Packaging that pyproject.toml cannot say: the repository's top-level ``missions/`` folder is
installed as the package ``gh_bt.missions``, without a second copy of the files (its
package data, ``*.yaml``, is listed in pyproject.toml with everything else)."""

from setuptools import find_packages, setup

setup(
    packages=[*find_packages(include=["gh_bt*"]), "gh_bt.missions"],
    package_dir={"gh_bt.missions": "missions"},
)
