"""Golden outputs of the two contracts users script against: ``report --quick`` and ``plan``.

The files under ``tests/golden/`` were written by the commands below before the code was moved
into layers; these tests pin that moving or retyping code changes no key and no value.

* ``report_quick.json``: ``quadruped-dyn report --quick`` (docs/report-json.md).
* ``plan_trot_collie2.npz``: ``quadruped-dyn plan --gait trot --period 0.8 --stride 0.1
  --samples-per-cycle 20 --cycles 1`` (docs/trajectory-file.md).

A change that is meant to alter these outputs regenerates them with ``QDYN_UPDATE_GOLDEN=1
python -m pytest tests/test_golden.py`` and says why in its commit message.

Tolerance: strings, booleans, integers and key sets must be identical. Floats are compared to
1e-6 relative (plus 1e-12 absolute for zeros): every number is deterministic on one machine (the
report is bitwise identical across runs and worker counts, tested in test_report.py), and the
margin only admits the last-bits differences of another BLAS kernel or CPU, which a bisection or
an active set may amplify by a few orders of magnitude. Any modelling change moves the numbers by
far more than that.
"""

from __future__ import annotations

import json
import math
import os
import shutil
from pathlib import Path

import numpy as np
import pytest

from quadruped_dyn.cli import main

GOLDEN = Path(__file__).parent / "golden"
UPDATE = os.environ.get("QDYN_UPDATE_GOLDEN") == "1"
RTOL, ATOL = 1e-6, 1e-12


def _differences(got, want, where: str = "$") -> list[str]:
    """Every place where ``got`` differs from ``want`` (keys, types, values), as readable lines."""
    if isinstance(want, dict):
        if not isinstance(got, dict):
            return [f"{where}: {type(got).__name__} instead of an object"]
        out = []
        if set(got) != set(want):
            out.append(
                f"{where}: keys added {sorted(set(got) - set(want))}, "
                f"removed {sorted(set(want) - set(got))}"
            )
        for key in sorted(set(got) & set(want)):
            out += _differences(got[key], want[key], f"{where}.{key}")
        return out
    if isinstance(want, list):
        if not isinstance(got, list) or len(got) != len(want):
            return [f"{where}: {got!r:.80} instead of a list of {len(want)}"]
        return [
            d
            for i, (g, w) in enumerate(zip(got, want, strict=True))
            for d in _differences(g, w, f"{where}[{i}]")
        ]
    if isinstance(want, float) and isinstance(got, int | float) and not isinstance(got, bool):
        if math.isnan(want) and math.isnan(got):
            return []
        if not math.isclose(got, want, rel_tol=RTOL, abs_tol=ATOL):
            return [f"{where}: {got!r} instead of {want!r}"]
        return []
    if type(got) is not type(want) or got != want:
        return [f"{where}: {got!r:.120} instead of {want!r:.120}"]
    return []


def test_differences_finds_every_kind_of_change():
    want = {"a": 1.0, "b": [1, "x"], "c": {"d": True}}
    assert _differences(want, want) == []
    assert _differences({"a": 1.0 + 1e-9, "b": [1, "x"], "c": {"d": True}}, want) == []
    changed = {"a": 1.001, "b": [1, "y"], "c": {"d": False}, "e": 0}
    found = _differences(changed, want)
    assert len(found) == 4 and any("keys added ['e']" in d for d in found)
    assert _differences({"a": 1, "b": [1], "c": {}}, want) != []


def test_report_quick_matches_the_golden_report(tmp_path):
    assert main(["report", "--quick", "--out", str(tmp_path)]) == 0
    got = json.loads((tmp_path / "report.json").read_text())
    if UPDATE:
        shutil.copy(tmp_path / "report.json", GOLDEN / "report_quick.json")
    want = json.loads((GOLDEN / "report_quick.json").read_text())
    assert _differences(got, want) == []


def test_plan_matches_the_golden_trajectory_file(tmp_path):
    out = tmp_path / "trot.npz"
    argv = ["plan", "--gait", "trot", "--period", "0.8", "--stride", "0.1"]
    # torque-feasible but unstable (T = 0.8 s > trot's T_max(S = 0.1 m) = 0.583 s): exit 1,
    # the file is written all the same
    assert main([*argv, "--samples-per-cycle", "20", "--cycles", "1", "--out", str(out)]) == 1
    if UPDATE:
        shutil.copy(out, GOLDEN / "plan_trot_collie2.npz")
    with (
        np.load(out, allow_pickle=False) as g,
        np.load(GOLDEN / "plan_trot_collie2.npz", allow_pickle=False) as w,
    ):
        assert sorted(g.files) == sorted(w.files)
        for key in w.files:
            assert g[key].shape == w[key].shape and g[key].dtype.kind == w[key].dtype.kind, key
            if key == "meta":
                assert _differences(json.loads(str(g[key])), json.loads(str(w[key]))) == []
            elif key == "contact":
                np.testing.assert_array_equal(g[key], w[key])
            else:
                np.testing.assert_allclose(g[key], w[key], rtol=RTOL, atol=1e-9, err_msg=key)


@pytest.mark.parametrize("name", ["report_quick.json", "plan_trot_collie2.npz"])
def test_golden_files_are_small(name):
    # report_quick.json was 33 kB before the assumptions ledger (91 values with their sources,
    # ~30 kB) and the T_opt explanation (~5 kB), 75 kB before the paper mode (~13 kB with its
    # conclusions), the sizing (~10 kB), the sensitivity (~10 kB) and the MuJoCo runs (~4 kB),
    # 131 kB now; the guard still catches a grid or a sweep dumped into the file by mistake
    assert (GOLDEN / name).stat().st_size < 160_000
