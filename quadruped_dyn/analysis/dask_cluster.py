"""Sweep points on a Dask distributed cluster, with every cluster failure one project error.

:func:`check_scheduler_address` checks an address before any work (``sweep --scheduler`` and
``report --scheduler`` check it when the command line is parsed). :func:`run_on_cluster` connects
and computes the points, storing each as it finishes. What can go wrong with the cluster ends in
one :class:`~quadruped_dyn.exceptions.ClusterFailed` (exit status 2 on the command line), within
:data:`DASK_TIMEOUT_S`, with the points finished before kept in the sweep journal:

* nothing listening at the address (connection refused: at once), an unknown host, a server that
  is not a Dask scheduler (no handshake within the timeout);
* the scheduler lost during the sweep (killed, or its host gone): the client tries to reconnect
  for :data:`DASK_TIMEOUT_S`, then its futures are cancelled;
* a worker killed repeatedly on one point (Dask's ``KilledWorker``);
* no worker joined the scheduler (the futures waited forever), a worker that cannot import the
  point function's module, or one with another version of this package (checked before any
  point is submitted, on the workers present then).

distributed's own log records (tracebacks of the reconnection attempts) are silenced while the
client runs: the one line of the error says what happened.
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import contextlib
import logging
import socket
import threading
from collections.abc import Callable, Iterator
from typing import Any, Protocol

from quadruped_dyn.exceptions import ClusterFailed, InvalidInput

__all__ = [
    "DASK_SCHEMES",
    "DASK_TIMEOUT_S",
    "check_scheduler_address",
    "run_on_cluster",
    "worker_package",
]

#: Seconds to wait for a scheduler: to connect, and to reconnect after losing it.
DASK_TIMEOUT_S = 10.0
#: Address schemes of a remote scheduler (TCP based; ``inproc://`` is one process's own).
DASK_SCHEMES = ("tcp", "tls", "ws", "wss")
_VALID = "an address SCHEME://HOST:PORT (SCHEME tcp, tls, ws or wss; PORT 1-65535)"


class _Journal(Protocol):
    def append(self, key: str, params: dict, result: dict) -> None: ...


class _Bar(Protocol):
    def update(self, n: int = 1) -> object: ...


def _split(address: str) -> tuple[str, str, int]:
    """``(scheme, host, port)`` of an address, or InvalidInput."""
    scheme, sep, rest = address.partition("://")
    if not sep:  # Dask's default scheme
        scheme, rest = "tcp", address
    if scheme not in DASK_SCHEMES:
        raise InvalidInput("scheduler", f"{address!r}: unknown scheme {scheme!r}; must be {_VALID}")
    host, colon, port = rest.rpartition(":")
    if host.startswith("[") and host.endswith("]"):  # [IPv6]:port
        host = host[1:-1]
    bad_host = not host or any(c.isspace() or c in "/?#@[]" for c in host)
    if not colon or bad_host or not (port.isascii() and port.isdigit()):
        raise InvalidInput("scheduler", f"{address!r}; must be {_VALID}")
    if not 1 <= int(port) <= 65535:
        raise InvalidInput("scheduler", f"{address!r}: port {int(port)} out of range 1-65535")
    return scheme, host, int(port)


def check_scheduler_address(address: object) -> str:
    """A Dask scheduler address, checked without connecting: ``SCHEME://HOST:PORT``.

    Args:
        address: ``tcp://host:8786`` and the like; ``host:8786`` means ``tcp://host:8786``.

    Returns:
        The address with its scheme.

    Raises:
        InvalidInput: Not a string, an unknown scheme (``http``, or ``inproc``, which names a
            scheduler inside another process), no host, no port, a port outside 1-65535.
    """
    if not isinstance(address, str) or not address.strip():
        raise InvalidInput("scheduler", f"{address!r}; must be {_VALID}")
    text = address.strip()
    scheme, _, _ = _split(text)
    return text if "://" in text else f"{scheme}://{text}"


def _probe(address: str) -> None:
    """Open and close a TCP connection: a refused one fails at once, not after the timeout."""
    _, host, port = _split(address)
    try:
        with socket.create_connection((host, port), timeout=DASK_TIMEOUT_S):
            pass
    except ConnectionRefusedError:
        raise ClusterFailed(address, "nothing is listening there (connection refused)") from None
    except socket.gaierror as exc:
        raise ClusterFailed(address, f"unknown host {host!r} ({exc.strerror})") from None
    except OSError as exc:  # timeout, unreachable network
        reason = exc.strerror or type(exc).__name__
        raise ClusterFailed(address, f"cannot connect ({reason})") from None


def _in_thread(work: Callable[[], Any], seconds: float) -> dict[str, Any]:
    """``work()`` in a daemon thread, waited for at most ``seconds``.

    Returns ``{"result": value}``, ``{"error": exception}``, or ``{}`` if it did not end in time.
    """
    box: dict[str, Any] = {}

    def call() -> None:
        try:
            box["result"] = work()
        except BaseException as exc:  # noqa: BLE001 - handed to the caller's thread
            box["error"] = exc

    thread = threading.Thread(target=call, name="dask-wait", daemon=True)
    thread.start()
    thread.join(seconds)
    return box


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


def _client(client_type: Any, address: str) -> Any:
    """A connected ``distributed.Client``, or ClusterFailed within about :data:`DASK_TIMEOUT_S`.

    Built in a daemon thread: ``Client(timeout=)`` does not bound the handshake, and a server
    that accepts the connection but is not a Dask scheduler (an HTTP server) held it forever.
    """
    box = _in_thread(
        lambda: client_type(address, timeout=DASK_TIMEOUT_S, set_as_default=False),
        DASK_TIMEOUT_S + 2.0,
    )
    if "error" in box:
        reason = _first_line(box["error"])
        raise ClusterFailed(address, f"no Dask scheduler answers ({reason})") from None
    if "result" not in box:
        raise ClusterFailed(
            address, f"no Dask handshake within {DASK_TIMEOUT_S:g} s (is it a Dask scheduler?)"
        )
    return box["result"]


def worker_package(module: str) -> str:
    """Run on a worker: import ``module`` (the point function's) and return this package's version.

    Args:
        module: A module of this package, e.g. ``quadruped_dyn.analysis.sweep``.

    Returns:
        ``quadruped_dyn.__version__`` as the worker imports it.
    """
    import importlib

    importlib.import_module(module)
    import quadruped_dyn

    return str(quadruped_dyn.__version__)


def _check_workers(client: Any, address: str, module: str) -> None:
    """At least one worker, and every worker imports ``module`` at this package's version.

    Without a worker the futures waited forever; a worker that cannot import the package
    failed every point with an exception that was not the point's own.

    Raises:
        ClusterFailed: No worker within :data:`DASK_TIMEOUT_S`, a worker that cannot import
            ``module``, or one whose package version differs from this process's.
    """
    import quadruped_dyn

    ours = str(quadruped_dyn.__version__)
    box = _in_thread(
        lambda: client.wait_for_workers(1, timeout=DASK_TIMEOUT_S), DASK_TIMEOUT_S + 2.0
    )
    if "result" not in box:
        raise ClusterFailed(
            address,
            f"no worker joined within {DASK_TIMEOUT_S:g} s; start workers with "
            f"'dask worker {address}' where quadruped_dyn {ours} is installed",
        )
    box = _in_thread(
        lambda: client.run(worker_package, module, on_error="return"), DASK_TIMEOUT_S + 2.0
    )
    if "result" not in box:
        why = (
            _first_line(box["error"])
            if "error" in box
            else f"no answer within {DASK_TIMEOUT_S:g} s"
        )
        raise ClusterFailed(address, f"its workers cannot be asked for their package ({why})")
    for worker, answer in sorted(box["result"].items()):
        if isinstance(answer, BaseException):
            raise ClusterFailed(
                address,
                f"worker {worker} cannot import {module} ({_first_line(answer)}); install "
                f"quadruped_dyn {ours} on every worker",
            )
        if answer != ours:
            raise ClusterFailed(
                address, f"worker {worker} runs quadruped_dyn {answer}, this process {ours}"
            )


@contextlib.contextmanager
def _quiet() -> Iterator[None]:
    """Distributed's and tornado's log records silenced (they print reconnection tracebacks)."""
    names = [
        name
        for name in ("distributed", "tornado", *logging.root.manager.loggerDict)
        if name.split(".")[0] in ("distributed", "tornado")
    ]  # the children too: distributed's configuration gives some their own level
    loggers = [logging.getLogger(name) for name in dict.fromkeys(names)]
    levels = [lg.level for lg in loggers]
    for lg in loggers:
        lg.setLevel(logging.CRITICAL + 1)
    try:
        yield
    finally:
        for lg, level in zip(loggers, levels, strict=True):
            lg.setLevel(level)


def _cluster_errors() -> tuple[type[BaseException], ...]:
    """The exceptions of a future that mean the cluster failed, not the point."""
    from distributed.comm import CommClosedError
    from distributed.scheduler import KilledWorker

    return (
        concurrent.futures.CancelledError,  # distributed's FutureCancelledError among them
        asyncio.CancelledError,
        CommClosedError,
        KilledWorker,
    )


def run_on_cluster(
    func: Callable[[dict], dict],
    missing: list[tuple[str, dict]],
    scheduler: str,
    journal: _Journal,
    done: dict[str, Any],
    bar: _Bar,
) -> None:
    """Compute the points ``missing`` on the cluster at ``scheduler``, storing each as it ends.

    Args:
        func: The point function (picklable; the workers need this package installed).
        missing: ``(key, params)`` of the points to compute.
        scheduler: A checked address (:func:`check_scheduler_address`).
        journal: The sweep journal; each finished point is appended at once.
        done: Finished points by key, updated (``{"params": ..., "result": ...}``).
        bar: The progress bar, advanced per point.

    Raises:
        ClusterFailed: The scheduler cannot be reached or was lost, or a worker died repeatedly
            on a point; the points finished before are in the journal.
        Exception: Whatever a point raises.
    """
    from distributed import Client, as_completed

    with _quiet():
        _probe(scheduler)
        client = _client(Client, scheduler)
        try:
            _check_workers(client, scheduler, func.__module__)
            _compute(client, as_completed, func, missing, scheduler, journal, done, bar)
        finally:
            with contextlib.suppress(Exception):
                client.close(timeout=DASK_TIMEOUT_S)


def _compute(client, as_completed, func, missing, scheduler, journal, done, bar) -> None:
    futures = {
        client.submit(func, params, key=f"quadruped-dyn-{key}", pure=False): (key, params)
        for key, params in missing
    }
    lost = _cluster_errors()
    finished = 0
    try:
        for fut in as_completed(list(futures), loop=client.loop):
            key, params = futures[fut]
            try:
                result = fut.result()
            except lost as exc:
                why = getattr(exc, "reason", None) or type(exc).__name__
                left = len(missing) - finished
                raise ClusterFailed(
                    scheduler,
                    f"lost during the sweep ({why}); the {finished} points finished are kept in "
                    f"the journal, rerun to compute the {left} left",
                ) from None
            journal.append(key, params, result)
            done[key] = {"params": params, "result": result}
            finished += 1
            bar.update(1)
    finally:
        with contextlib.suppress(Exception):
            client.cancel(list(futures))
