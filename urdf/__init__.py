"""Collie-2's URDF, its parameter file and their generator (``generate_collie2.py``).

Installed as the subpackage ``quadruped_dyn._urdf`` (``[tool.setuptools.package-dir]`` in
``pyproject.toml``), with ``collie2.urdf`` and ``collie2_params.toml`` as its package data; the
package finds them with :mod:`importlib.resources` (:mod:`quadruped_dyn.data`).
"""
