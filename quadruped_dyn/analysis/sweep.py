r"""Resumable parallel sweeps over walks: gaits × periods × strides (docs/sweeps.md).

A sweep is a list of **points**, each a dict of JSON values (its parameters), and a **point
function** ``func(params) -> dict`` (a picklable top-level function returning JSON values).

* **Keys.** A point's key is the SHA-256 of its canonical JSON (sorted keys, floats by ``repr``,
  which round-trips exactly), so the same parameters always have the same key.
* **Storage.** Results are stored as each point finishes: one JSON line
  ``{"check", "key", "params", "result"}`` appended to ``DIR/results.jsonl``, flushed and
  ``fsync``-ed. An interrupted sweep (Ctrl-C, a crash, a failing point) keeps every finished
  point; a rerun reads the file and computes only the missing points.
* **Integrity.** ``check`` is the SHA-256 of the record's canonical JSON without it
  (:func:`record_check`). A record is used only if its check and its key hold; any other line (a
  flipped digit, a torn last line after a crash, bytes that are not UTF-8 or not JSON, a line
  longer than :data:`MAX_RECORD_BYTES`, a record of the older format without ``check``) is
  dropped, its point recomputed, and a :class:`~quadruped_dyn.exceptions.QuadrupedDynWarning`
  says how many were dropped; the journal is then rewritten (atomically) with the valid records
  only, so the warning is given once. Old journals are thus recomputed, never trusted: their
  results cannot be told from corrupted ones (docs/limits.md).
* **Determinism.** Each point is computed by a deterministic function of its parameters alone,
  and JSON floats round-trip bitwise, so a result does not depend on which worker computed it,
  in which order, or in which run. On completion the sweep writes ``DIR/results.json``, every
  point sorted by key, atomically (:func:`quadruped_dyn.fileio.atomic_write`): it is bitwise
  identical whatever the worker count and whether the sweep was interrupted and resumed.
* **Execution.** ``workers=1``: in this process. Otherwise local worker processes
  (:class:`concurrent.futures.ProcessPoolExecutor`, ``spawn`` start method, so workers do not
  inherit the parent's threads or Pinocchio state; default one per core). Workers die with the
  sweep: on Linux the kernel kills them when their parent dies (``PR_SET_PDEATHSIG``), elsewhere
  a thread in each worker polls the parent's pid every :data:`PARENT_POLL_S` seconds, so a
  ``kill -9`` of the sweep leaves no worker behind. A worker ends without the interpreter's
  teardown, which the pool's shutdown would wait for (:func:`_exit_now`). Successive sweeps in
  a :func:`shared_workers` block (the report's) share one pool. With ``scheduler`` the
  address of a Dask distributed scheduler (``tcp://host:8786``), the points run on that cluster
  (the workers need this package installed). A :mod:`tqdm` progress bar shows points done and the
  estimated time left.

* **Checks first.** Before the first point is computed, ``run_sweep`` checks every point with the
  point function's ``check_params`` (or its ``check`` argument): a point that cannot be computed
  (a robot that does not load, an unknown gait, a value out of range) fails the whole sweep at
  once, instead of being computed, and cached, as an infeasible point in every worker.

:func:`walk_point` is the point function of a walk: plan, QP torques (``planners.wholebody``),
feasibility and the energies of eq. (20)-(22). :func:`walk_grid` builds the points of
gaits × periods × strides, :func:`walk_params` one point (every parameter checked by
:func:`check_walk_params`). The robot of a walk point is a registered name, or a URDF or MJCF
file, as ``quadruped-dyn plan --robot`` accepts: the point then holds the file's absolute path
and the SHA-256 of its content (``robot_sha256``), so a changed file has new keys and is
recomputed, and a worker that finds the file changed refuses to compute the point.
:func:`load_sweep` reads a sweep directory as a pandas DataFrame, one row per point
(docs/sweeps.md).
"""

from __future__ import annotations

import atexit
import contextlib
import ctypes
import hashlib
import importlib
import json
import math
import multiprocessing
import os
import signal
import sys
import threading
import time
import warnings
from collections.abc import Callable, Iterable, Iterator, Sequence
from concurrent.futures import (
    FIRST_COMPLETED,
    CancelledError,
    Future,
    ProcessPoolExecutor,
    wait,
)
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING, Any

from quadruped_dyn.analysis.dask_cluster import check_scheduler_address, run_on_cluster
from quadruped_dyn.exceptions import (
    InvalidInput,
    QuadrupedDynError,
    QuadrupedDynWarning,
    WriteFailed,
)
from quadruped_dyn.fileio import atomic_write, make_dir
from quadruped_dyn.validation import MAX_ITER, bounded_int, check_workers

if TYPE_CHECKING:
    import pandas

__all__ = [
    "COLUMN_UNITS",
    "MAX_RECORD_BYTES",
    "RESULTS_FILE",
    "SORTED_FILE",
    "JournalScan",
    "SweepResult",
    "cached_robot",
    "concurrently",
    "check_walk_params",
    "describe_failure",
    "engine_fingerprint",
    "evaluate_walk",
    "load_results",
    "load_sweep",
    "point_key",
    "record_check",
    "point_robot",
    "robot_file_digest",
    "run_sweep",
    "scan_journal",
    "shared_workers",
    "shares_workers",
    "submit_shared",
    "walk_grid",
    "walk_params",
    "walk_point",
]

RESULTS_FILE = "results.jsonl"
"""Journal of finished points in a sweep directory (one JSON line per point)."""

SORTED_FILE = "results.json"
"""All points of a completed sweep, sorted by key (bitwise reproducible)."""

MAX_RECORD_BYTES = 1024 * 1024
"""Longest journal line read [bytes]; a walk point's record is about 1 kB. Longer lines are
dropped (and their points recomputed) without being held in memory."""

PARENT_POLL_S = 0.5
"""Interval [s] at which a local worker checks that its parent lives, where the kernel cannot
kill it with its parent (not Linux)."""

_PR_SET_PDEATHSIG = 1  # <linux/prctl.h>


def _canonical(obj) -> str:
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=True)


def point_key(params: dict) -> str:
    """Stable key of a point: SHA-256 (hex) of its canonical JSON.

    Args:
        params: The point's parameters (JSON values).

    Raises:
        InvalidInput: If the parameters are not JSON-serialisable.
    """
    try:
        text = _canonical(params)
    except (TypeError, ValueError) as exc:
        raise InvalidInput("params", f"not JSON-serialisable: {exc}") from None
    return hashlib.sha256(text.encode()).hexdigest()


def record_check(key: str, params: dict, result: dict) -> str:
    """Checksum of a journal record: SHA-256 (hex) of the canonical JSON of its three fields.

    Args:
        key: The point's key (:func:`point_key` of ``params``).
        params: The point's parameters.
        result: The point function's result.
    """
    text = _canonical({"key": key, "params": params, "result": result})
    return hashlib.sha256(text.encode()).hexdigest()


@dataclass(frozen=True)
class JournalScan:
    """What a sweep journal holds.

    Attributes:
        records: The valid records, ``{key: {"params", "result"}}`` (the first valid one of a key).
        n_dropped: Lines dropped: not UTF-8, not JSON, too long, not a record, a failed checksum
            or key, or without a checksum (``n_unchecked`` of them).
        n_unchecked: Of those, records of the older format without a ``check`` field.
        n_lines: Lines read.
    """

    records: dict[str, dict]
    n_dropped: int
    n_unchecked: int
    n_lines: int


def _journal_lines(path: Path) -> Iterable[bytes | None]:
    """The journal's lines as bytes; None for a line longer than MAX_RECORD_BYTES (skipped)."""
    with path.open("rb") as fh:
        while True:
            line = fh.readline(MAX_RECORD_BYTES + 1)
            if not line:
                return
            if len(line) > MAX_RECORD_BYTES and not line.endswith(b"\n"):
                while line and not line.endswith(b"\n"):  # skip the rest, in bounded pieces
                    line = fh.readline(MAX_RECORD_BYTES)
                yield None
                continue
            yield line


def _parse_record(line: bytes) -> tuple[str, dict] | str:
    """A verified record ``(key, {"params", "result"})``, or why the line is dropped."""
    try:
        rec = json.loads(line.decode("utf-8"))
    except (UnicodeDecodeError, ValueError, RecursionError):  # also over-long integers
        return "unreadable"
    if not isinstance(rec, dict):
        return "unreadable"
    key, params, result = rec.get("key"), rec.get("params"), rec.get("result")
    if not (isinstance(key, str) and isinstance(params, dict) and isinstance(result, dict)):
        return "unreadable"
    if "check" not in rec:
        return "unchecked"
    if set(rec) != {"check", "key", "params", "result"}:
        return "unreadable"
    try:
        if rec["check"] != record_check(key, params, result) or key != point_key(params):
            return "mismatch"
    except (InvalidInput, ValueError, RecursionError):
        return "unreadable"
    return key, {"params": params, "result": result}


def scan_journal(directory: str | Path) -> JournalScan:
    """Read and verify a sweep directory's journal (module docstring, "Integrity").

    Args:
        directory: The sweep directory.

    Returns:
        The valid records and the counts of dropped lines (all zero for no journal).

    Raises:
        InvalidInput: The journal exists but is not a regular file, or cannot be read.
    """
    path = Path(directory) / RESULTS_FILE
    out: dict[str, dict] = {}
    dropped = unchecked = lines = 0
    if not path.exists() and not path.is_symlink():
        return JournalScan(out, 0, 0, 0)
    if path.is_symlink() or not path.is_file():
        raise InvalidInput(
            "directory",
            f"{path} is not a regular file (a folder or a link); it must be the journal",
        )
    try:
        for line in _journal_lines(path):
            if line is not None and not line.strip():
                continue  # an empty line (e.g. the newline after a torn record) is no record
            lines += 1
            parsed = _parse_record(line) if line is not None else "too long"
            if isinstance(parsed, str):
                dropped += 1
                unchecked += parsed == "unchecked"
                continue
            key, rec = parsed
            out.setdefault(key, rec)
    except OSError as exc:
        raise InvalidInput("directory", f"{path}: cannot read ({exc.strerror or exc})") from exc
    return JournalScan(out, dropped, unchecked, lines)


def load_results(directory: str | Path) -> dict[str, dict]:
    """The verified finished points of a sweep directory, ``{key: {"params", "result"}}``.

    Only records whose checksum and key hold are returned (:func:`scan_journal`); the first valid
    record of a key wins.

    Args:
        directory: The sweep directory.
    """
    return scan_journal(directory).records


def _rewrite_journal(directory: Path, records: dict[str, dict]) -> None:
    """Replace the journal by its valid records (after some were dropped), atomically."""
    text = "".join(
        _record_line(key, rec["params"], rec["result"]).decode() for key, rec in records.items()
    )
    atomic_write(directory / RESULTS_FILE, text)


def _record_line(key: str, params: dict, result: dict) -> bytes:
    try:
        check = record_check(key, params, result)
        line = _canonical({"check": check, "key": key, "params": params, "result": result})
    except (TypeError, ValueError) as exc:
        raise InvalidInput("result", f"point function returned non-JSON values: {exc}") from None
    return line.encode() + b"\n"


#: Units of the columns of :func:`load_sweep` for walk and max-stride points ("-": none).
COLUMN_UNITS = {
    "params.period": "s",
    "params.stride": "m",
    "params.swing_height": "m",
    "params.mu": "-",
    "params.s_max": "m",
    "params.tol": "m",
    "params.s_stable": "m",
    "result.speed": "m/s",
    "result.max_torque_ratio": "-",
    "result.E_e": "J",
    "result.E_m": "J",
    "result.P": "J/m",
    "result.stride": "m",
    "result.upper": "m",
}


def _flatten(obj: dict, prefix: str, out: dict[str, Any]) -> None:
    for name, value in obj.items():
        column = f"{prefix}.{name}"
        if isinstance(value, dict) and value:
            _flatten(value, column, out)
        else:
            out[column] = value


def _sorted_records(directory: Path) -> list[dict]:
    """Records ``{"key", "params", "result"}`` of a sweep directory, sorted by key."""
    if not directory.exists():
        raise InvalidInput("directory", f"{directory}: no such sweep folder")
    if not directory.is_dir():
        raise InvalidInput("directory", f"{directory} is a file, not a sweep folder")
    if (directory / RESULTS_FILE).is_file():
        stored = load_results(directory)
        return [{"key": k, **stored[k]} for k in sorted(stored)]
    sorted_file = directory / SORTED_FILE
    if not sorted_file.is_file():
        raise InvalidInput(
            "directory",
            f"{directory} is not a sweep folder: it holds neither {RESULTS_FILE} nor {SORTED_FILE}",
        )
    try:
        records = json.loads(sorted_file.read_text(encoding="utf-8"))
        ok = isinstance(records, list) and all(r["key"] == point_key(r["params"]) for r in records)
    except (json.JSONDecodeError, KeyError, TypeError, InvalidInput) as exc:
        raise InvalidInput("directory", f"{sorted_file}: not a sweep's results ({exc})") from None
    if not ok:
        raise InvalidInput("directory", f"{sorted_file}: records whose keys do not match")
    return sorted(records, key=lambda r: r["key"])


def load_sweep(directory: str | Path) -> pandas.DataFrame:
    """The finished points of a sweep as a table, one row per point (docs/sweeps.md).

    Reads the journal ``results.jsonl`` as :func:`load_results` does (so a running or interrupted
    sweep gives the points finished so far), or, when only it is there, the sorted
    ``results.json`` of a completed sweep.

    Columns: ``key`` (the point's key), then ``params.<name>`` for each parameter and
    ``result.<name>`` for each result value, nested dicts flattened with dots
    (``result.a.b``), lists kept as Python lists. Points of different kinds (a report sweep mixes
    walk and max-stride points) share one table; a column a point does not have is missing
    (NaN or None) in its row. JSON ``NaN`` stays NaN, ``null`` becomes None or NaN. Rows are in
    key order (the order of ``results.json``): the same table whatever the worker count and
    however often the sweep was resumed.

    Units, in ``DataFrame.attrs["units"]`` for the columns present: walk points
    (:func:`walk_params`, :func:`walk_point`): ``params.period`` [s], ``params.stride`` [m],
    ``params.swing_height`` [m], ``params.mu`` [-], ``result.speed`` [m/s],
    ``result.max_torque_ratio`` [-], ``result.E_e`` and ``result.E_m`` [J] per cycle,
    ``result.P`` [J/m]; max-stride points additionally ``params.s_max``, ``params.tol``,
    ``params.s_stable``, ``result.stride``, ``result.upper`` [m] (:data:`COLUMN_UNITS`).

    Args:
        directory: A sweep directory (written by :func:`run_sweep`).

    Returns:
        A :class:`pandas.DataFrame`, one row per finished point.

    Raises:
        InvalidInput: The folder does not exist, is a file, or holds no sweep results.
    """
    import pandas

    records = _sorted_records(Path(directory))
    rows = []
    for rec in records:
        if not (isinstance(rec["params"], dict) and isinstance(rec["result"], dict)):
            raise InvalidInput("directory", f"point {rec['key']}: params and result must be dicts")
        row: dict[str, Any] = {"key": rec["key"]}
        _flatten(rec["params"], "params", row)
        _flatten(rec["result"], "result", row)
        rows.append(row)
    columns: dict[str, None] = {"key": None}
    for prefix in ("params.", "result."):
        for row in rows:
            columns.update((c, None) for c in row if c.startswith(prefix))
    table = pandas.DataFrame.from_records(rows, columns=list(columns))
    table.attrs["units"] = {c: u for c, u in COLUMN_UNITS.items() if c in columns}
    return table


@dataclass(frozen=True)
class SweepResult:
    """A completed sweep.

    Attributes:
        points: The points' parameters, in the order given (duplicates removed).
        results: The point function's result for each point, same order.
        keys: Each point's key, same order.
        n_cached: Points found already computed in the directory.
        n_computed: Points computed by this run.
        directory: The sweep directory.
        n_dropped: Journal lines dropped as invalid when the run started (their points, if
            part of this sweep, are among ``n_computed``).
    """

    points: tuple[dict, ...]
    results: tuple[dict, ...]
    keys: tuple[str, ...]
    n_cached: int
    n_computed: int
    directory: Path
    n_dropped: int = 0


class _Journal:
    """Appends finished points to the results file, one checksummed, fsync-ed line each.

    The file is unbuffered: a record is on disk when :meth:`append` returns, and a failed write
    (a full disk) leaves at most a torn last line, which the next run drops and says so.
    """

    def __init__(self, directory: Path):
        self.path = directory / RESULTS_FILE
        try:
            self._fh = self.path.open("ab", buffering=0)
        except OSError as exc:
            raise WriteFailed(self.path, exc.strerror or type(exc).__name__) from exc
        try:
            if self._fh.tell() > 0:  # a torn last line must not swallow the next record
                with self.path.open("rb") as rd:
                    rd.seek(-1, os.SEEK_END)
                    if rd.read(1) != b"\n":
                        self._write(b"\n")
        except BaseException:
            self._fh.close()
            raise

    def _write(self, data: bytes) -> None:
        view = memoryview(data)
        try:
            while view:
                view = view[self._fh.write(view) :]
            os.fsync(self._fh.fileno())
        except OSError as exc:  # e.g. a full disk: the records written before are kept
            reason = exc.strerror or type(exc).__name__
            raise WriteFailed(self.path, reason, "the points finished before are kept") from exc

    def append(self, key: str, params: dict, result: dict) -> None:
        self._write(_record_line(key, params, result))

    def close(self) -> None:
        self._fh.close()


def _progress(total: int, initial: int, desc: str, enabled: bool):
    from tqdm.auto import tqdm

    return tqdm(total=total, initial=initial, desc=desc, unit="pt", disable=not enabled)


def _check_workers(workers: int | None) -> int:
    if workers is None:
        return os.cpu_count() or 1
    return check_workers(workers)


def run_sweep(
    func: Callable[[dict], dict],
    points: Iterable[dict],
    *,
    directory: str | Path,
    workers: int | None = None,
    scheduler: str | None = None,
    progress: bool = True,
    desc: str = "sweep",
    check: Callable[[dict], None] | None = None,
) -> SweepResult:
    """Compute the missing points of a sweep, storing each as it finishes (module docstring).

    Kept in one piece: the journal, the progress bar and the result file are opened, used and closed
    in one try/finally so an interrupted run keeps what it finished; the body is 54 lines, the rest
    is its documentation.

    Args:
        func: Point function, params dict -> result dict (JSON values); top level and picklable.
            Deterministic: its result must depend on the parameters only. It may carry a
            ``check_params(params)`` attribute (as :func:`walk_point` does), the default of
            ``check``.
        points: The points' parameters (JSON values); duplicates are computed once.
        directory: The sweep directory (created, with its parents); holds ``results.jsonl``
            and, on completion, ``results.json``.
        workers: Local worker processes, at most 4 per core (default: one per core; 1 runs in
            this process). Ignored with ``scheduler``.
        scheduler: Address of a Dask distributed scheduler (``tcp://host:8786``), or None for
            local processes. Checked before any work; a scheduler that cannot be reached or is
            lost ends the sweep with ClusterFailed (:mod:`quadruped_dyn.analysis.dask_cluster`).
        progress: Show a progress bar.
        desc: Label of the progress bar.
        check: Called on every point's parameters, in this process, before any point is
            computed; raises on a point that cannot be computed. Default ``func.check_params``
            when the point function has one, else none.

    Returns:
        Every point's result, in the order of ``points``.

    Warns:
        QuadrupedDynWarning: Journal lines were dropped (failed checksum, unreadable, older
            format); their points are recomputed.

    Raises:
        InvalidInput: On bad workers, a bad scheduler address, non-JSON parameters or results,
            or a ``directory`` that is a file.
        WriteFailed: The journal or ``results.json`` cannot be written (full disk, read-only).
        ClusterFailed: With ``scheduler``: it cannot be reached, or was lost; the points
            finished before are kept.
        QuadrupedDynError: Whatever ``check`` raises, before any point is computed.
        Exception: Whatever a point raises; the points finished before are kept.
        KeyboardInterrupt: On Ctrl-C; the points finished before are kept.
    """
    directory = Path(directory)
    n_workers = _check_workers(workers)
    if scheduler is not None:
        scheduler = check_scheduler_address(scheduler)  # before any work
    check = check if check is not None else getattr(func, "check_params", None)
    ordered: dict[str, dict] = {}
    for params in points:
        if not isinstance(params, dict):
            raise InvalidInput("points", f"each point must be a dict of parameters, got {params!r}")
        ordered.setdefault(point_key(params), params)
    if check is not None:
        for params in ordered.values():  # every point, cached ones too: all before any work
            check(params)
    make_dir(directory, name="directory")
    scan = scan_journal(directory)
    if scan.n_dropped:
        old = f", {scan.n_unchecked} of them without a checksum (older format)"
        warnings.warn(
            QuadrupedDynWarning(
                f"sweep journal {directory / RESULTS_FILE}: {scan.n_dropped} of {scan.n_lines} "
                f"records dropped (failed checksum or unreadable"
                f"{old if scan.n_unchecked else ''}); their points are recomputed"
            ),
            stacklevel=2,
        )
        _rewrite_journal(directory, scan.records)
    done = {k: v for k, v in scan.records.items() if k in ordered}
    missing = [(k, p) for k, p in ordered.items() if k not in done]
    journal = _Journal(directory)
    bar = _progress(len(ordered), len(done), desc, progress)
    try:
        if not missing:
            pass
        elif scheduler is not None:
            run_on_cluster(func, missing, scheduler, journal, done, bar)
        elif n_workers == 1 or (len(missing) == 1 and not _sharing(n_workers)):
            for key, params in missing:
                result = func(params)
                journal.append(key, params, result)
                done[key] = {"params": params, "result": result}
                bar.update(1)
        else:
            pool = _shared[-1] if _sharing(n_workers) else None
            _run_pool(func, missing, min(n_workers, len(missing)), journal, done, bar, pool)
    finally:
        bar.close()
        journal.close()
    # Results as read back from JSON, so a fresh and a resumed run return identical values.
    stored = load_results(directory)
    records = [{"key": k, **stored[k]} for k in sorted(ordered)]
    atomic_write(directory / SORTED_FILE, _canonical(records) + "\n")
    keys = tuple(ordered)
    return SweepResult(
        points=tuple(stored[k]["params"] for k in keys),
        results=tuple(stored[k]["result"] for k in keys),
        keys=keys,
        n_cached=len(ordered) - len(missing),
        n_computed=len(missing),
        directory=directory,
        n_dropped=scan.n_dropped,
    )


def _die_with_parent_linux() -> bool:
    """Ask the kernel to SIGKILL this process when its parent dies; False if not possible."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        return libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0) == 0
    except (OSError, AttributeError):
        return False


def _watch_parent(parent: int) -> None:
    """Exit this process as soon as its parent is gone (the portable fallback)."""
    while os.getppid() == parent:
        time.sleep(PARENT_POLL_S)
    os._exit(1)


def _exit_now() -> None:
    """End a worker without the interpreter's teardown (an ``atexit`` handler, module docstring).

    A worker that has left its task loop has sent every result (the pool's result queue writes
    synchronously) and holds no file open, so freeing its modules one by one (about 0.4 s with
    Pinocchio, MuJoCo and matplotlib loaded), which the pool's shutdown waits for, does nothing
    of use. The standard streams are flushed first.
    """
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()
    os._exit(0)


def _worker_init(parent: int, preload: tuple[str, ...] = ()) -> None:
    """Initializer of a local worker: die with the sweep process ``parent`` (module docstring).

    Args:
        parent: The pid of the sweep process that started this worker.
        preload: Modules to import now, before the first point.
    """
    if not _die_with_parent_linux():
        threading.Thread(target=_watch_parent, args=(parent,), daemon=True).start()
    if os.getppid() != parent:  # the parent died before the kernel was asked to watch it
        os._exit(1)
    atexit.register(_exit_now)  # run first at the worker's exit: registered last
    for name in preload:
        importlib.import_module(name)


def _new_pool(n_workers: int, preload: tuple[str, ...] = ()) -> ProcessPoolExecutor:
    """A pool of ``n_workers`` spawned processes that die with this one (module docstring)."""
    ctx = multiprocessing.get_context("spawn")
    return ProcessPoolExecutor(
        max_workers=n_workers,
        mp_context=ctx,
        initializer=_worker_init,
        initargs=(os.getpid(), preload),
    )


class _SharedPool:
    """The pool of :func:`shared_workers`, its workers spawned by the thread entering the block.

    That thread must be their parent: the kernel's parent-death signal (``PR_SET_PDEATHSIG``,
    :func:`_worker_init`) follows the thread that spawned a process, so workers spawned from a
    step thread of :func:`concurrently` were killed when that thread ended, one of them once
    while holding the pool's queue lock, and the pool's shutdown then waited forever.
    """

    def __init__(self, n_workers: int, preload: tuple[str, ...]) -> None:
        self.n_workers = n_workers
        self.preload = preload
        self.pool: ProcessPoolExecutor | None = None
        self.closed = False
        self.lock = threading.Lock()  # the report's steps start sweeps from several threads

    def get(self) -> ProcessPoolExecutor:
        with self.lock:
            if self.closed:
                raise CancelledError("the report's other steps were cancelled")
            if self.pool is None:
                self.pool = _new_pool(self.n_workers, self.preload)
            return self.pool

    def close(self) -> None:
        """Take no new points: each sweep then cancels its queued ones (:func:`_run_pool`).

        The running points finish and are kept; the block's end shuts the pool down.
        (``shutdown(wait=False, cancel_futures=True)`` here left some futures pending forever.)
        """
        with self.lock:
            self.closed = True

    def start(self) -> None:
        """Spawn every worker now (a process per task submitted while none is idle)."""
        pool = self.get()
        for _ in range(self.n_workers):
            pool.submit(int)


_shared: list[_SharedPool] = []  # the innermost shared_workers block last


@contextlib.contextmanager
def shared_workers(workers: int | None = None, preload: Sequence[str] = ()) -> Iterator[None]:
    """Within the block, the local sweeps of ``workers`` processes share one pool of them.

    Each :func:`run_sweep` otherwise starts its own pool and shuts it down at its end: a spawned
    worker imports the package and builds its robot again, about 1-2 s of wall time per sweep
    on 2 cores, which the report, six sweeps in a row, paid six times. The shared pool's
    workers are started when the block is entered (by this thread, their parent) and shut down
    when it ends (also on an error or Ctrl-C: pending points are cancelled, the running ones
    finish, as in a sweep's own pool). A sweep with another worker count, or on a Dask
    scheduler, is not affected.

    Args:
        workers: The worker count of the sweeps that share the pool (default one per core;
            with 1 there is no pool).
        preload: Modules each worker imports first, while this process works on.

    Raises:
        InvalidInput: On a bad worker count.
    """
    shared = _SharedPool(_check_workers(workers), tuple(preload))
    if shared.n_workers > 1:
        shared.start()  # here, in the thread that also ends the block (class docstring)
    _shared.append(shared)
    try:
        yield
    finally:
        _shared.remove(shared)
        if shared.pool is not None:
            shared.pool.shutdown(wait=True, cancel_futures=True)


WAKE_S = 0.2
"""Seconds between the wake-ups of a thread waiting for points or steps. A signal (Ctrl-C) is
delivered to any thread of the process, but Python handles it in the main thread only when that
thread runs: one blocked in a wait without a timeout never saw it (the report went on)."""


@contextlib.contextmanager
def _interrupts_at_checks() -> Iterator[Callable[[], None]]:
    """Ctrl-C raised where the caller checks (after a wait returns), not inside the futures' code.

    Python's default handler raises KeyboardInterrupt at whatever bytecode the main thread is
    running, which can be inside ``concurrent.futures.wait`` while it takes the futures' locks
    one by one: the locks taken so far are never released, the pool's thread that completes
    those futures then blocks on them, and the pool's shutdown, which waits for that thread,
    hangs (seen once in the test suite: a SIGINT to a 2-worker sweep that had not ended 60 s
    later). Within the block, in the main thread and with Python's default handler installed,
    SIGINT is only recorded, and the check the block yields raises KeyboardInterrupt (and
    restores the default handler, so a second Ctrl-C interrupts at once, as before); one
    recorded and not raised by the block's end is raised then. In another thread, or where the
    application installed a handler of its own, nothing changes and the check does nothing.
    """
    if (
        threading.current_thread() is not threading.main_thread()
        or signal.getsignal(signal.SIGINT) is not signal.default_int_handler
    ):
        yield lambda: None
        return
    received: list[int] = []

    def record(signum: int, frame: Any) -> None:
        received.append(signum)

    def check() -> None:
        if received:
            received.clear()
            signal.signal(signal.SIGINT, signal.default_int_handler)
            raise KeyboardInterrupt

    signal.signal(signal.SIGINT, record)
    try:
        yield check
    finally:
        if signal.getsignal(signal.SIGINT) is record:
            signal.signal(signal.SIGINT, signal.default_int_handler)
    check()


def concurrently(steps: dict[str, Callable[[], Any]], *, parallel: bool) -> dict[str, Any]:
    """Run independent steps that each run sweeps, one thread each, and return their results.

    Their sweeps' points then share the worker processes of a :func:`shared_workers` block at
    once, instead of one sweep's last points leaving workers idle. (On a Dask cluster a failing
    step would not cancel the others' points: the report runs its steps one after the other
    there.)
    The steps must not share mutable state other than what the engine documents as safe to
    share between threads (docs/threads.md). On an error or Ctrl-C in any step the points not
    yet started are cancelled, the running ones finish, and the first error is raised. With
    ``parallel`` False the steps run one after the other in this thread (the points are then
    computed in this process, where threads would only take turns).

    Args:
        steps: Name -> a step without arguments.
        parallel: Run the steps in threads.

    Returns:
        Name -> the step's result, in the order of ``steps``.
    """
    if not parallel or len(steps) < 2:
        return {name: step() for name, step in steps.items()}

    from concurrent.futures import FIRST_EXCEPTION, ThreadPoolExecutor

    with (
        ThreadPoolExecutor(len(steps), thread_name_prefix="report-step") as threads,
        _interrupts_at_checks() as check_interrupt,
    ):
        futures = {name: threads.submit(step) for name, step in steps.items()}
        try:
            finished: set[Future[Any]] = set()
            while len(finished) < len(futures):  # woken often: Ctrl-C reaches this thread
                finished, _ = wait(futures.values(), WAKE_S, return_when=FIRST_EXCEPTION)
                check_interrupt()
                failed = [f for f in finished if f.exception() is not None]
                if failed:
                    break
        except BaseException:  # Ctrl-C while waiting
            _cancel_the_rest(futures.values())
            raise
        if failed:
            _cancel_the_rest(futures.values())
            raise failed[0].exception()  # type: ignore[misc]
        return {name: fut.result() for name, fut in futures.items()}


def _cancel_the_rest(futures: Iterable[Future[Any]]) -> None:
    """Cancel the steps not started and the shared pool's queued points (the running finish)."""
    for fut in futures:
        fut.cancel()
    if _shared:
        _shared[-1].close()


def shares_workers(workers: int | None) -> bool:
    """Whether local sweeps of ``workers`` processes would run in a :func:`shared_workers` pool.

    True inside such a block whose pool has more than one worker and at least ``workers``
    (None: one per core).

    Raises:
        InvalidInput: On a bad worker count.
    """
    return _sharing(_check_workers(workers))


def _sharing(n_workers: int) -> bool:
    """Whether a shared pool of more than one worker serves sweeps of ``n_workers``."""
    return bool(_shared) and 1 < n_workers <= _shared[-1].n_workers


def submit_shared(fn: Callable[..., Any], *args: Any) -> Future[Any] | None:
    """``fn(*args)`` in the pool of the innermost :func:`shared_workers` block, or None.

    None when no block is active or its pool has one worker (then there is nothing to share:
    the caller computes in its own process). The pool is started if it was not. ``fn`` and
    ``args`` must be picklable; the future's result re-raises what ``fn`` raised.

    Args:
        fn: A top-level function.
        *args: Its arguments.
    """
    if not _shared or _shared[-1].n_workers <= 1:
        return None
    return _shared[-1].get().submit(fn, *args)


def _keep_running(pending, journal, done) -> None:
    """Cancel the points not started; wait for the running ones and journal those that end."""
    for fut in pending:
        fut.cancel()
    for fut, (key, params) in pending.items():
        if not fut.cancelled() and fut.exception() is None:
            journal.append(key, params, fut.result())
            done[key] = {"params": params, "result": fut.result()}


def _run_pool(func, missing, n_workers, journal, done, bar, shared) -> None:
    with _interrupts_at_checks() as check_interrupt:
        _run_pool_checked(func, missing, n_workers, journal, done, bar, shared, check_interrupt)


def _run_pool_checked(func, missing, n_workers, journal, done, bar, shared, check_interrupt):
    """:func:`_run_pool`, Ctrl-C raised by ``check_interrupt`` (:func:`_interrupts_at_checks`)."""
    pool = shared.get() if shared is not None else _new_pool(n_workers)
    pending = {}
    try:
        pending = {pool.submit(func, params): (key, params) for key, params in missing}
        while pending:
            finished, _ = wait(pending, WAKE_S, return_when=FIRST_COMPLETED)
            check_interrupt()
            if shared is not None and shared.closed:  # another step failed or Ctrl-C
                _keep_running(pending, journal, done)
                raise CancelledError("the report's other steps were cancelled")
            for fut in finished:
                key, params = pending.pop(fut)
                result = fut.result()  # re-raises a point's error: finished points are kept
                journal.append(key, params, result)
                done[key] = {"params": params, "result": result}
                bar.update(1)
    finally:
        if shared is None:
            pool.shutdown(wait=True, cancel_futures=True)
        else:  # the block's end shuts the pool down; its running points finish then
            for fut in pending:
                fut.cancel()


# ---- walks --------------------------------------------------------------------------------------


def robot_file_digest(path: str | Path) -> str:
    """SHA-256 (hex) of a robot file's content: part of the keys of points on that file.

    Raises:
        InvalidInput: The file cannot be read.
    """
    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()
    except OSError as exc:
        raise InvalidInput(
            "robot", f"{path}: cannot read the robot file ({exc.strerror})"
        ) from None


@lru_cache(maxsize=4)
def cached_robot(name: str, digest: str | None = None):
    """The robot of a point, built once per process (and per file content).

    Args:
        name: Registry name (``quadruped_dyn.registry.robot_names``), or the path of a URDF or
            MJCF file (``quadruped_dyn.registry.robot_by_name_or_path``).
        digest: For a file, the SHA-256 of its content (:func:`robot_file_digest`): a robot is
            cached per content, and :func:`point_robot` checks that the file still has it.

    Raises:
        UnknownRobot: Neither a registered name nor a robot file.
        InvalidURDF: The file cannot be read as a robot (InvalidMJCF for an MJCF).
    """
    from quadruped_dyn.registry import robot_by_name_or_path

    return robot_by_name_or_path(name)


def point_robot(params: dict):
    """The robot of a walk point (:func:`walk_params`): its ``robot`` and ``robot_sha256``.

    Raises:
        InvalidInput: The robot file no longer has the point's ``robot_sha256`` (it changed
            since the point was made), or cannot be read.
        UnknownRobot, InvalidURDF, InvalidMJCF: The robot cannot be loaded.
    """
    name, digest = params["robot"], params.get("robot_sha256")
    if digest is not None:
        found = robot_file_digest(name)
        if found != digest:
            raise InvalidInput(
                "robot",
                f"{name} changed since the point was made (sha256 {found[:12]}..., the point's "
                f"{digest[:12]}...); make the points again to compute the new file",
            )
    return cached_robot(name, digest)


def walk_grid(
    gaits: Sequence[str],
    periods: Sequence[float],
    strides: Sequence[float],
    *,
    robot: str = "collie2",
    samples_per_cycle: int = 100,
    cycles: int = 1,
    mu: float = 0.6,
    objective: str = "joule",
    swing_height: float = 0.03,
    max_iter: int = 1000,
    solver: str = "proxsuite",
) -> list[dict]:
    """The points of the grid gaits × periods × strides, for :func:`walk_point`.

    Args:
        gaits: Gait names (``planners.gaits.GAITS``).
        periods: Periods T [s], > 0.
        strides: Strides S [m], >= 0.
        robot: Registered robot name.
        samples_per_cycle: Samples per cycle.
        cycles: Whole cycles (the walk is steady from t = 0, so 1 suffices for the energy).
        mu: Friction coefficient.
        objective: ``"torque"`` (eq. 26) or ``"joule"`` (eq. 21).
        swing_height: Foot lift height [m].
        max_iter: ProxSuite iteration cap per sample (see :func:`evaluate_walk`).
        solver: Torque solver name (``quadruped_dyn.solvers.solver_names``); recorded in the
            points only when not the default ``"proxsuite"``, so default points keep their keys.

    Raises:
        InvalidInput: On an empty axis, a non-finite or out-of-range value, an unknown solver.
    """
    from planners.gaits import GAITS

    for name, axis in (("gaits", gaits), ("periods", periods), ("strides", strides)):
        if len(axis) == 0:
            raise InvalidInput(name, "must not be empty")
    for g in gaits:
        if g not in GAITS:
            from quadruped_dyn.exceptions import UnknownGait

            raise UnknownGait(g, GAITS)
    for name, axis, strict in (("periods", periods, True), ("strides", strides, False)):
        for x in axis:
            val = float(x)
            if not math.isfinite(val) or val < 0.0 or (strict and val == 0.0):
                raise InvalidInput(name, f"{x!r}; must be finite and {'> 0' if strict else '>= 0'}")
    return [
        walk_params(
            robot=robot,
            gait=g,
            period=float(T),
            stride=float(S),
            samples_per_cycle=samples_per_cycle,
            cycles=cycles,
            mu=mu,
            objective=objective,
            swing_height=swing_height,
            max_iter=max_iter,
            solver=solver,
        )
        for g in gaits
        for T in periods
        for S in strides
    ]


@lru_cache(maxsize=1)
def engine_fingerprint() -> str:
    """SHA-256 (16 hex digits) of the engine's and planners' sources and the shipped URDF.

    Part of every walk point's parameters: the same code gives the same key on any machine, any
    other code gives other keys.
    """
    import planners
    from quadruped_dyn.registry import get_robot_spec

    h = hashlib.sha256()
    for pkg in (Path(__file__).resolve().parents[1], Path(planners.__file__).resolve().parent):
        for f in sorted(pkg.rglob("*.py")):
            h.update(f.relative_to(pkg.parent).as_posix().encode())
            h.update(f.read_bytes())
    urdf = Path(get_robot_spec("collie2").urdf())
    h.update(urdf.name.encode())
    h.update(urdf.read_bytes())
    return h.hexdigest()[:16]


def walk_params(
    *,
    robot: str,
    gait: str,
    period: float,
    stride: float,
    samples_per_cycle: int,
    cycles: int,
    mu: float,
    objective: str,
    swing_height: float,
    max_iter: int = 1000,
    solver: str = "proxsuite",
    torque_limit_legs: str = "all",
    coriolis: bool = True,
    hip_height: float | None = None,
) -> dict:
    """The parameters of one walk point (see :func:`walk_grid` for the arguments).

    ``torque_limit_legs`` (:attr:`~quadruped_dyn.contact.ContactSettings.torque_limit_legs`) and
    ``coriolis`` (False: the paper's assumption 4) are the report's paper mode; like ``solver``
    they are recorded only when not the default, so default points keep their keys.
    ``hip_height`` [m] is the walk's hip height (``WalkSpec.hip_height``); None, the planner's
    default 0.85 l, leaves it out of the parameters (the same key as before it existed).

    They include :func:`engine_fingerprint`, so that results cached by another version of the
    engine or of the robot model are never reused: a rerun after a code change recomputes. A
    robot given as a URDF or MJCF file is recorded by absolute path with ``robot_sha256``, the
    SHA-256 of its content (module docstring).

    Raises:
        UnknownRobot, InvalidURDF, InvalidMJCF, InvalidInput, UnknownGait: The point cannot be
            computed (:func:`check_walk_params`).
    """
    from quadruped_dyn.registry import ROBOTS
    from quadruped_dyn.solvers import check_solver_name

    robot_fields: dict[str, str] = {"robot": str(robot)}
    if str(robot) not in ROBOTS and Path(str(robot)).suffix in _robot_file_suffixes():
        path = Path(str(robot)).resolve()
        robot_fields = {"robot": str(path), "robot_sha256": robot_file_digest(path)}
    params = {
        "task": "walk",
        "engine": engine_fingerprint(),
        **robot_fields,
        "gait": str(gait),
        "period": float(period),
        "stride": float(stride),
        "samples_per_cycle": int(samples_per_cycle),
        "cycles": int(cycles),
        "mu": float(mu),
        "objective": str(objective),
        "swing_height": float(swing_height),
        "max_iter": int(max_iter),
        **({} if solver == "proxsuite" else {"solver": check_solver_name(solver)}),
        **({} if torque_limit_legs == "all" else {"torque_limit_legs": torque_limit_legs}),
        **({} if coriolis is True else {"coriolis": coriolis}),
        **({} if hip_height is None else {"hip_height": float(hip_height)}),
    }
    check_walk_params(params)
    return params


def _robot_file_suffixes() -> tuple[str, ...]:
    from quadruped_dyn.registry import ROBOT_FILE_SUFFIXES

    return ROBOT_FILE_SUFFIXES


_WALK_KEYS = (
    "task",
    "engine",
    "robot",
    "gait",
    "period",
    "stride",
    "samples_per_cycle",
    "cycles",
    "mu",
    "objective",
    "swing_height",
    "max_iter",
)


def check_walk_params(params: dict) -> None:
    """Raise unless a walk point can be computed (``walk_point.check_params``, see run_sweep).

    Checks, in this process and before any work: the keys, the robot (it loads, its file has
    the point's ``robot_sha256``, the planners can walk it), the walk (gait, period, stride,
    samples and cycles within the work limits, docs/limits.md), μ, the objective, the iteration
    cap, the solver and the paper mode's optional ``torque_limit_legs`` and ``coriolis``.

    Args:
        params: A point of :func:`walk_params` (or a :func:`~quadruped_dyn.analysis.criteria.
            max_speed.max_stride_params` point, whose stride is the search's).

    Raises:
        InvalidInput: A missing key or a value out of range.
        UnknownRobot, InvalidURDF, InvalidMJCF: The robot cannot be loaded.
        UnknownGait: Not a gait.
    """
    from planners.wholebody import WalkSpec, check_walkable
    from quadruped_dyn.contact import ContactSettings
    from quadruped_dyn.solvers import OBJECTIVES, check_solver_name

    if not isinstance(params, dict):
        raise InvalidInput("params", f"a walk point is a dict, got {type(params).__name__}")
    missing = [
        k for k in _WALK_KEYS if k not in params and not (k == "stride" and "s_max" in params)
    ]
    if missing:
        raise InvalidInput("params", f"walk point without {', '.join(missing)}")
    check_walkable(point_robot(params))
    WalkSpec(
        gait=params["gait"],
        period=params["period"],
        stride=params.get("stride", 0.0),
        samples_per_cycle=params["samples_per_cycle"],
        cycles=params["cycles"],
        swing_height=params["swing_height"],
        hip_height=params.get("hip_height"),
    )
    ContactSettings(mu=params["mu"], torque_limit_legs=params.get("torque_limit_legs", "all"))
    if not isinstance(params.get("coriolis", True), bool):
        raise InvalidInput("coriolis", f"{params['coriolis']!r}; valid: true, false")
    if params["objective"] not in OBJECTIVES:
        raise InvalidInput("objective", f"{params['objective']!r}; valid: {', '.join(OBJECTIVES)}")
    bounded_int("max_iter", params["max_iter"], maximum=MAX_ITER)
    check_solver_name(params.get("solver", "proxsuite"))


def evaluate_walk(params: dict):
    """Plan and solve the walk of a point; returns the ``WalkResult`` (no error handling).

    The torques are by the point's ``solver`` (default ``"proxsuite"``). ProxSuite QPs
    (:class:`~quadruped_dyn.solvers.ProxQPSolver`, warm-started) have the point's iteration cap
    ``max_iter`` (other solvers their own settings): feasible samples converge in a few tens of
    iterations, while an infeasible one would otherwise iterate up to ProxSuite's default of
    10 000 before being declared infeasible, which makes the infeasible walks of a sweep (the
    bisection of the maximum stride meets many) take minutes each.

    The plan comes from the process's plan cache (:data:`planners.plan_cache.PLANS`): points that
    differ only in what the plan does not depend on (contact settings, objective, solver) or that
    a later step of the report evaluates again are planned once per process.

    Args:
        params: A point of :func:`walk_params`.
    """
    from planners.plan_cache import PLANS
    from planners.wholebody import WalkSpec, plan_and_solve
    from quadruped_dyn.contact import ContactSettings
    from quadruped_dyn.solvers import make_solver

    spec = WalkSpec(
        gait=params["gait"],
        period=params["period"],
        stride=params["stride"],
        samples_per_cycle=params["samples_per_cycle"],
        cycles=params["cycles"],
        swing_height=params["swing_height"],
        hip_height=params.get("hip_height"),
    )
    name = params.get("solver", "proxsuite")
    options = {"max_iter": params["max_iter"]} if name == "proxsuite" else {}
    settings = ContactSettings(
        mu=params["mu"], torque_limit_legs=params.get("torque_limit_legs", "all")
    )
    return plan_and_solve(
        point_robot(params),
        spec,
        objective=params["objective"],
        solver=make_solver(name, **options),
        settings=settings,
        coriolis=params.get("coriolis", True),
        plans=PLANS,
    )


_TIE = 1e-6  # relative: violations this close are one value (describe_failure)


def describe_failure(summary) -> str:
    """One line naming the worst violated condition of an infeasible walk (``""`` if feasible).

    Values within 1e-6 relative of the largest count as tied and the first of them in sample
    order is named: symmetric legs carry the same load in their part of the cycle (the crawl's
    four hip pitch joints agree to ~1e-11), and the last bits must not pick the leg.
    """
    if summary.feasible or not summary.failures:
        return ""
    top = max(f["value"] for f in summary.failures)
    worst = next(f for f in summary.failures if f["value"] >= top - _TIE * abs(top))
    where = worst["joint"] or worst["leg"] or "body"
    return f"{worst['condition']} {where} by {worst['value']:.3g}"


def walk_point(params: dict) -> dict:
    """Point function of a walk: feasibility, speed, torque ratio and the energies of eq. 20-22.

    Errors of the project raised while planning (e.g. an unreachable foot target for a stride
    the leg cannot make) make the point infeasible with the error as its reason; a robot that
    cannot be loaded, and other errors, propagate (the point is not stored).

    Args:
        params: A point of :func:`walk_params`.

    Returns:
        ``feasible``, ``n_infeasible``, ``speed`` [m/s], ``max_torque_ratio``, ``E_e`` [J],
        ``E_m`` [J], ``P`` [J/m] (NaN unless feasible with a speed > 0), ``failure``.
    """
    from quadruped_dyn.energy import cycle_energy

    nan = math.nan
    robot = point_robot(params)  # not a property of the walk: its errors fail the sweep
    try:
        res = evaluate_walk(params)
    except QuadrupedDynError as exc:
        return {
            "feasible": False,
            "n_infeasible": -1,
            "speed": nan,
            "max_torque_ratio": nan,
            "E_e": nan,
            "E_m": nan,
            "P": nan,
            "failure": f"{type(exc).__name__}: {str(exc).splitlines()[0]}",
        }
    s = res.summary
    energy = cycle_energy(robot, res.trajectory) if s.feasible else None
    return {
        "feasible": bool(s.feasible),
        "n_infeasible": int(s.n_infeasible),
        "speed": float(s.speed),
        "max_torque_ratio": float(s.max_torque_ratio),
        "E_e": energy.E_e if energy else nan,
        "E_m": energy.E_m if energy else nan,
        "P": energy.P if energy else nan,
        "failure": describe_failure(s),
    }


walk_point.check_params = check_walk_params  # type: ignore[attr-defined]  # run_sweep's check
