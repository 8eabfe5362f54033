"""The compiled Newton iterations of the batched leg IK (planners.leg_batch).

``_leg_newton.c``, built by setup.py.
"""

from typing import Any

INTERFACE_VERSION: int

def newton(
    K: int,
    n: int,
    L: int,
    r: int,
    base: Any,
    target: Any,
    c0: Any,
    tp: Any,
    tf: Any,
    rfz: Any,
    leg: Any,
    axes: Any,
    q: Any,
    iters: Any,
    status: Any,
    tol: float,
    max_iter: int,
    step_max: float,
    polish: bool,
    /,
) -> None: ...
