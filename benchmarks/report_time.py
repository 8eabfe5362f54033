"""Time of the main job, `quadruped-dyn report` (full and --quick), with its phases.

Each run is the real command line in a fresh process and a fresh output folder (no cache):
wall time, CPU time of the command and its worker processes (user + sys, from the waited-for
children's resource usage), and the peak resident memory of the largest of them. With
``--phases`` a further run of each preset calls the same ``build_report`` in a child process
that records when each of the report's sweeps and its figure drawing start and how long they
take (the explanation sweeps run at once), so the time outside all of them (imports, stability
models, criteria, judging) can be read off.

The machine is calibrated before and after (≥ 1 s busy loops, serial against one per worker,
``benchmarks/common.py``): on a shared machine the wall times mean something only beside it.
Results go to ``benchmarks/results/report_time.json``; the table is printed in markdown.

    python benchmarks/report_time.py [--presets quick full] [--repeats 1] [--workers 2]
                                     [--phases] [--out FILE]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from common import RESULTS_DIR, calibrate_parallelism, machine_info, table, write_json

TARGETS_S = {"quick": 5.0, "full": 30.0}
"""The speed issue's targets on the 2-core machine [s]."""

_PHASES_CHILD = """
import json, sys, time
T0 = time.perf_counter()
import quadruped_dyn.analysis.sweep as sweep
import quadruped_dyn.analysis.report as report
from quadruped_dyn.analysis.report import ReportSettings, build_report
from quadruped_dyn.analysis.report.figures import draw_apart
from quadruped_dyn.analysis.criteria.stability import StaticMarginLimit

compute = sys.modules["quadruped_dyn.analysis.report.compute"]  # the package's name is a function
phases = []

def record(name, t, computed=None):
    phases.append({"phase": name, "start_s": t - T0, "seconds": time.perf_counter() - t,
                   "computed": computed})

def timed(name, func, points=lambda res: None):
    def run(*args, **kw):
        t = time.perf_counter()
        res = func(*args, **kw)
        record(kw.get("desc", name) if name == "sweep" else name, t, points(res))
        return res
    return run

def timed_submit(func, *args):
    t = time.perf_counter()
    fut = submit(func, *args)
    if fut is not None and func is draw_apart:  # a figure job: from its submission to its end
        label = "figures in a worker: " + ", ".join(args[2])
        fut.add_done_callback(lambda _: record(label, t, len(args[2])))
    return fut

submit = sweep.submit_shared
sweep.run_sweep = timed("sweep", sweep.run_sweep, lambda res: res.n_computed)
sweep.submit_shared = timed_submit
report.draw = timed("figures drawn in the report's process", report.draw)
report._judged = timed("judging", report._judged)
report.write_report = timed("writing report.json, report.md", report.write_report)
margins = {"phase": "static margins (crawl stability; first call, total time)", "start_s": None,
           "seconds": 0.0, "computed": 0, "accumulated": True}
phases.append(margins)

def timed_margin(self, stride):
    t = time.perf_counter()
    res = margin(self, stride)
    if margins["start_s"] is None:
        margins["start_s"] = t - T0
    margins["seconds"] += time.perf_counter() - t
    margins["computed"] += 1
    return res

margin = StaticMarginLimit.margin
StaticMarginLimit.margin = timed_margin
compute.assemble = timed("assembly of the criteria", compute.assemble)

if __name__ == "__main__":
    preset, out, workers, dest = sys.argv[1], sys.argv[2], int(sys.argv[3]), sys.argv[4]
    settings = ReportSettings.quick() if preset == "quick" else ReportSettings.default()
    build_report(out, settings=settings, workers=workers, progress=False)
    total = time.perf_counter() - T0
    with open(dest, "w") as fh:
        json.dump({"total_s": total, "phases": phases}, fh)
"""


def _children_usage() -> tuple[float, int]:
    """CPU seconds (user + sys) and peak RSS [kB] of the waited-for children so far."""
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru.ru_utime + ru.ru_stime, int(ru.ru_maxrss)


def run_report(preset: str, workers: int) -> dict[str, Any]:
    """One ``quadruped-dyn report`` run in a fresh folder: wall, CPU, peak RSS, exit status.

    Peak RSS is the maximum over every process waited for so far (the earlier runs included),
    so the runs are made from small to large: quick before full.
    """
    with tempfile.TemporaryDirectory(prefix="qdyn-report-") as tmp:
        argv = [sys.executable, "-m", "quadruped_dyn.cli", "report", "--out", tmp,
                "--no-progress", "--workers", str(workers)]  # fmt: skip
        if preset == "quick":
            argv.append("--quick")
        cpu0, _ = _children_usage()
        t = time.perf_counter()
        done = subprocess.run(argv, capture_output=True, text=True, check=False)
        wall = time.perf_counter() - t
        cpu1, rss = _children_usage()
    if done.returncode not in (0, 1):
        raise SystemExit(f"report {preset} failed ({done.returncode}): {done.stderr[-2000:]}")
    return {
        "preset": preset,
        "workers": workers,
        "wall_s": wall,
        "cpu_s": cpu1 - cpu0,
        "peak_rss_mb": rss / 1024.0,
        "exit_status": done.returncode,
        "target_s": TARGETS_S[preset],
    }


def run_phases(preset: str, workers: int) -> dict[str, Any]:
    """The report's sweeps and figures timed inside one ``build_report`` call (a child process)."""
    with tempfile.TemporaryDirectory(prefix="qdyn-phases-") as tmp:
        script = Path(tmp) / "phases.py"
        script.write_text(_PHASES_CHILD)
        dest = Path(tmp) / "phases.json"
        argv = [
            sys.executable,
            str(script),
            preset,
            str(Path(tmp) / "out"),
            str(workers),
            str(dest),
        ]
        env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
        subprocess.run(argv, check=True, capture_output=True, env=env)
        data = json.loads(dest.read_text())
    data["phases"] = sorted((ph for ph in data["phases"] if ph["start_s"] is not None),
                            key=lambda ph: ph["start_s"])  # fmt: skip
    covered, end = 0.0, 0.0  # the union of the phases' intervals (the report runs some at once)
    for ph in (ph for ph in data["phases"] if not ph.get("accumulated")):  # intervals only
        a, b = ph["start_s"], ph["start_s"] + ph["seconds"]
        covered += max(0.0, b - max(a, end))
        end = max(end, b)
    data["serial_s"] = data["total_s"] - covered  # imports, stability models, criteria, judging
    data["preset"] = preset
    return data


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark; returns the exit status (0)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--presets", nargs="+", choices=("quick", "full"), default=["quick", "full"])
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--phases", action="store_true", help="also time the report's phases")
    ap.add_argument("--calibration-seconds", type=float, default=1.0)
    ap.add_argument("--out", type=Path, default=RESULTS_DIR / "report_time.json")
    args = ap.parse_args(argv)

    info = machine_info()
    if info["load_average_at_start"] is not None:
        info["load_average_at_start"] = [round(x, 2) for x in info["load_average_at_start"]]
    before = calibrate_parallelism(args.calibration_seconds, args.workers)
    order = [p for p in ("quick", "full") if p in args.presets]
    runs = [run_report(p, args.workers) for p in order for _ in range(args.repeats)]
    phases = [run_phases(p, args.workers) for p in order] if args.phases else []
    after = calibrate_parallelism(args.calibration_seconds, args.workers)
    try:
        info["load_average_at_end"] = [round(x, 2) for x in os.getloadavg()]
    except OSError:
        info["load_average_at_end"] = None
    for r in runs:
        r["cpu_per_wall"] = r["cpu_s"] / r["wall_s"]
        r["status"] = "met" if r["wall_s"] <= r["target_s"] else "missed"
    write_json(args.out, {"machine": info, "calibration": [before, after], "runs": runs,
                          "phases": phases})  # fmt: skip
    print(f"available parallelism: {before['available_parallelism']:.2f} before, "
          f"{after['available_parallelism']:.2f} after; load {info['load_average_at_start']} -> "
          f"{info['load_average_at_end']}")  # fmt: skip
    print(table(runs, [("preset", "preset", ""), ("wall_s", "wall [s]", "{:.1f}"),
                       ("cpu_s", "CPU [s]", "{:.1f}"), ("cpu_per_wall", "CPU/wall", "{:.2f}"),
                       ("peak_rss_mb", "peak RSS [MB]", "{:.0f}"),
                       ("target_s", "target [s]", "{:g}"), ("status", "status", "")]))  # fmt: skip
    for ph in phases:
        print(f"\n{ph['preset']}: {ph['total_s']:.1f} s, of which outside the sweeps and the "
              f"figures {ph['serial_s']:.1f} s")  # fmt: skip
        print(table(ph["phases"], [("phase", "phase", ""), ("start_s", "starts at [s]", "{:.1f}"),
                                   ("seconds", "takes [s]", "{:.1f}"),
                                   ("computed", "points", "")]))  # fmt: skip
    print(f"\nwrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
