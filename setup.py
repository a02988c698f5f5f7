"""Packaging that pyproject.toml cannot say: the repository's top-level ``missions/`` folder is
installed as the package ``gh_bt.missions``, without a second copy of the files (its
package data, ``*.yaml``, is listed in pyproject.toml with everything else)."""

from setuptools import find_namespace_packages, setup

setup(
    # namespace packages too: the data folders (gh_bt/data/*) hold package data, not modules
    packages=[
        *find_namespace_packages(include=["gh_bt*"], exclude=["*.__pycache__"]),
        "gh_bt.missions",
    ],
    package_dir={"gh_bt.missions": "missions"},
)
