"""Command line: help, one-line errors with non-zero exit, the plan file."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from quadruped_dyn import Trajectory
from quadruped_dyn.cli import main


def run(*args):
    return subprocess.run(
        [sys.executable, "-m", "quadruped_dyn.cli", *args],
        capture_output=True,
        text=True,
        timeout=300,
    )


def test_help_of_every_subcommand():
    out = run("--help")
    assert out.returncode == 0 and "plan" in out.stdout and "stance" in out.stdout
    for cmd in ("plan", "stance"):
        sub = run(cmd, "--help")
        assert sub.returncode == 0 and "usage" in sub.stdout


@pytest.mark.parametrize(
    ("args", "pattern"),
    [
        (["plan", "--gait", "gallop", "--period", "0.8", "--stride", "0.1"], "invalid choice"),
        (["plan", "--gait", "trot", "--period", "-1", "--stride", "0.1"], "must be finite and > 0"),
        (["plan", "--gait", "trot", "--period", "nan", "--stride", "0.1"], "must be finite"),
        (["plan", "--gait", "trot", "--period", "0.8", "--stride", "0.7"], "cannot reach"),
        (["plan", "--gait", "trot", "--period", "0.8", "--stride", "-0.1"], "stride"),
        (
            ["plan", "--gait", "trot", "--period", "0.8", "--stride", "0.1", "--robot", "rex"],
            "unknown robot 'rex'",
        ),
        (["stance", "--stance", "FR,XX"], "unknown leg 'XX'"),
    ],
)
def test_bad_input_one_line_error(args, pattern, capsys):
    if "invalid choice" in pattern or "finite" in pattern:  # argparse's own usage errors
        with pytest.raises(SystemExit) as info:
            main(args)
        assert info.value.code == 2
    else:
        assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err and pattern in err[-1]
    assert err[-1].startswith("quadruped-dyn")


def test_plan_writes_trajectory(tmp_path):
    out = tmp_path / "pace.npz"
    res = run(
        "plan",
        "--gait",
        "pace",
        "--period",
        "0.8",
        "--stride",
        "0.1",
        "--samples-per-cycle",
        "24",
        "--cycles",
        "1",
        "--out",
        str(out),
    )
    assert res.returncode == 0, res.stderr
    assert "torque-feasible: yes, 24/24 samples solved" in res.stdout
    assert "stable: yes, stable by the pace pendulum criterion" in res.stdout
    traj = Trajectory.load(out)
    assert traj.meta.gait == "pace" and traj.n_samples == 24
    assert np.all(np.isfinite(traj.u))


def test_plan_infeasible_exit_code_and_diagnosis(tmp_path):
    res = run(
        "plan",
        "--gait",
        "pace",
        "--period",
        "0.8",
        "--stride",
        "0.1",
        "--roll",
        "none",
        "--samples-per-cycle",
        "16",
        "--cycles",
        "1",
    )
    assert res.returncode == 1
    assert "torque-feasible: no" in res.stdout and "cop_y on" in res.stdout
    assert "not a valid walk: torque-infeasible (" in res.stdout


def test_stance_prints_torques():
    res = run("stance")
    assert res.returncode == 0, res.stderr
    assert "FR_knee_pitch" in res.stdout and "solved" in res.stdout


def test_plan_with_a_user_urdf_and_bad_files(tmp_path, capsys):
    from quadruped_dyn.robots_erd import example_robot_data_robot

    go2 = example_robot_data_robot("go2_description", "urdf", "go2.urdf")
    args = ["--gait", "trot", "--period", "0.95", "--stride", "0.14", "--samples-per-cycle", "16"]
    assert main(["plan", "--robot", str(go2), *args, "--cycles", "1"]) == 0
    assert "torque-feasible: yes, 16/16" in capsys.readouterr().out
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot")
    for path, pattern in ((bad, "malformed XML"), (tmp_path / "none.urdf", "no such file")):
        assert main(["plan", "--robot", str(path), *args]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) >= 1 and pattern in err[-1]


@pytest.mark.parametrize(
    ("error", "status", "pattern"),
    [
        (RuntimeError("boom\nsecond line"), 3, r"internal error \(RuntimeError: boom\); rerun"),
        (FileNotFoundError(2, "No such file or directory", "/x/y.npz"), 2, "cannot use /x/y.npz"),
        (MemoryError(), 2, "out of memory"),
    ],
)
def test_every_failure_is_one_line_with_its_status(monkeypatch, capsys, error, status, pattern):
    import re

    from quadruped_dyn.cli import stance

    def fail(args):
        raise error

    monkeypatch.setattr(stance, "_cmd_stance", fail)
    assert main(["stance"]) == status
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("quadruped-dyn stance: error: ")
    assert re.search(pattern, err[0]), err[0]
    assert main(["stance", "--debug"]) == status  # the traceback, then the same line
    err = capsys.readouterr().err
    assert "Traceback (most recent call last)" in err and re.search(pattern, err)


def test_version():
    out = run("--version")
    assert out.returncode == 0 and out.stdout.strip().startswith("quadruped-dyn 0.")


def test_docs_cli_page_names_every_subcommand_and_option():
    """docs/cli.md is the user's reference: it must keep up with the parser."""
    import argparse
    from pathlib import Path

    from quadruped_dyn.cli.main import parser

    text = (Path(__file__).parents[1] / "docs" / "cli.md").read_text()
    sub = next(a for a in parser()._actions if isinstance(a, argparse._SubParsersAction))
    missing = []
    for name, command in sub.choices.items():
        if f"## `quadruped-dyn {name}`" not in text:
            missing.append(name)
        for action in command._actions:
            for flag in action.option_strings:
                if flag.startswith("--") and flag not in ("--help", "--debug"):
                    if f"`{flag}" not in text:
                        missing.append(f"{name} {flag}")
    assert missing == []


def test_plan_plots_writes_the_walk_figures(tmp_path, capsys):
    out = tmp_path / "figs"
    args = ["plan", "--gait", "trot", "--period", "0.8", "--stride", "0.1"]
    small = ["--samples-per-cycle", "20", "--cycles", "1"]
    # torque-feasible, but beyond trot's T_max(S = 0.1 m) = 0.583 s: exit 1, figures written
    assert main([*args, *small, "--plots", str(out)]) == 1
    printed = capsys.readouterr().out
    for name in ("torques.png", "contact.png"):
        path = out / name
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert f"wrote {path}" in printed
    # a bad folder fails at once with a one-line error, before any planning
    (tmp_path / "file").write_text("x")
    for bad, pattern in (
        (tmp_path / "file", "is a file"),
        (tmp_path / "a" / "b", "does not exist"),
    ):
        assert main([*args, *small, "--plots", str(bad)]) == 2
        captured = capsys.readouterr()
        assert pattern in captured.err.strip().splitlines()[-1]
        assert "samples solved" not in captured.out


def test_stance_with_a_qpsolvers_backend_matches_the_default(capsys):
    """--solver qpsolvers:quadprog (docs/solvers.md) prints the default's torques (4 decimals)."""
    import re

    def numbers(lines):
        return [float(x) for line in lines for x in re.findall(r"[+-]\d+\.\d+", line)]

    assert main(["stance"]) == 0
    default = capsys.readouterr().out.splitlines()
    assert main(["stance", "--solver", "qpsolvers:quadprog"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert "solver qpsolvers:quadprog: solved" in out[0] and len(out) == len(default)
    np.testing.assert_allclose(numbers(out[1:]), numbers(default[1:]), rtol=0, atol=1.5e-4)
    with pytest.raises(SystemExit) as info:
        main(["stance", "--solver", "qpsolvers:nosuch"])
    assert info.value.code == 2


def test_plan_and_sweep_accept_every_registered_gait(capsys):
    from planners.gaits import GAITS

    out = run("plan", "--help").stdout
    assert "{" + ",".join(GAITS) + "}" in out
    # bound: planned level at constant speed, its pitch moment about the fore/hind soles and
    # the hip pitch torque it needs are beyond Collie-2 (sec. 3.1): infeasible, exit status 1
    args = ["--period", "0.4", "--stride", "0.05", "--samples-per-cycle", "16", "--cycles", "1"]
    assert main(["plan", "--gait", "bound", *args]) == 1
    printed = capsys.readouterr().out
    assert "collie2 bound" in printed and "torque-feasible: no" in printed and "cop_x" in printed
    assert ", ".join(GAITS) in " ".join(run("sweep", "--help").stdout.split())


def test_plan_crawl_with_the_centre_of_mass_shift_on_point_feet(capsys):
    """``--roll shift``: Go2's crawl becomes torque-feasible (level it fails on unilateral
    contact); its static margin stays <= 0 (at α = 0.75 the two triangles of a support change
    share only the diagonal), so the verdict is unstable by that criterion: exit status 1."""
    args = ["--robot", "go2", "--gait", "crawl", "--period", "0.72", "--stride", "0.077"]
    args += ["--samples-per-cycle", "16", "--cycles", "1"]
    assert main(["plan", *args]) == 1
    level = capsys.readouterr().out
    assert "torque-feasible: no" in level and "unilateral" in level
    assert main(["plan", *args, "--roll", "shift"]) == 1
    shifted = capsys.readouterr().out
    assert "torque-feasible: yes, 16/16 samples solved" in shifted
    assert "stable: no, unstable by the crawl static-margin criterion" in shifted


def test_report_takes_any_registered_gait():
    from quadruped_dyn.cli.main import parser

    args = parser().parse_args(["report", "--quick", "--gaits", "trot,bound"])
    assert args.gaits == ("trot", "bound")
    for bad in ("trot,gallop", "trot,trot", ","):
        with pytest.raises(SystemExit) as info:
            parser().parse_args(["report", "--gaits", bad])
        assert info.value.code == 2


def test_an_infeasible_stance_is_labelled_not_valid(capsys):
    """One stance leg cannot hold Collie-2 (sec. 3.2): its torques are shown as the closest."""
    assert main(["stance", "--stance", "FR"]) == 1
    out = capsys.readouterr().out
    assert "INFEASIBLE" in out and "NOT valid" in out
    violated = [line for line in out.splitlines() if "violated:" in line]
    assert violated and all(line.endswith(("N", "N·m")) for line in violated)


def test_plan_summary_counts_samples_not_joints(capsys):
    args = ["plan", "--gait", "pace", "--period", "0.8", "--stride", "0.1", "--roll", "none"]
    assert main([*args, "--samples-per-cycle", "20", "--cycles", "1"]) == 1
    lines = [line for line in capsys.readouterr().out.splitlines() if " of 20 samples" in line]
    assert lines  # "N of 20 samples", each N <= 20, with the unit of the margin
    for line in lines:
        n = int(line.rsplit(", ", 1)[1].split(" of ")[0])
        assert 1 <= n <= 20 and (" N " in line or " N·m " in line)


def test_stepping_in_place_is_a_valid_walk(capsys):
    """Stride 0 (V_G = 0): planned and solved; the energy per metre is said to be undefined."""
    args = ["plan", "--gait", "trot", "--period", "0.8", "--stride", "0"]
    assert main([*args, "--samples-per-cycle", "20", "--cycles", "1"]) == 0
    out = capsys.readouterr().out
    assert "torque-feasible: yes, 20/20" in out and "P = E_e/(V_G T) (eq. 22): undefined" in out
    assert "stable: yes" in out  # T = T_max(S = 0) = 0.8 s, the calibration input
