"""The compiled rounds of the batched active set and the elastic QPs of the diagnosis.

``_active_set.c``, built by setup.py.
"""

from typing import Any

INTERFACE_VERSION: int

def rounds(
    B: int,
    m: int,
    nb: int,
    R: int,
    P: Any,
    M: Any,
    x0: Any,
    lam0: Any,
    scale_gb: Any,
    H: Any,
    g: Any,
    Aeq: Any,
    beq: Any,
    D: Any,
    e: Any,
    singular: Any,
    seed: Any,
    x: Any,
    active: Any,
    done: Any,
    rounds: Any,
    tol: float,
    max_rounds: int,
    kkt_residual: float,
    detect_cycles: bool,
    /,
) -> None: ...
def elastic(
    J: int,
    m: int,
    nb: int,
    R: int,
    H: Any,
    g: Any,
    B: Any,
    beta: Any,
    C: Any,
    u: Any,
    l: Any,  # noqa: E741 (the rows' lower bounds)
    scale: Any,
    f0: Any,
    keep: Any,
    hint: Any,
    sid: Any,
    f: Any,
    slack: Any,
    iters: Any,
    status: Any,
    work: Any,
    n_sid: int,
    tol: float,
    slack_tol: float,
    max_outer: int,
    max_inner: int,
    kkt_residual: float,
    /,
) -> None: ...
