"""The heap's top padding set at import (quadruped_dyn/_heap.py, docs/performance.md).

Checked by what it is for, in fresh processes: the page faults of a loop of large numpy
temporaries, counted by the kernel (``ru_minflt``), which are the same on a loaded and on an idle
machine. Without the padding, glibc returns the freed heap top to the kernel each time and every
iteration faults all its pages in again; with it, none does.

The processes without the package's settings (the controls) start with glibc's initial mmap
threshold held (:data:`GLIBC_INITIAL`): glibc raises its threshold to the largest mmapped block
freed so far, so a control whose imports had freed one larger than the loop's temporaries kept
them in its heap and faulted nothing (seen once in CI: 0 faults a step where 498 are usual; a
3 MB block freed before the loop does it every time). Held, every control faults each step; the
package's own settings set the threshold themselves and are checked from the same start.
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
{before}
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


GLIBC_INITIAL = {"MALLOC_MMAP_THRESHOLD_": "131072"}
"""glibc's initial mmap threshold (128 kB), held: the heap history its adaptation follows left out
(module docstring)."""


def _faults_per_step(
    env: dict[str, str], *, hold: bool = True, before: str = ""
) -> tuple[float, str]:
    """Page faults per step of the loop in a fresh process with ``env``; and its stderr.

    ``hold``: glibc's initial mmap threshold held (:data:`GLIBC_INITIAL`); ``before``: code run
    before the package is imported (a heap history).
    """
    base = {
        k: v
        for k, v in os.environ.items()
        if k not in ("MALLOC_TOP_PAD_", "QUADRUPED_DYN_HEAP_PAD", "MALLOC_MMAP_THRESHOLD_")
    } | (GLIBC_INITIAL if hold else {})
    out = subprocess.run(
        [sys.executable, "-c", _LOOP.format(before=before)],
        env=base | env,
        capture_output=True,
        text=True,
        check=True,
        timeout=120,
    )
    return float(out.stdout.split()[-1]), out.stderr


def test_importing_the_package_keeps_the_heap_top_for_the_next_temporaries():
    """The 0.8 MB stack of the active set's rows: ~500 faults a step without, none with."""
    default, _ = _faults_per_step({"QUADRUPED_DYN_HEAP_PAD": "0"})
    padded, err = _faults_per_step({})
    assert default > 100  # glibc's default: the pages are returned and faulted in again
    assert padded < 1
    assert "QUADRUPED_DYN_HEAP_PAD" not in err


def test_the_padding_holds_whatever_the_heap_did_before_the_import():
    """Setting M_TOP_PAD freezes glibc's adaptive mmap threshold where the process's history
    left it. At glibc's initial 128 kB (held in every process here; an environment with one more
    variable once left it there unheld), the top padding alone mmapped every 0.8 MB temporary
    afresh (394 faults a step, seen in CI). With the threshold set too, none; nor after a history
    that raised the threshold (a 3 MB block freed before the import), unheld."""
    faults, _ = _faults_per_step({"QUADRUPED_DYN_REQUIRE_BROWSER": "1"})
    assert faults < 1
    raised = "x = np.ones(3_000_000 // 8); del x  # an mmapped block freed: the threshold rises"
    faults, _ = _faults_per_step({}, hold=False, before=raised)
    assert faults < 1


def test_glibc_own_setting_wins_and_a_bad_value_warns_and_keeps_the_default():
    faults, err = _faults_per_step({"MALLOC_TOP_PAD_": "0"})  # the user's choice, left to glibc
    assert faults > 100 and "QUADRUPED_DYN_HEAP_PAD" not in err
    faults, err = _faults_per_step({"QUADRUPED_DYN_HEAP_PAD": "64MB"})
    assert faults > 100
    assert (
        "QuadrupedDynWarning: QUADRUPED_DYN_HEAP_PAD must be a whole number of bytes from 0 to "
        "2147483647, got '64MB'; glibc's default heap padding is kept" in err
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
