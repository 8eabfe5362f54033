"""Shared pieces of the benchmarks: problem generation, timing, machine info, tables.

Problems are whole-body walks of :func:`planners.wholebody.plan_walk` (trot, pace and crawl: 2,
2 and 3 stance legs; the paper's gaits at duty factor 0.5 and 0.75), so every solver sees the
same samples; robots other than Collie-2 walk at the same Froude number.
"""

from __future__ import annotations

import json
import os
import platform
import time
from collections.abc import Callable
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

from quadruped_dyn import Robot

RESULTS_DIR = Path(__file__).resolve().parent / "results"


@dataclass(frozen=True)
class ProblemSet:
    """Samples of one robot and gait.

    Attributes:
        name: e.g. ``"collie2-trot"``.
        robot: The robot.
        q: Configurations, shape (N, nq).
        v: Velocities, shape (N, nv).
        a: Accelerations, shape (N, nv).
        contact: Stance flags, shape (N, L) bool.
        source: ``"plan_walk"``.
    """

    name: str
    robot: Robot
    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    contact: np.ndarray
    source: str

    @property
    def n(self) -> int:
        """Number of samples."""
        return int(self.q.shape[0])


CRAWL_SHIFT = "crawl-shift"
"""The benchmark name of the crawl planned with ``roll="shift"`` (:func:`walk_problem`)."""


def walk_spec(robot: Robot, gait: str, *, samples_per_cycle: int, cycles: int = 1) -> Any:
    """The :class:`planners.wholebody.WalkSpec` of a benchmark walk (:func:`walk_problem`)."""
    import math

    from planners.wholebody import WalkSpec, leg_length

    scale = leg_length(robot) / 0.3
    planned, roll = ("crawl", "shift") if gait == CRAWL_SHIFT else (gait, "pendulum")
    return WalkSpec(
        gait=planned,
        roll=roll,
        period=0.8 * math.sqrt(scale),
        stride=0.1 * scale,
        swing_height=0.03 * scale,
        samples_per_cycle=samples_per_cycle,
        cycles=cycles,
    )


def walk_problem(
    robot: Robot, gait: str, *, samples_per_cycle: int, cycles: int = 1, name: str = ""
) -> ProblemSet:
    """A planned walk (plan_walk) as a problem set.

    Collie-2 walks at T = 0.8 s, S = 0.1 m; other robots at the same walk scaled with their leg
    length l (T ∝ sqrt(l), S and the lift ∝ l: the same Froude number), so that every robot's
    samples are a walk it can do. ``gait`` is a gait name, or ``"crawl-shift"``: the crawl
    with ``roll="shift"`` (on point feet the body shifted into each support triangle, the
    planner's torque-feasible point-foot crawl; the plain crawl's samples are partly
    infeasible there).
    """
    from planners.wholebody import plan_walk

    plan = plan_walk(
        robot, walk_spec(robot, gait, samples_per_cycle=samples_per_cycle, cycles=cycles)
    )
    return ProblemSet(
        name or f"{robot.name}-{gait}", robot, plan.q, plan.v, plan.a, plan.contact, "plan_walk"
    )


def repeat_times(fn: Callable[[], Any], *, repeats: int, warmup: int = 1) -> np.ndarray:
    """Wall time [s] of ``fn()`` over ``repeats`` runs after ``warmup`` runs."""
    for _ in range(warmup):
        fn()
    out = np.empty(repeats)
    for i in range(repeats):
        t0 = time.perf_counter()
        fn()
        out[i] = time.perf_counter() - t0
    return out


def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def machine_info() -> dict[str, Any]:
    """CPU, cores, load, Python and library versions, BLAS threads."""
    versions: dict[str, str | None] = {}
    for dist in ("pin", "proxsuite", "numpy", "scipy", "qpsolvers", "osqp", "quadprog"):
        try:
            versions[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            versions[dist] = None
    try:
        load = os.getloadavg()
    except OSError:
        load = None
    return {
        "cpu_model": _cpu_model(),
        "logical_cores": os.cpu_count(),
        "usable_cores": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None,
        "machine": platform.machine(),
        "system": platform.platform(),
        "python": platform.python_version(),
        "load_average_at_start": load,
        "blas_threads_env": {
            k: os.environ.get(k)
            for k in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
        },
        "versions": versions,
        "time": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    }


def write_json(path: Path, data: dict[str, Any]) -> Path:
    """Write ``data`` as indented JSON, creating the folder (atomically: no torn file)."""
    from quadruped_dyn.fileio import atomic_write

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    return atomic_write(path, json.dumps(data, indent=2, default=float))


def table(rows: list[dict[str, Any]], columns: list[tuple[str, str, str]]) -> str:
    """A markdown table: columns are ``(key, header, format)``; None prints as ``-``."""
    head = "| " + " | ".join(h for _, h, _ in columns) + " |"
    sep = "|" + "|".join("---" for _ in columns) + "|"
    lines = [head, sep]
    for r in rows:
        cells = []
        for key, _, fmt in columns:
            val = r.get(key)
            cells.append("-" if val is None else (fmt.format(val) if fmt else str(val)))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _busy(n: int) -> float:
    """Pure-Python busy loop of ``n`` additions; returns its CPU time [s]."""
    t = time.process_time()
    acc = 0
    for i in range(n):
        acc += i
    return time.process_time() - t


def _busy_wall(n: int) -> float:
    """Wall time [s] of :func:`_busy`."""
    t = time.perf_counter()
    _busy(n)
    return time.perf_counter() - t


def calibrate_parallelism(seconds: float = 1.0, workers: int = 2) -> dict[str, Any]:
    """Available parallelism now: ``workers`` busy loops of ≥ ``seconds`` in processes vs one.

    The loop length is first sized to ``seconds`` of wall time in this process; then one loop
    runs alone (serial) and ``workers`` copies run at once in fresh worker processes (pool
    started and warmed before timing). ``available = workers × t_serial / t_parallel``: about
    ``workers`` on an idle machine, about 1 when other load leaves one core. Short loops
    (milliseconds) mostly measure scheduling luck, hence ≥ 1 s.
    """
    from concurrent.futures import ProcessPoolExecutor

    n = 200_000
    while _busy_wall(n) < 0.1:
        n *= 2
    n = int(n * 1.25 * seconds / max(_busy_wall(n), 1e-6))  # margin: stays ≥ seconds
    with ProcessPoolExecutor(workers) as pool:
        list(pool.map(_busy, [1000] * workers))  # start the workers
        t_serial = _busy_wall(n)
        t = time.perf_counter()
        cpu = list(pool.map(_busy, [n] * workers))
        t_par = time.perf_counter() - t
    return {
        "loop_seconds_target": seconds,
        "loop_iterations": n,
        "workers": workers,
        "serial_s": t_serial,
        "parallel_wall_s": t_par,
        "parallel_worker_cpu_s": cpu,
        "available_parallelism": workers * t_serial / t_par,
        "load_average": os.getloadavg(),
    }
