"""CPU time of the report's MuJoCo runs: the step loop (``mujoco_sim._run_steps``) and mj_step.

Run: ``python benchmarks/mujoco_runs.py [--preset quick|default] [--repeats 3] [--mj-step]
[--record DIR | --check DIR] [--out FILE]``. Writes JSON (default
``benchmarks/results/mujoco_runs_<preset>.json``) and prints a markdown table.

The walks are the report's six key walks (per gait its maximum-speed and its T_opt walk) as the
quick preset (golden ``tests/golden/report_quick.json``: 40 samples per cycle, 2 cycles) and the
full preset (a full ``quadruped-dyn report`` run: 100 samples per cycle, 5 cycles) choose them,
planned with the report's recipe and simulated as :func:`simulate_point` does (its timestep and
fall criteria). Planning is not timed. Times are CPU times (``time.process_time``) of
``_run_steps`` alone, the least of ``--repeats`` runs (default 3; MuJoCo is deterministic, the
runs are the same; the machine is shared, so CPU time is steadier than wall time, and the least
of a few runs steadier still). ``--mj-step`` runs every walk a second time with ``mj_step``
timed call by call (its own CPU time, the floor of the loop's; the timer adds about 1 µs per
call), ``--record DIR`` stores every run's outputs (simulated q, v, u, wrench and the figures)
and ``--check DIR`` compares them with a recording: the largest difference of each output,
expected 0 (bit-identical) after a change that keeps the arithmetic.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import RESULTS_DIR, machine_info, table, write_json  # noqa: E402

#: (gait, T [s], S [m]) of the key walks: the golden quick report's and a full report's.
KEY_WALKS = {
    "quick": [
        ("trot", 0.6, 0.0792492482789317),
        ("trot", 0.6, 0.054),
        ("pace", 0.7, 0.09375),
        ("pace", 0.7, 0.063),
        ("crawl", 0.8, 0.09375),
        ("crawl", 0.8, 0.072),
    ],
    "default": [
        ("trot", 0.6, 0.0792492482789317),
        ("trot", 0.6, 0.072),
        ("pace", 0.7, 0.09375),
        ("pace", 0.7, 0.08399999999999999),
        ("crawl", 1.0, 0.16640625),
        ("crawl", 1.0, 0.15000000000000002),
    ],
}

_FIGURES = (
    "survived_cycles", "fell", "progress", "planned_progress", "pd_share", "pd_rms", "ff_rms",
    "saturation", "slip_max", "slip_mean", "liftoff", "joule_sim", "joule_plan",
)  # fmt: skip
_ARRAYS = ("t", "q", "v", "a", "u", "wrench")


class _TimedMujoco:
    """The mujoco module with ``mj_step`` timed call by call (CPU time)."""

    def __init__(self, module: Any) -> None:
        self._m = module
        self.step_time = 0.0
        self.calls = 0

    def __getattr__(self, name: str) -> Any:
        return getattr(self._m, name)

    def mj_step(self, model: Any, data: Any) -> None:
        t0 = time.process_time()
        self._m.mj_step(model, data)
        self.step_time += time.process_time() - t0
        self.calls += 1


def _simulate(robot: Any, traj: Any, params: dict[str, Any], timed_step: bool) -> dict[str, Any]:
    """One simulate_mujoco run with ``_run_steps`` timed; its report and the times."""
    from quadruped_dyn import mujoco_sim
    from quadruped_dyn.analysis.report.simulation import TILT_MAX

    original = mujoco_sim._run_steps
    out: dict[str, Any] = {}

    def timed(mujoco: Any, *args: Any, **kwargs: Any) -> Any:
        proxy = _TimedMujoco(mujoco) if timed_step else mujoco
        t0 = time.process_time()
        run = original(proxy, *args, **kwargs)
        out["run_steps_s"] = time.process_time() - t0
        if timed_step:
            out["mj_step_s"], out["steps"] = proxy.step_time, proxy.calls
        return run

    mujoco_sim._run_steps = timed
    try:
        out["report"] = mujoco_sim.simulate_mujoco(
            robot,
            traj,
            cycles=int(params["sim_cycles"]),
            timestep=float(params["timestep"]),
            criteria=mujoco_sim.FallCriteria(
                height_error=float(params["height_error"]), tilt=TILT_MAX
            ),
        )
    finally:
        mujoco_sim._run_steps = original
    return out


def _outputs(rep: Any) -> dict[str, np.ndarray]:
    tr = rep.trajectory
    arrays = {name: np.asarray(getattr(tr, name), dtype=float) for name in _ARRAYS}
    figures = {name: np.asarray(float(getattr(rep, name))) for name in _FIGURES}
    drift = {f"drift_{k}": np.asarray(float(v)) for k, v in rep.drift.as_dict().items()}
    return arrays | figures | drift | {"final_drift": np.asarray(rep.final_drift)}


def _compare(path: Path, outputs: dict[str, np.ndarray], reason: str) -> tuple[float, bool]:
    """Largest relative difference to a recording (0: bit-identical) and whether all are equal."""
    ref = np.load(path)
    worst, same = 0.0, True
    for name, new in outputs.items():
        old = ref[name]
        equal = old.shape == new.shape and np.array_equal(old, new, equal_nan=True)
        same &= equal
        if not equal and old.shape == new.shape:
            scale = max(float(np.nanmax(np.abs(old))), 1e-300)
            worst = max(worst, float(np.nanmax(np.abs(new - old))) / scale)
        elif not equal:
            worst = float("inf")
    same &= str(ref["fall_reason"]) == reason
    return worst, same


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--preset", choices=sorted(KEY_WALKS), default="quick")
    ap.add_argument("--mj-step", action="store_true", help="time mj_step in a second run")
    group = ap.add_mutually_exclusive_group()
    group.add_argument("--record", type=Path, help="store every run's outputs in DIR")
    group.add_argument("--check", type=Path, help="compare every run's outputs with DIR")
    ap.add_argument("--repeats", type=int, default=3, help="runs per walk (the least time)")
    ap.add_argument("--out", type=Path)
    args = ap.parse_args()

    from quadruped_dyn.analysis.criteria.max_speed import leg_length
    from quadruped_dyn.analysis.report.points import report_walk
    from quadruped_dyn.analysis.report.settings import ReportSettings
    from quadruped_dyn.analysis.report.simulation import CYCLES, CYCLES_QUICK, thresholds, timestep
    from quadruped_dyn.analysis.sweep import evaluate_walk, point_robot

    quick = args.preset == "quick"
    settings = ReportSettings.quick() if quick else ReportSettings.default()
    cycles = CYCLES_QUICK if quick else CYCLES
    info = machine_info()
    rows = []
    all_same = True
    for gait, T, S in KEY_WALKS[args.preset]:
        walk = report_walk(settings, gait, T, S)
        robot = point_robot(walk)
        res = evaluate_walk(walk)
        params = {
            "sim_cycles": cycles,
            "timestep": timestep(T, settings.samples_per_cycle),
            "height_error": thresholds(leg_length(robot))["height_error_max"],
        }
        runs = [_simulate(robot, res.trajectory, params, False) for _ in range(args.repeats)]
        rep = runs[0]["report"]
        row: dict[str, Any] = {
            "walk": f"{gait} T={T:g} S={S:.4f}",
            "steps": int(round(cycles * T / params["timestep"])),
            "fell": rep.fell,
            "run_steps_s": min(r["run_steps_s"] for r in runs),
        }
        if args.mj_step:
            again = _simulate(robot, res.trajectory, params, timed_step=True)
            row["mj_step_s"], row["steps_done"] = again["mj_step_s"], again["steps"]
        row["us_per_step"] = 1e6 * row["run_steps_s"] / row["steps"]
        outputs = _outputs(rep)
        name = f"{gait}_{T:g}_{S:.6f}.npz"
        if args.record:
            args.record.mkdir(parents=True, exist_ok=True)
            np.savez(args.record / name, fall_reason=np.asarray(rep.fall_reason), **outputs)
        if args.check:
            row["max_rel_diff"], row["identical"] = _compare(
                args.check / name, outputs, rep.fall_reason
            )
            all_same &= row["identical"]
        rows.append(row)
        print(row, flush=True)
    total = {
        "walk": "total",
        "steps": sum(r["steps"] for r in rows),
        "run_steps_s": sum(r["run_steps_s"] for r in rows),
    }
    if args.mj_step:
        total["mj_step_s"] = sum(r["mj_step_s"] for r in rows)
    total["us_per_step"] = 1e6 * total["run_steps_s"] / total["steps"]
    rows.append(total)
    info["load_average_at_end"] = os.getloadavg()
    out = args.out or RESULTS_DIR / f"mujoco_runs_{args.preset}.json"
    write_json(out, {"machine": info, "preset": args.preset, "rows": rows})
    columns = [
        ("walk", "walk", ""),
        ("steps", "steps", ""),
        ("fell", "fell", ""),
        ("run_steps_s", "_run_steps CPU [s]", "{:.2f}"),
        ("us_per_step", "µs/step", "{:.0f}"),
        ("mj_step_s", "mj_step CPU [s]", "{:.2f}"),
        ("identical", "bit-identical", ""),
        ("max_rel_diff", "max rel diff", "{:.1e}"),
    ]
    print(table(rows, columns))
    print(f"-> {out}")
    return 0 if all_same else 1


if __name__ == "__main__":
    raise SystemExit(main())
