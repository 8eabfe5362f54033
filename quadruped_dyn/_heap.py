"""The C heap's top padding, set once at import (docs/performance.md).

The engine's batched numpy code creates temporaries of 0.1-2 MB at every step (a stack of
contact rows, a KKT batch). glibc's malloc serves them from the top of its heap and, when they
are freed, gives the top back to the kernel as soon as more than its trim threshold (about
twice the largest such block) is free; the next step then grows the heap again and touches
every page anew: on the 2-core virtual machine of the benchmarks, 499 page faults and 1.3 ms
for a 0.8 MB stack that takes 0.12 ms to compute. With ``M_TOP_PAD`` the heap keeps
:data:`TOP_PAD_BYTES` of its free top, so the pages are reused (0 faults). Setting it also
freezes glibc's adaptive mmap threshold (glibc's documented rule), at whatever the process's
frees before the import had raised it to, from 128 kB: where that was still 128 kB, every such
temporary was its own ``mmap`` and faulted in anyway (394 faults a step, in a process whose only
difference was one more environment variable). So the threshold is set too, to
:data:`MMAP_THRESHOLD_BYTES`, the ceiling glibc's adaptation itself stops at. Linux with glibc
only; elsewhere nothing is done.

``QUADRUPED_DYN_HEAP_PAD`` (bytes, an integer ≥ 0; ``0``: glibc's default) changes the padding,
and a ``MALLOC_TOP_PAD_`` in the environment (glibc's own setting) is left to glibc.
"""

from __future__ import annotations

import ctypes
import os
import sys
import warnings

from quadruped_dyn.exceptions import QuadrupedDynWarning

__all__ = ["MMAP_THRESHOLD_BYTES", "TOP_PAD_BYTES", "pad_heap_top"]

TOP_PAD_BYTES = 64 * 2**20
"""Free heap top glibc keeps instead of returning it to the kernel [bytes] (64 MiB: above the
temporaries of a 1024-sample batch, the engine's largest; resident only once used)."""

MMAP_THRESHOLD_BYTES = 32 * 2**20
"""Allocations below this come from the heap, not their own ``mmap`` [bytes] (32 MiB: glibc's
``DEFAULT_MMAP_THRESHOLD_MAX`` on 64-bit, the highest its adaptive threshold reaches)."""

_M_TOP_PAD = -2  # <malloc.h>
_M_MMAP_THRESHOLD = -3
ENV = "QUADRUPED_DYN_HEAP_PAD"
"""The environment variable that sets the padding [bytes] (module docstring)."""


def pad_heap_top() -> int | None:
    """Set glibc's ``M_TOP_PAD`` and ``M_MMAP_THRESHOLD`` for this process (module docstring).

    Returns:
        The padding set [bytes], or None when nothing was set: not glibc, ``MALLOC_TOP_PAD_``
        or ``QUADRUPED_DYN_HEAP_PAD=0`` in the environment, or a value of that variable that is
        not an integer in [0, 2³¹ − 1] (with a :class:`QuadrupedDynWarning` naming it; glibc's
        default is kept: a setting of speed, not of results).
    """
    if "MALLOC_TOP_PAD_" in os.environ or not sys.platform.startswith("linux"):
        return None
    raw = os.environ.get(ENV, "").strip()
    try:
        pad = int(raw) if raw else TOP_PAD_BYTES
    except ValueError:
        pad = -1
    if not 0 <= pad <= 2**31 - 1:  # mallopt takes a C int
        warnings.warn(
            f"{ENV} must be a whole number of bytes from 0 to 2147483647, got {raw!r}; "
            "glibc's default heap padding is kept",
            QuadrupedDynWarning,
            stacklevel=2,
        )
        return None
    if pad == 0:
        return None
    try:
        libc = ctypes.CDLL(None)
        libc.gnu_get_libc_version  # noqa: B018 - glibc, not musl: its mallopt has M_TOP_PAD
        ok = libc.mallopt(_M_TOP_PAD, pad) == 1
        if ok:  # the adaptive threshold is frozen now: set it (module docstring)
            libc.mallopt(_M_MMAP_THRESHOLD, MMAP_THRESHOLD_BYTES)
    except (OSError, AttributeError):
        return None
    return pad if ok else None
