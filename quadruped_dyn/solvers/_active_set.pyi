"""The compiled rounds of the batched active set (``_active_set.c``; built by setup.py)."""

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
