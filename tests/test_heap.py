"""The heap's top padding set at import (quadruped_dyn/_heap.py, docs/performance.md).

Checked by what it is for, in fresh processes: the page faults of a loop of large numpy
temporaries, counted by the kernel (``ru_minflt``), which are the same on a loaded and on an idle
machine. Without the padding, glibc returns the freed heap top to the kernel each time and every
iteration faults all its pages in again; with it, none does.
"""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

pytestmark = pytest.mark.skipif(
    not sys.platform.startswith("linux"), reason="the padding is glibc's (Linux only)"
)

_LOOP = """
import resource
import numpy as np
import quadruped_dyn
C = np.random.default_rng(0).random((100, 47, 15))
rows = np.concatenate([np.arange(40), np.arange(20, 47)])
sign = np.where(np.arange(67) < 40, 1.0, -1.0)
def step():
    return np.take(C[np.arange(100)], rows, axis=1) * sign[:, None]  # the active set's rows
for _ in range(20):
    step()
f0 = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
for _ in range(100):
    step()
faults = (resource.getrusage(resource.RUSAGE_SELF).ru_minflt - f0) / 100
print(faults)
"""


def _faults_per_step(env: dict[str, str]) -> float:
    """Page faults per step of the loop in a fresh process with ``env`` added."""
    out = subprocess.run(
        [sys.executable, "-c", _LOOP],
        env={k: v for k, v in os.environ.items() if k != "MALLOC_TOP_PAD_"} | env,
        capture_output=True,
        text=True,
        check=True,
        timeout=120,
    )
    return float(out.stdout.split()[-1])


def test_importing_the_package_keeps_the_heap_top_for_the_next_temporaries():
    """The 0.8 MB stack of the active set's rows: ~500 faults a step without, none with."""
    default = _faults_per_step({"QUADRUPED_DYN_HEAP_PAD": "0"})
    padded = _faults_per_step({})
    assert default > 100  # glibc's default: the pages are returned and faulted in again
    assert padded < 1


def test_glibc_own_setting_wins_and_a_bad_value_warns_and_keeps_the_default():
    assert _faults_per_step({"MALLOC_TOP_PAD_": "0"}) > 100  # the user's choice, left to glibc
    code = "import warnings; warnings.simplefilter('error'); import quadruped_dyn"
    out = subprocess.run(
        [sys.executable, "-c", code],
        env=os.environ | {"QUADRUPED_DYN_HEAP_PAD": "64MB"},
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode != 0
    assert (
        "QUADRUPED_DYN_HEAP_PAD must be a whole number of bytes from 0 to 2147483647, got '64MB'"
        in out.stderr
    )


def test_pad_heap_top_reports_what_it_set(monkeypatch):
    from quadruped_dyn import _heap

    monkeypatch.delenv("MALLOC_TOP_PAD_", raising=False)
    monkeypatch.setenv(_heap.ENV, "1048576")
    assert _heap.pad_heap_top() == 1048576
    monkeypatch.setenv(_heap.ENV, "0")
    assert _heap.pad_heap_top() is None
    monkeypatch.delenv(_heap.ENV)
    assert _heap.pad_heap_top() == _heap.TOP_PAD_BYTES  # and back to the package's value
    monkeypatch.setenv("MALLOC_TOP_PAD_", "0")
    assert _heap.pad_heap_top() is None
