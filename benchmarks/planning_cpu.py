"""CPU time of ``plan_walk``, its leg kinematics compiled and in numpy, and a lean leg IK.

For each benchmark walk (``common.walk_spec``: one cycle, the robots at Collie-2's Froude
number), the minimum over ``--repeats`` runs of ``time.process_time`` of ``plan_walk`` [µs per
sample] with ``planners.leg_batch.COMPILED_LEGS`` True and False, the two alternated in one
process (the machine may be shared: alternation and CPU time keep the ratio honest), and the
ratio; then the largest difference of the two plans' q, v and a (the compiled kinematics agree
with numpy's to round-off, tests/test_legs_kernel.py). That reference is the engine's own numpy
path, the one every machine without a C compiler runs.

The leg IK alone is also timed against a lean one written here without the engine's code:
per sample and leg, Newton's method on Pinocchio's frame Jacobian (``computeJointJacobians``,
``getFrameJacobian``, world-aligned; the foot's position rows, and for a level sole its tilt
rates), the same tolerance (1e-12), step limit (0.3 rad) and iteration limit (50). Both solve
the plan's feet from the standing legs (the plan's base poses) and must agree to 1e-10 rad;
the engine's is ``LegBatch.solve`` (compiled). BLAS threads pinned to 1. Writes JSON (default
``benchmarks/results/planning_cpu.json``) and prints a markdown table::

    python benchmarks/planning_cpu.py [--robots collie2 solo12 go2 anymal_b]
        [--gaits trot pace crawl crawl-shift] [--samples-per-cycle 40 100 400] [--repeats 5]
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402
import pinocchio as pin  # noqa: E402

from planners import leg_batch  # noqa: E402
from planners.wholebody import plan_walk  # noqa: E402
from quadruped_dyn.registry import get_robot  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import (  # noqa: E402
    CRAWL_SHIFT,
    RESULTS_DIR,
    machine_info,
    table,
    walk_spec,
    write_json,
)

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def _lean_ik(robot: Any, q0: np.ndarray, targets: np.ndarray, sole: bool) -> np.ndarray:
    """Newton's method per sample and leg on Pinocchio's frame Jacobians (module docstring)."""
    model, data = robot.model, robot.model.createData()
    legs = []
    for leg, fid in zip(robot.legs, robot.foot_frame_ids, strict=True):
        ids = [model.getJointId(j) for j in robot.leg_joints[leg]]
        legs.append(
            (int(fid), [model.joints[i].idx_q for i in ids], [model.joints[i].idx_v for i in ids])
        )
    rows = [0, 1, 2, 3, 4] if sole else [0, 1, 2]
    q = np.array(q0, dtype=float)
    for i in range(len(q)):
        qi = q[i]
        left = set(range(len(legs)))
        for _ in range(50):
            pin.framesForwardKinematics(model, data, qi)
            errors = {}
            for k in sorted(left):
                fid = legs[k][0]
                M = data.oMf[fid]
                e = targets[i, k] - M.translation
                if sole:
                    e = np.concatenate([e, [M.rotation[1, 2], -M.rotation[0, 2]]])
                if np.max(np.abs(e)) < 1e-12:
                    left.discard(k)
                else:
                    errors[k] = e
            if not errors:
                break
            pin.computeJointJacobians(model, data, qi)
            for k, e in errors.items():
                fid, iq, iv = legs[k]
                J = pin.getFrameJacobian(model, data, fid, _LWA)[rows][:, iv]
                dq = np.linalg.solve(J, e)
                step = np.max(np.abs(dq))
                if step > 0.3:
                    dq *= 0.3 / step
                qi[iq] += dq
    return q


def _ik_row(robot: Any, plan: Any, repeats: int) -> dict[str, float]:
    """The leg IK of the plan's feet, the engine's and the lean one (module docstring)."""
    from planners.leg_batch import LegBatch
    from planners.wholebody import standing_configuration

    batch = LegBatch.build(robot)
    assert batch is not None
    model, data = robot.model, robot.model.createData()
    targets = []
    for qi in plan.q:
        pin.framesForwardKinematics(model, data, qi)
        targets.append([data.oMf[int(f)].translation.copy() for f in robot.foot_frame_ids])
    targets = np.array(targets)
    q0 = np.array(plan.q, dtype=float)
    legs_q = batch.qidx.ravel()
    q0[:, legs_q] = standing_configuration(robot)[legs_q]
    t = np.asarray(plan.t, dtype=float)
    n = len(t)
    engine, lean = np.inf, np.inf
    for _ in range(repeats):
        c = time.process_time()
        q_engine = batch.solve(q0, targets, t, check=False)[0]
        engine = min(engine, time.process_time() - c)
        c = time.process_time()
        q_lean = _lean_ik(robot, q0, targets, robot.sole is not None)
        lean = min(lean, time.process_time() - c)
    return {
        "ik_engine_us": engine / n * 1e6,
        "ik_lean_us": lean / n * 1e6,
        "ik_ratio": engine / lean,
        "ik_max_diff": float(np.max(np.abs(q_engine[:, legs_q] - q_lean[:, legs_q]))),
    }


def _row(name: str, gait: str, n: int, repeats: int) -> dict[str, Any]:
    robot = get_robot(name)
    spec = walk_spec(robot, gait, samples_per_cycle=n)
    best = {True: np.inf, False: np.inf}
    plans = {}
    for flag in (True, False):  # warm-up, and the plans to compare
        leg_batch.COMPILED_LEGS = flag
        plans[flag] = plan_walk(robot, spec)
    for _ in range(repeats):
        for flag in (True, False):
            leg_batch.COMPILED_LEGS = flag
            t0 = time.process_time()
            plan_walk(robot, spec)
            best[flag] = min(best[flag], time.process_time() - t0)
    leg_batch.COMPILED_LEGS = leg_batch._compiled_legs is not None
    ik = _ik_row(robot, plans[True], repeats)
    if not ik["ik_max_diff"] <= 1e-10:
        sys.exit(f"{name} {gait} {n}: the engine's and the lean IK differ by {ik['ik_max_diff']}")
    diff = max(
        float(np.max(np.abs(getattr(plans[True], k) - getattr(plans[False], k))))
        for k in ("q", "v", "a")
    )
    return {
        "robot": name,
        "gait": gait,
        "samples": n,
        "compiled_us": best[True] / n * 1e6,
        "numpy_us": best[False] / n * 1e6,
        "speedup": best[False] / best[True],
        "max_diff": diff,
        **ik,
    }


def main() -> None:
    """Time ``plan_walk`` both ways on every requested walk; print and write the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", nargs="+", default=["collie2", "solo12", "go2", "anymal_b"])
    parser.add_argument("--gaits", nargs="+", default=["trot", "pace", "crawl", CRAWL_SHIFT])
    parser.add_argument("--samples-per-cycle", nargs="+", type=int, default=[40, 100, 400])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--out", type=Path, default=RESULTS_DIR / "planning_cpu.json")
    args = parser.parse_args()
    if leg_batch._compiled_legs is None:
        sys.exit("planning_cpu.py: planners._legs is not built here; nothing to compare")
    info = machine_info()
    rows = [
        _row(name, gait, n, args.repeats)
        for name in args.robots
        for gait in args.gaits
        if not (gait == CRAWL_SHIFT and get_robot(name).sole is not None)  # point feet only
        for n in args.samples_per_cycle
    ]
    info["load_end"] = os.getloadavg() if hasattr(os, "getloadavg") else None
    write_json(args.out, {"machine": info, "rows": rows})
    print(
        table(
            rows,
            [
                ("robot", "robot", ""),
                ("gait", "gait", ""),
                ("samples", "N", ""),
                ("compiled_us", "compiled µs", "{:.1f}"),
                ("numpy_us", "numpy µs", "{:.1f}"),
                ("speedup", "numpy/compiled", "{:.2f}"),
                ("max_diff", "largest difference of q, v, a", "{:.1e}"),
                ("ik_engine_us", "IK: engine µs", "{:.1f}"),
                ("ik_lean_us", "IK: lean Pinocchio µs", "{:.0f}"),
                ("ik_ratio", "IK: engine/lean", "{:.3f}"),
                ("ik_max_diff", "IK: largest difference rad", "{:.1e}"),
            ],
        )
    )
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
