"""The compiled leg kinematics of planners.leg_batch: Newton iterations, pose and rates.

``_legs.c``, built by setup.py.
"""

from typing import Any

INTERFACE_VERSION: int

def newton(
    K: int,
    n: int,
    L: int,
    r: int,
    base: Any,
    c0: Any,
    tp: Any,
    tf: Any,
    Rp: Any,
    placed: Any,
    leg: Any,
    axes: Any,
    target: Any,
    rfz: Any,
    q: Any,
    iters: Any,
    status: Any,
    tol: float,
    max_iter: int,
    step_max: float,
    polish: bool,
    /,
) -> None: ...
def pose(
    K: int,
    n: int,
    L: int,
    r: int,
    base: Any,
    c0: Any,
    tp: Any,
    tf: Any,
    Rp: Any,
    placed: Any,
    leg: Any,
    axes: Any,
    q: Any,
    P: Any,
    Z: Any,
    foot: Any,
    R: Any,
    J: Any,
    /,
) -> None: ...
def rates(
    K: int,
    n: int,
    r: int,
    P: Any,
    Z: Any,
    foot: Any,
    J: Any,
    task_v: Any,
    task_a: Any,
    qd: Any,
    qdd: Any,
    status: Any,
    /,
) -> None: ...
