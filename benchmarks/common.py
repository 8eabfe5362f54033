"""Shared pieces of the benchmarks: problem generation, timing, machine info, tables.

Problems are whole-body walks of :func:`planners.wholebody.plan_walk` (Collie-2 trot, pace and
crawl: 2, 2 and 3 stance legs; the paper's gaits at duty factor 0.5 and 0.75), so every solver
sees the same samples. When a planner cannot plan a robot (e.g. an example-robot-data quadruped),
random bent-knee states with accelerations of eq. (38) for torques near the static ones are used
instead (seeded), which are consistent with the constraints by construction.
"""

from __future__ import annotations

import json
import os
import platform
import time
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path

import numpy as np

RESULTS_DIR = Path(__file__).resolve().parent / "results"

#: The contactInverseDynamics note printed with every table that has it.
PIN_CID_NOTE = (
    "pinocchio.contactInverseDynamics solves a different problem: tau for every DoF (the base "
    "included, so no underactuation), point contacts with exact friction cones (a proximal "
    "NCP/CCP solve), no torque limits or centre-of-pressure rows; its torques are not comparable "
    "and only its time is."
)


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
        source: ``"plan_walk"`` or ``"random-eq38"``.
    """

    name: str
    robot: object
    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    contact: np.ndarray
    source: str

    @property
    def n(self) -> int:
        """Number of samples."""
        return int(self.q.shape[0])


def walk_problem(robot, gait: str, *, samples_per_cycle: int, cycles: int = 1, name: str = ""):
    """A planned walk (plan_walk) as a problem set.

    Collie-2 walks at T = 0.8 s, S = 0.1 m; other robots at the same walk scaled with their leg
    length l (T ∝ sqrt(l), S and the lift ∝ l: the same Froude number), so that every robot's
    samples are a walk it can do.
    """
    import math

    from planners.wholebody import WalkSpec, leg_length, plan_walk

    scale = leg_length(robot) / 0.3
    plan = plan_walk(
        robot,
        WalkSpec(
            gait=gait,
            period=0.8 * math.sqrt(scale),
            stride=0.1 * scale,
            swing_height=0.03 * scale,
            samples_per_cycle=samples_per_cycle,
            cycles=cycles,
        ),
    )
    return ProblemSet(
        name or f"{robot.name}-{gait}", robot, plan.q, plan.v, plan.a, plan.contact, "plan_walk"
    )


def random_problem(
    robot,
    stances,
    *,
    n: int,
    seed: int,
    name: str,
    q_center=None,
    spread: float = 0.8,
    torque_noise: float = 0.1,
    velocity_scale: float = 0.2,
):
    """Seeded random states, accelerations of eq. (38) near the static torques.

    Joint angles are uniform within ``spread`` [rad] of ``q_center`` (default: the neutral
    configuration), clipped to the joint limits; torques are the static
    minimum-norm ones plus seeded noise of scale ``torque_noise`` [N·m]; velocities are
    normal with scale ``velocity_scale`` [m/s, rad/s].
    """
    import pinocchio as pin

    from quadruped_dyn import LagrangeSolver, build_problem, compute_projection, compute_terms

    rng = np.random.default_rng(seed)
    qs, vs, accs, cs = [], [], [], []
    model = robot.model
    for i in range(n):
        stance = stances[i % len(stances)]
        q = robot.neutral() if q_center is None else np.array(q_center, dtype=float)
        idx = robot.actuated_q_idx
        lo = np.maximum(model.lowerPositionLimit[idx], q[idx] - spread)
        hi = np.minimum(model.upperPositionLimit[idx], q[idx] + spread)
        q[idx] = rng.uniform(lo, hi)
        if robot.base == "free_flyer":
            q[3:7] = pin.Quaternion(pin.exp3(rng.uniform(-0.1, 0.1, 3))).coeffs()
        v = rng.normal(scale=velocity_scale, size=robot.nv)
        proj = compute_projection(compute_terms(robot, q, v, stance=stance))
        # eq. (27) torques for ẍ = 0 (least squares where v makes ẍ = 0 inconsistent)
        u0 = LagrangeSolver().solve(build_problem(robot, proj, np.zeros(robot.nv)))
        accs.append(proj.accelerations(u0.u + rng.normal(scale=torque_noise, size=robot.k)))
        qs.append(q)
        vs.append(v)
        cs.append([leg in stance for leg in robot.legs])
    return ProblemSet(
        name, robot, np.array(qs), np.array(vs), np.array(accs), np.array(cs), "random-eq38"
    )


def solo12_standing(robot):
    """Solo-12 standing on bent knees (hip flexion 0.8 rad, knee −1.6 rad on every leg)."""
    q = robot.neutral()
    for leg in robot.legs:
        for name, val in zip(robot.leg_joints[leg][1:3], (0.8, -1.6), strict=True):
            q[robot.model.joints[robot.joint_id(name)].idx_q] = val
    return q


def solo12():
    """example-robot-data's Solo-12 (free flyer, point feet), as in tests/conftest.py."""
    from quadruped_dyn import Robot
    from quadruped_dyn.robots_erd import example_robot_data_dir

    path = example_robot_data_dir() / "robots" / "solo_description" / "robots" / "solo12.urdf"
    return Robot.from_urdf(
        path,
        legs={leg: f"{leg}_FOOT" for leg in ("FR", "HR", "FL", "HL")},
        base="free_flyer",
        contact_model="point",
    )


def per_call_times(fn, items, *, warmup: int = 1) -> np.ndarray:
    """Wall time [s] of ``fn(item)`` for each item, after ``warmup`` untimed passes."""
    for _ in range(warmup):
        for it in items:
            fn(it)
    out = np.empty(len(items))
    clock = time.perf_counter
    for i, it in enumerate(items):
        t0 = clock()
        fn(it)
        out[i] = clock() - t0
    return out


def repeat_times(fn, *, repeats: int, warmup: int = 1) -> np.ndarray:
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


def machine_info() -> dict:
    """CPU, cores, load, Python and library versions, BLAS threads."""
    versions = {}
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


def stats_us(per_sample_s: np.ndarray) -> dict:
    """Median and p95 [µs] of per-sample times [s]."""
    x = np.asarray(per_sample_s) * 1e6
    return {"median_us": float(np.median(x)), "p95_us": float(np.percentile(x, 95))}


def write_json(path: Path, data: dict) -> Path:
    """Write ``data`` as indented JSON, creating the folder (atomically: no torn file)."""
    from quadruped_dyn.fileio import atomic_write

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    return atomic_write(path, json.dumps(data, indent=2, default=float))


def table(rows: list[dict], columns: list[tuple[str, str, str]]) -> str:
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
    t = time.perf_counter()
    _busy(n)
    return time.perf_counter() - t


def calibrate_parallelism(seconds: float = 1.0, workers: int = 2) -> dict:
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
