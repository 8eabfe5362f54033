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


def _alive(procs):
    """The processes still running (a zombie waiting for its reaper has stopped)."""
    import psutil

    out = []
    for p in procs:
        try:
            if p.status() != psutil.STATUS_ZOMBIE:
                out.append(p.pid)
        except psutil.NoSuchProcess:
            pass
    return out


def _wait_dead(procs, seconds):
    deadline = time.monotonic() + seconds
    while _alive(procs) and time.monotonic() < deadline:
        time.sleep(0.05)
    return _alive(procs)


def test_sigkill_of_a_cli_sweep_leaves_no_worker(tmp_path):
    """``kill -9`` of ``quadruped-dyn sweep`` (local workers busy on walks): every child dies."""
    import psutil

    out = tmp_path / "sweep"
    # ~8 s of walks after the imports (12 walks of 4000 samples on 2 workers), far more than the
    # ~1 s it runs before the kill: 8 walks of 200 samples once ended first (results.json written)
    cmd = [sys.executable, "-m", "quadruped_dyn.cli", "sweep",
           "--periods", "0.5,0.6,0.7,0.8,0.9,1.0",
           "--strides", "0.05,0.1", "--samples-per-cycle", "4000", "--workers", "2",
           "--out", str(out), "--no-progress"]  # fmt: skip
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    children = []
    try:
        parent = psutil.Process(proc.pid)
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and proc.poll() is None:
            children = parent.children(recursive=True)
            if len(children) >= 2:
                break
            time.sleep(0.05)
        assert len(children) >= 2, "the sweep started no workers"
        time.sleep(1.0)  # the workers import and start planning
        children = parent.children(recursive=True)  # workers and multiprocessing's helper
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
        # a worker still importing when the sweep dies exits in its initializer, which on a
        # loaded 2-core machine can run seconds later: "no process left behind", not a timing
        survivors = _wait_dead(children, 30.0)
        assert not survivors, f"worker processes {survivors} outlived the killed sweep"
        assert not (out / SORTED_FILE).exists()
    finally:  # never leave a process behind, even when the test fails
        for p in children:
            if _alive([p]):
                p.kill()
        proc.kill()


def test_parent_watch_fallback_exits_an_orphan(tmp_path):
    """Where the kernel does not kill workers with their parent, the polling thread does."""
    import psutil

    script = tmp_path / "middle.py"
    script.write_text(
        textwrap.dedent(
            """
            import os, subprocess, sys, time
            # the parent's pid is passed, as the sweep passes it to its workers: os.getppid()
            # after the (slow, under load) import could already name the reaper
            code = ("import sys; from quadruped_dyn.analysis.sweep import _watch_parent; "
                    "_watch_parent(int(sys.argv[1]))")
            subprocess.Popen([sys.executable, "-c", code, str(os.getpid())])
            time.sleep(60)
            """
        )
    )
    middle = subprocess.Popen([sys.executable, str(script)])
    kids = []
    try:
        deadline = time.monotonic() + 30
        while not kids and time.monotonic() < deadline:
            kids = psutil.Process(middle.pid).children()
            time.sleep(0.05)
        assert kids
        time.sleep(1.0)  # the watcher imports the package and starts polling
        assert _alive(kids) == [kids[0].pid]  # it lives while its parent does
        middle.kill()
        middle.wait(timeout=10)
        from quadruped_dyn.analysis.sweep import PARENT_POLL_S

        # PARENT_POLL_S after the watcher runs; the margin covers its import on a loaded machine
        assert not _wait_dead(kids, PARENT_POLL_S + 30.0)
    finally:
        for p in kids:
            if _alive([p]):
                p.kill()
        middle.kill()


def test_ctrl_c_of_a_report_in_its_concurrent_steps_keeps_their_points(tmp_path):
    """SIGINT while the report's explanation steps run at once (threads sharing the workers):
    exit status 130 with one line, no process left behind, the finished points kept in the
    steps' journals, and the rerun gives the uninterrupted report's report.json byte for byte."""
    import psutil

    def report(out):
        cmd = [sys.executable, "-m", "quadruped_dyn.cli", "report", "--quick", "--gaits", "trot",
               "--compare", "none", "--workers", "2", "--no-progress",
               "--out", str(out)]  # fmt: skip
        return subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)

    reference = report(tmp_path / "reference")
    assert reference.wait(timeout=300) == 0, reference.stderr.read()
    out = tmp_path / "interrupted"
    proc = report(out)
    children = []
    try:
        parent = psutil.Process(proc.pid)
        journal = out / "sensitivity" / RESULTS_FILE
        deadline = time.monotonic() + 300
        while time.monotonic() < deadline and proc.poll() is None and _lines(journal.parent) < 1:
            time.sleep(0.02)
        assert proc.poll() is None and _lines(journal.parent) >= 1, "too late or never started"
        children = parent.children(recursive=True)
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=120) == 130
        err = proc.stderr.read().strip().splitlines()
        assert len(err) == 1 and "interrupted" in err[0], err
        assert not _wait_dead(children, 30.0), "worker processes outlived the report"
    finally:
        for p in children:
            if _alive([p]):
                p.kill()
        proc.kill()
    kept = {d.name: len(load_results(d)) for d in out.iterdir() if (d / RESULTS_FILE).exists()}
    assert kept.get("sensitivity", 0) >= 1 and not (out / "report.json").exists()
    again = report(out)
    assert again.wait(timeout=300) == 0, again.stderr.read()
    ref = (tmp_path / "reference" / "report.json").read_bytes()
    assert (out / "report.json").read_bytes() == ref


def test_ctrl_c_in_a_pool_loop_is_raised_at_the_loops_check():
    """The pool loops' SIGINT handling (quadruped_dyn.analysis.sweep._interrupts_at_checks): a
    Ctrl-C while the main thread waits on futures is only recorded, so it cannot raise inside
    concurrent.futures' lock-taking (which once hung a sweep's shutdown); the loop's check
    raises KeyboardInterrupt and puts Python's default handler back, so a second Ctrl-C acts at
    once; one not checked is raised when the block ends; another thread, or a handler of the
    application's, is left alone."""
    import threading

    from quadruped_dyn.analysis.sweep import _interrupts_at_checks

    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    with pytest.raises(KeyboardInterrupt), _interrupts_at_checks() as check:
        signal.raise_signal(signal.SIGINT)  # recorded: nothing raised here
        reached = True
        check()
    assert reached
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    with pytest.raises(KeyboardInterrupt), _interrupts_at_checks() as check:
        check()  # nothing received: no-op
        signal.raise_signal(signal.SIGINT)
        after = True
    assert after  # raised at the block's end, not at the signal
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    with _interrupts_at_checks() as check:  # no signal: nothing raised, handler restored
        check()
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler

    seen = []

    def other_thread():
        with _interrupts_at_checks() as check:
            seen.append(signal.getsignal(signal.SIGINT))
            check()

    t = threading.Thread(target=other_thread)
    t.start()
    t.join()
    assert seen == [signal.default_int_handler]  # not installed from another thread

    def own(signum, frame):
        seen.append("own")

    previous = signal.signal(signal.SIGINT, own)
    try:
        with _interrupts_at_checks() as check:
            assert signal.getsignal(signal.SIGINT) is own
            signal.raise_signal(signal.SIGINT)
            check()
        assert seen[-1] == "own"
    finally:
        signal.signal(signal.SIGINT, previous)
