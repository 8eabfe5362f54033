"""CPU time of the report's sensitivity and sizing steps, replayed from a report's own sweeps.

Reads the points of ``DIR/sensitivity`` and ``DIR/sizing`` (the journals a ``quadruped-dyn report``
run left) and computes every point again in this process, one after the other, timing each part
with ``time.process_time`` (the machine is shared: wall time is not the measure). The results are
compared with the journal's (the thresholds to the bisection tolerance, the scales to 1e-9
relative, every other value exactly), so a run both measures and checks.

    python benchmarks/lp_speed.py /tmp/report-quick /tmp/report-full [--repeats 1] [--out FILE]

Parts: ``plan`` (``evaluate_walk`` of the sensitivity's probe walks), ``problems``
(``trajectory_problems``), ``thresholds`` (the rest of ``walk_thresholds``: the LPs), ``sizing``
(``sizing_point`` and ``speed_torque_point`` whole, planning included; ``size_actuators``: the
sizing proper, inside them).
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import RESULTS_DIR, machine_info  # noqa: E402


def _journal(path: Path) -> list[dict[str, Any]]:
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def _same(a: Any, b: Any, rel: float) -> bool:
    """Equal JSON values, floats to ``rel`` relative (inf and NaN equal to themselves)."""
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k], rel) for k in a)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(_same(x, y, rel) for x, y in zip(a, b, strict=True))
    if isinstance(a, float) or isinstance(b, float):
        x, y = float(a), float(b)
        if math.isnan(x) or math.isnan(y):
            return math.isnan(x) and math.isnan(y)
        return x == y or abs(x - y) <= rel * max(abs(x), abs(y))
    return bool(a == b)


def _thresholds_match(got: dict[str, float], want: dict[str, float], tol: dict) -> bool:
    from quadruped_dyn.analysis.criteria.sensitivity import MASS, MU, SOLE, STANCE

    ok = _same(got[STANCE], want[STANCE], 1e-9) and _same(got[MASS], want[MASS], 1e-9)
    for name in (MU, SOLE):
        a, b = got[name], want[name]
        ok = ok and (a == b or (math.isfinite(a) and math.isfinite(b) and abs(a - b) <= tol[name]))
    return bool(ok)


def sensitivity_times(directory: Path) -> dict[str, Any]:
    """Replay of ``directory/sensitivity``: CPU seconds per part and the check against it."""
    from quadruped_dyn.analysis.criteria import sensitivity as sens
    from quadruped_dyn.analysis.sweep import evaluate_walk, point_robot
    from quadruped_dyn.exceptions import QuadrupedDynError

    times = {"plan": 0.0, "problems": 0.0, "thresholds": 0.0}
    bad = []
    records = _journal(directory / "sensitivity" / "results.jsonl")
    for rec in records:
        params, want = rec["params"], rec["result"]
        robot = point_robot(params)
        t0 = time.process_time()
        try:
            res = evaluate_walk({**params, "task": "walk"})
        except QuadrupedDynError:
            times["plan"] += time.process_time() - t0
            continue
        t1 = time.process_time()
        times["plan"] += t1 - t0
        ranges = {k: (v[0], v[1]) for k, v in params["ranges"].items()}
        got = sens.walk_thresholds(robot, res, ranges, params["tol"])
        times["thresholds"] += time.process_time() - t1
        if not _thresholds_match(got, want["thresholds"], params["tol"]):
            bad.append({"params": params, "got": got, "want": want["thresholds"]})
    return {"points": len(records), **times, "total": sum(times.values()), "mismatches": bad}


def sizing_times(directory: Path) -> dict[str, Any]:
    """Replay of ``directory/sizing``: CPU seconds of its points and the check against it."""
    from quadruped_dyn import sizing
    from quadruped_dyn.analysis.report.sizing import sizing_point, speed_torque_point

    funcs = {"sizing": sizing_point, "speed_torque": speed_torque_point}
    times = dict.fromkeys(funcs, 0.0)
    inner = {"size_actuators": 0.0}
    plain = sizing.size_actuators

    def timed(*args: Any, **kwargs: Any) -> Any:
        t0 = time.process_time()
        try:
            return plain(*args, **kwargs)
        finally:
            inner["size_actuators"] += time.process_time() - t0

    bad = []
    records = _journal(directory / "sizing" / "results.jsonl")
    sizing.size_actuators = timed  # type: ignore[assignment]  # the callers import it late
    try:
        for rec in records:
            task = rec["params"]["task"]
            t0 = time.process_time()
            got = json.loads(json.dumps(funcs[task](rec["params"])))
            times[task] += time.process_time() - t0
            if not _same(got, rec["result"], 1e-9):
                bad.append({"params": rec["params"], "got": got, "want": rec["result"]})
    finally:
        sizing.size_actuators = plain  # type: ignore[assignment]
    total = sum(times.values())
    return {"points": len(records), **times, **inner, "total": total, "mismatches": bad}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dirs", nargs="+", type=Path, help="report directories (their sweeps)")
    ap.add_argument("--repeats", type=int, default=1, help="runs per directory (min taken)")
    ap.add_argument("--out", type=Path, default=RESULTS_DIR / "lp_speed.json")
    args = ap.parse_args()
    np.seterr(all="ignore")
    # imported before timing: in the report they are imported already
    import quadruped_dyn.analysis.criteria.sensitivity  # noqa: F401
    import quadruped_dyn.analysis.criteria.speed_torque  # noqa: F401
    import quadruped_dyn.analysis.report.sizing  # noqa: F401
    import quadruped_dyn.analysis.sweep  # noqa: F401
    import quadruped_dyn.sizing  # noqa: F401

    out: dict[str, Any] = {"machine": machine_info(), "runs": {}}
    for d in args.dirs:
        runs = [(sensitivity_times(d), sizing_times(d)) for _ in range(args.repeats)]
        sens = min((r[0] for r in runs), key=lambda r: r["total"])
        size = min((r[1] for r in runs), key=lambda r: r["total"])
        out["runs"][str(d)] = {"sensitivity": sens, "sizing": size}
        print(
            f"{d}: sensitivity {sens['points']} points: plan {sens['plan']:.2f} s, thresholds "
            f"{sens['thresholds']:.2f} s, total {sens['total']:.2f} s CPU, "
            f"{len(sens['mismatches'])} mismatches; sizing {size['points']} points: "
            f"{size['total']:.2f} s CPU ({size['sizing']:.2f} sizing, "
            f"{size['speed_torque']:.2f} speed_torque; size_actuators {size['size_actuators']:.2f}"
            f"), {len(size['mismatches'])} mismatches"
        )
        for m in sens["mismatches"] + size["mismatches"]:
            print("  MISMATCH", json.dumps(m, default=str)[:600])
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(out, indent=1, default=str))


if __name__ == "__main__":
    main()
