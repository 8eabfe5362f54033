"""Sweeps killed by SIGINT and SIGKILL keep every finished point; a rerun completes them and the
stored results equal an uninterrupted run's bit for bit (issue: hardening)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time

import pytest

from quadruped_dyn.analysis.sweep import RESULTS_FILE, SORTED_FILE, load_results

N_POINTS = 24

SCRIPT = textwrap.dedent(
    """
    import math, os, sys, time
    from quadruped_dyn.analysis.sweep import run_sweep

    def point(params):
        time.sleep(float(os.environ.get("SWEEP_TEST_SLEEP", "0")))  # not a parameter
        x = params["i"]
        return {"value": math.sin(x) * 1e3 / 7.0, "square": x * x}

    if __name__ == "__main__":
        directory, workers = sys.argv[1], int(sys.argv[2])
        points = [{"i": i} for i in range(N_POINTS)]
        run_sweep(point, points, directory=directory, workers=workers, progress=False)
    """
).replace("N_POINTS", str(N_POINTS))


def _start(script, directory, workers, sleep):
    env = {**os.environ, "SWEEP_TEST_SLEEP": str(sleep)}
    return subprocess.Popen(
        [sys.executable, str(script), str(directory), str(workers)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        env=env,
    )


def _lines(directory):
    path = directory / RESULTS_FILE
    return path.read_text().count("\n") if path.exists() else 0


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGKILL], ids=["SIGINT", "SIGKILL"])
@pytest.mark.parametrize("workers", [1, 2])
def test_killed_sweep_loses_nothing_and_resumes_identically(tmp_path, sig, workers):
    script = tmp_path / "sweep_script.py"
    script.write_text(SCRIPT)
    reference = tmp_path / "reference"
    ref = _start(script, reference, 1, 0.0)
    assert ref.wait(timeout=120) == 0, ref.stderr.read().decode()

    killed = tmp_path / "killed"
    proc = _start(script, killed, workers, 0.15)
    deadline = time.monotonic() + 120
    while _lines(killed) < 4 and time.monotonic() < deadline:
        time.sleep(0.02)
    assert _lines(killed) >= 4, "the sweep did not start"
    proc.send_signal(sig)
    proc.wait(timeout=60)
    if sig == signal.SIGKILL and workers > 1:
        time.sleep(0.5)  # orphaned workers find their parent gone and stop
    kept = load_results(killed)
    assert 4 <= len(kept) < N_POINTS, "the kill came too late to test anything"
    assert not (killed / SORTED_FILE).exists()  # an unfinished sweep has no final file
    # every kept point is a complete, correct result
    full = json.loads((reference / SORTED_FILE).read_text())
    by_key = {row["key"]: row for row in full}
    for key, row in kept.items():
        assert row["result"] == by_key[key]["result"]

    again = _start(script, killed, workers, 0.0)
    assert again.wait(timeout=120) == 0, again.stderr.read().decode()
    assert (killed / SORTED_FILE).read_bytes() == (reference / SORTED_FILE).read_bytes()
