"""The compiled part of the package: the active-set rounds and the diagnosis's elastic QPs.

Both are described in docs/performance.md; everything else is declared in pyproject.toml. The
extension is optional: where no C compiler is found the build goes on without it, and the
engine runs the same rounds in numpy and the elastic QPs by quadprog (the same results to
round-off; tests/test_active_set_kernel.py, tests/test_elastic_kernel.py).
``-ffp-contract=off``: the elastic QPs' twice-precision sums need every product and sum rounded
as written, not fused.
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
