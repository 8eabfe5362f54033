"""Attacks on the Dask path of sweeps and reports: bad addresses, nothing listening, a server that
is not a scheduler, the scheduler killed mid-sweep (quadruped_dyn.analysis.dask_cluster).

Each ends in one line ``quadruped-dyn CMD: error: ...`` with exit status 2, within the connection
timeout (shortened here to keep the tests quick), and a killed scheduler keeps every finished point
in the journal: a rerun computes only the others, and its results are those of a local run.
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import textwrap
import threading
import time

import pytest
from test_attacks_cli import problems, run_cli

from quadruped_dyn.analysis import dask_cluster
from quadruped_dyn.analysis.sweep import RESULTS_FILE, SORTED_FILE, run_sweep, scan_journal
from quadruped_dyn.exceptions import ClusterFailed, InvalidInput
from quadruped_dyn.robot import repository_root

pytest.importorskip("distributed")

SWEEP = ["sweep", "--gaits", "trot", "--periods", "0.8", "--strides", "0.1",
         "--samples-per-cycle", "8", "--no-progress"]  # fmt: skip
REPORT = ["report", "--quick", "--gaits", "trot", "--compare", "none", "--no-progress"]


@pytest.fixture
def short_timeout(monkeypatch):
    monkeypatch.setattr(dask_cluster, "DASK_TIMEOUT_S", 2.0)
    return 2.0


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.parametrize(
    ("address", "message"),
    [
        ("garbage", "must be an address SCHEME://HOST:PORT"),
        ("", "must be an address"),
        ("tcp://", "must be an address"),
        ("tcp://:8786", "must be an address"),
        ("tcp://host:port", "must be an address"),
        ("http://127.0.0.1:8786", "unknown scheme 'http'"),
        ("inproc://192.0.2.2/9004/1", "unknown scheme 'inproc'"),
        ("tcp://127.0.0.1:0", "port 0 out of range 1-65535"),
        ("tcp://127.0.0.1:99999", "port 99999 out of range 1-65535"),
        ("tcp://127.0.0.1:-1", "must be an address"),
        ("tcp://[::1:8786", "must be an address"),
    ],
)
@pytest.mark.parametrize("command", ["sweep", "report"])
def test_a_bad_address_is_refused_when_parsed(tmp_path, command, address, message):
    """Before: 'garbage', 'http://', '' and an inproc address were internal errors (exit 3, after
    the checks); port 99999 waited 30 s for a connection timeout."""
    argv = [*(SWEEP if command == "sweep" else REPORT), "--out", str(tmp_path / "out")]
    o = run_cli([*argv, f"--scheduler={address}"])
    assert o.status == 2 and not problems(command, o), o.err
    assert message in o.err.splitlines()[-1] and o.seconds < 5
    assert not (tmp_path / "out").exists()  # refused before any work


def test_the_api_checks_the_address_before_any_work(tmp_path):
    from quadruped_dyn.analysis.sweep import walk_grid, walk_point

    points = walk_grid(("trot",), (0.8,), (0.1,), samples_per_cycle=8)
    with pytest.raises(InvalidInput, match="invalid scheduler: 'tcp://h:70000': port 70000"):
        run_sweep(walk_point, points, directory=tmp_path / "s", scheduler="tcp://h:70000")
    assert not (tmp_path / "s").exists()
    assert dask_cluster.check_scheduler_address("127.0.0.1:8786") == "tcp://127.0.0.1:8786"
    assert dask_cluster.check_scheduler_address("tls://[::1]:8786") == "tls://[::1]:8786"


@pytest.mark.parametrize("command", ["sweep", "report"])
def test_nothing_listening_is_one_line_at_once(tmp_path, command):
    """Before: 30 s of retries, then 'cannot use: Timed out trying to connect'."""
    port = _free_port()
    argv = [*(SWEEP if command == "sweep" else REPORT), "--out", str(tmp_path / "out")]
    o = run_cli([*argv, f"--scheduler=tcp://127.0.0.1:{port}"])
    assert o.status == 2 and not problems(command, o), o.err
    assert "nothing is listening there (connection refused)" in o.err
    assert o.seconds < 20  # the report's checks and imports come first; the refusal is at once


def test_an_unknown_host_is_one_line(tmp_path):
    o = run_cli([*SWEEP, "--out", str(tmp_path / "s"), "--scheduler=tcp://nosuch.invalid:8786"])
    assert o.status == 2 and not problems("sweep", o)
    assert "unknown host 'nosuch.invalid'" in o.err


def test_a_server_that_is_not_a_scheduler_times_out(tmp_path, short_timeout):
    """A server that accepts and never answers (an HTTP server waits for a request) held the
    client forever: Client(timeout=) does not bound its handshake."""
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen()
    accepted = []
    threading.Thread(target=lambda: accepted.append(server.accept()), daemon=True).start()
    try:
        address = f"tcp://127.0.0.1:{server.getsockname()[1]}"
        o = run_cli([*SWEEP, "--out", str(tmp_path / "s"), f"--scheduler={address}"])
    finally:
        for conn, _ in accepted:
            conn.close()
        server.close()
    assert o.status == 2 and not problems("sweep", o), o.err
    assert f"no Dask handshake within {short_timeout:g} s" in o.err
    assert o.seconds < short_timeout + 10


CLUSTER = textwrap.dedent(
    """
    import time
    from distributed import LocalCluster

    if __name__ == "__main__":
        import sys
        workers = int(sys.argv[1]) if len(sys.argv) > 1 else 1
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=False,
                               protocol="tcp://", host="127.0.0.1", dashboard_address=None)
        print(cluster.scheduler_address, flush=True)
        while True:
            time.sleep(1)
    """
)


def _start_cluster(tmp_path, workers: int):
    script = tmp_path / "cluster.py"
    script.write_text(CLUSTER)
    env = {**os.environ, "PYTHONPATH": str(repository_root())}
    return subprocess.Popen(
        [sys.executable, str(script), str(workers)],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
        env=env,
    )


@pytest.fixture
def scheduler(tmp_path):
    """A real scheduler without workers in a child process; yields its address."""
    proc = _start_cluster(tmp_path, 0)
    try:
        address = proc.stdout.readline().strip()
        assert address.startswith("tcp://"), "the scheduler did not start"
        yield address
    finally:
        proc.kill()
        proc.wait(timeout=30)


@pytest.fixture
def cluster(tmp_path):
    """A real scheduler and worker in a child process; yields (process, address)."""
    proc = _start_cluster(tmp_path, 1)
    with proc:
        try:
            address = proc.stdout.readline().strip()
            assert address.startswith("tcp://"), "the cluster did not start"
            yield proc, address
        finally:
            if proc.poll() is None:
                proc.kill()
            proc.wait(timeout=30)


def test_a_scheduler_without_workers_is_one_line(tmp_path, scheduler, short_timeout):
    """Before: the futures waited forever for a worker."""
    o = run_cli([*SWEEP, "--out", str(tmp_path / "s"), f"--scheduler={scheduler}"], seconds=60)
    assert o.status == 2 and not problems("sweep", o), o.err
    assert f"no worker joined within {short_timeout:g} s" in o.err
    assert f"'dask worker {scheduler}'" in o.err


BROKEN = 'raise ImportError("broken on purpose")\n'
OTHER_VERSION = (
    '__version__ = "0.0.0"\n'
    f"__path__.append({str(repository_root() / 'quadruped_dyn')!r})  # the real modules\n"
)


@pytest.mark.parametrize(
    ("package", "message"),
    [
        (BROKEN, "cannot import quadruped_dyn.analysis.sweep (ImportError('broken on purpose'))"),
        (OTHER_VERSION, "runs quadruped_dyn 0.0.0, this process "),
    ],
)
def test_a_worker_without_this_package_is_one_line(tmp_path, scheduler, package, message):
    """A worker whose quadruped_dyn cannot be imported, or is another version, is found before
    any point is submitted (before: every point failed with the worker's ImportError, an
    internal error). The worker imports a package shadowing this one from its PYTHONPATH."""
    from distributed import Client

    fake = tmp_path / "fake" / "quadruped_dyn"
    fake.mkdir(parents=True)
    (fake / "__init__.py").write_text(package)
    env = {**os.environ, "PYTHONPATH": str(fake.parent)}
    worker = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "distributed.cli.dask_worker",
            scheduler,
            "--nworkers",
            "1",
            "--nthreads",
            "1",
            "--no-nanny",
            "--no-dashboard",
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        env=env,
        cwd=tmp_path,
    )  # fmt: skip; not in the checkout, whose package `python -m` would import first
    try:
        with Client(scheduler, timeout=30) as client:
            client.wait_for_workers(1, timeout=60)
        o = run_cli([*SWEEP, "--out", str(tmp_path / "s"), f"--scheduler={scheduler}"], seconds=60)
    finally:
        worker.kill()
        worker.wait(timeout=30)
    assert o.status == 2 and not problems("sweep", o), o.err
    assert message in o.err.strip().splitlines()[-1], o.err
    assert not (tmp_path / "s" / RESULTS_FILE).exists() or not scan_journal(tmp_path / "s").records


def _grid(periods: str, strides: str = "0.05,0.1", samples: int = 16) -> list[str]:
    return ["sweep", "--gaits", "trot", "--periods", periods, "--strides", strides,
            "--samples-per-cycle", str(samples), "--no-progress"]  # fmt: skip


def test_a_scheduler_killed_mid_sweep_keeps_the_finished_points(tmp_path, cluster, short_timeout):
    """Before: the futures' FutureCancelledError was an internal error (exit 3) printed after a
    logged traceback of every reconnection attempt."""
    proc, address = cluster
    # a whole sweep on the cluster gives the results of a local run, bit for bit
    on_cluster, local = tmp_path / "c", tmp_path / "l"
    o = run_cli([*_grid("0.6", "0.1"), "--out", str(on_cluster), f"--scheduler={address}"])
    assert o.status == 0 and not problems("sweep", o), o.err
    assert run_cli([*_grid("0.6", "0.1"), "--out", str(local), "--workers", "1"]).status == 0
    assert (on_cluster / SORTED_FILE).read_bytes() == (local / SORTED_FILE).read_bytes()

    # a sweep of 6 points: the scheduler is killed once the first point is in the journal
    out = tmp_path / "k"
    journal = out / RESULTS_FILE

    def kill_after_first_point() -> None:
        t_end = time.monotonic() + 60
        while time.monotonic() < t_end:
            if journal.exists() and journal.read_bytes().count(b"\n") >= 1:
                os.kill(proc.pid, signal.SIGKILL)
                return
            time.sleep(0.05)

    killer = threading.Thread(target=kill_after_first_point, daemon=True)
    killer.start()
    # points long enough (~0.1 s each) that the sweep is still running when the killer,
    # polling every 50 ms, sees the first one: at 16 samples the six took ~0.1 s in all, and
    # a sweep that ends first leaves no journal to see
    grid = _grid("0.5,0.7,0.9", samples=1000)
    o = run_cli([*grid, "--out", str(out), f"--scheduler={address}"], seconds=60)
    killer.join(timeout=5)
    assert proc.poll() is not None, "the scheduler was not killed"
    assert o.status == 2 and not problems("sweep", o), o.err
    line = o.err.strip().splitlines()[-1]
    assert "lost during the sweep" in line and "kept in the journal" in line
    assert not any("Traceback" in x or "distributed." in x for x in o.err.splitlines()[:-1])
    kept = scan_journal(out)
    assert kept.n_dropped == 0 and len(kept.records) >= 1
    assert f"the {len(kept.records)} points finished" in line

    # the rerun, local, computes only the points the cluster did not finish
    o = run_cli([*grid, "--out", str(out), "--workers", "1"])
    assert o.status == 0, o.err
    assert f"6 points ({6 - len(kept.records)} computed, {len(kept.records)} cached)" in o.out
    results = json.loads((out / SORTED_FILE).read_text())
    assert len(results) == 6


def test_lost_cluster_errors_are_cluster_failed():
    """The cluster's failures (cancelled futures, a worker killed repeatedly on a point) are
    ClusterFailed; a point's own exception is not."""
    from distributed.client import FutureCancelledError
    from distributed.scheduler import KilledWorker

    class Future:
        def __init__(self, exc):
            self.exc = exc

        def result(self):
            raise self.exc

    class Client:
        loop = None

        def __init__(self, exc):
            self.exc = exc

        def submit(self, func, params, key, pure):
            return Future(self.exc)

        def cancel(self, futures):
            pass

    class Journal:
        def append(self, key, params, result):
            raise AssertionError("nothing finished")

    class Bar:
        def update(self, n=1):
            pass

    def run(exc):
        dask_cluster._compute(
            Client(exc), lambda fs, loop: fs, dict, [("k", {})], "tcp://h:1", Journal(), {}, Bar()
        )

    for exc in (FutureCancelledError("k", "scheduler-connection-lost"), KilledWorker("k", None, 3)):
        with pytest.raises(ClusterFailed, match="lost during the sweep"):
            run(exc)
    with pytest.raises(ZeroDivisionError):
        run(ZeroDivisionError("a point's own bug"))
