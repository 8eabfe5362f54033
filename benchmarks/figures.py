"""CPU time of the report's draw step (``figures.draw``) on the golden quick report.

Reads tests/golden/report_quick.json (or the report.json given with ``--report``, e.g. of a full
report) back (``Report.from_json``), builds the robot's stability models as the report does, then
times one ``figures.draw`` call (the nine PNG figures of ``report --quick``) with
``time.process_time`` (the machine may be shared: CPU time is the comparable number) and
``time.perf_counter``. Matplotlib is imported inside the timed call, as in the report, whose
computation does not import it. Run it in a fresh process per measurement::

    PYTHONPATH=$PWD python benchmarks/figures.py --out /tmp/figs

It prints the times and the PNG sizes, and checks the files and captions against the
report.json (the run that wrote it drew the same figures with the same captions).
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

from quadruped_dyn.analysis.criteria.stability import gait_stability
from quadruped_dyn.analysis.report import figures
from quadruped_dyn.analysis.report.model import Report
from quadruped_dyn.analysis.sweep import cached_robot

GOLDEN = Path(__file__).resolve().parent.parent / "tests" / "golden" / "report_quick.json"


def main() -> None:
    """Time one draw of the golden report's figures into ``--out``."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, required=True, help="folder for the PNG files")
    parser.add_argument("--report", type=Path, default=GOLDEN, help="a report.json to draw")
    args = parser.parse_args()
    golden = json.loads(args.report.read_text(encoding="utf-8"))
    report = Report.from_json(golden)
    st = report.settings
    stab = gait_stability(
        cached_robot(st.robot),
        xi_limit=math.radians(st.xi_limit_deg),
        trot_T_max_at_S0=st.trot_T_max_at_S0,
    )
    args.out.mkdir(parents=True, exist_ok=True)
    cpu, wall = time.process_time(), time.perf_counter()
    files, captions = figures.draw(args.out, report, stab)
    cpu, wall = time.process_time() - cpu, time.perf_counter() - wall
    assert files == golden["figures"] and captions == golden["figure_captions"]
    sizes = {name: (args.out / name).stat().st_size for name in sorted(files.values())}
    print(f"draw: {len(files)} figures, CPU {cpu:.2f} s, wall {wall:.2f} s")
    print(
        f"PNG bytes: {sum(sizes.values())} total; "
        + ", ".join(f"{k} {v}" for k, v in sizes.items())
    )


if __name__ == "__main__":
    main()
