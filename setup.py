"""The compiled parts of the package: the active set's rounds and the leg kinematics.

``quadruped_dyn.solvers._active_set`` holds the active-set rounds and the diagnosis's elastic
QPs, ``planners._legs`` the leg IK's Newton iterations, pose and rates.

All are described in docs/performance.md; everything else is declared in pyproject.toml. The
extensions are optional: where no C compiler is found the build goes on without them, and the
engine runs the same rounds in numpy, the elastic QPs by quadprog and the leg kinematics in
numpy (the same results to round-off; tests/test_active_set_kernel.py,
tests/test_elastic_kernel.py, tests/test_legs_kernel.py).
``-ffp-contract=off``: the elastic QPs' twice-precision sums need every product and sum rounded
as written, not fused (and the leg kinematics keep numpy's roundings so).
"""

import os

from setuptools import Extension, setup

_FLAGS = ["/O2"] if os.name == "nt" else ["-O3", "-ffp-contract=off"]

setup(
    ext_modules=[
        Extension(
            "quadruped_dyn.solvers._active_set",
            sources=["quadruped_dyn/solvers/_active_set.c"],
            include_dirs=["csrc"],
            depends=["csrc/small.h"],
            extra_compile_args=_FLAGS,
            optional=True,
        ),
        Extension(
            "planners._legs",
            sources=["planners/_legs.c"],
            include_dirs=["csrc"],
            depends=["csrc/small.h"],
            extra_compile_args=_FLAGS,
            optional=True,
        ),
    ]
)
