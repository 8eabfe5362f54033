"""The compiled part of the package: the active-set rounds (docs/performance.md).

Everything else is declared in pyproject.toml. The extension is optional: where no C compiler
is found the build goes on without it, and the engine runs the same rounds in numpy (same
decisions, the same results to round-off; tests/test_active_set_kernel.py).
"""

import os

from setuptools import Extension, setup

setup(
    ext_modules=[
        Extension(
            "quadruped_dyn.solvers._active_set",
            sources=["quadruped_dyn/solvers/_active_set.c"],
            extra_compile_args=["/O2"] if os.name == "nt" else ["-O3", "-ffp-contract=off"],
            optional=True,
        )
    ]
)
