"""The ``simulate`` subcommand: replay a trajectory file's torques (Pinocchio or MuJoCo).

``quadruped-dyn simulate TRAJ.npz [--engine pinocchio|mujoco] [--cycles N] [--out SIM.npz]``
prints the tracking errors (exact replay) or the walking figures (contact simulation) and can
write the simulated motion in the trajectory file format (docs/trajectory-file.md). ``--out`` is
checked before the simulation starts, and may not name the input file (by any path: a hard or
symbolic link, ``sub/../TRAJ.npz``): the input is never overwritten in place.
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from quadruped_dyn.cli.args import count, output_file, positive

__all__ = ["MAX_SIMULATED_SAMPLES", "register"]

#: Most samples a simulation may extend the walk to (``--cycles`` × samples per cycle); the
#: extended walk and its replay hold a few kB per sample, so this bounds memory near 1 GB.
MAX_SIMULATED_SAMPLES = 200_000


def _robot_for(traj):
    from quadruped_dyn.exceptions import InvalidInput
    from quadruped_dyn.registry import ROBOTS, get_robot

    name = traj.meta.get("robot", "collie2")
    if not isinstance(name, str) or name not in ROBOTS:
        raise InvalidInput(
            "trajectory",
            f"meta robot {name!r} is not a registered robot; valid: {', '.join(sorted(ROBOTS))}",
        )
    return get_robot(name, base=traj.meta.get("base", "paper"))


def _cmd_simulate(args: argparse.Namespace) -> int:
    """Run the replay or the contact simulation of a trajectory file and print the figures.

    Returns 0, or 1 when the MuJoCo walk fell.
    """
    from quadruped_dyn.exceptions import InvalidInput
    from quadruped_dyn.fileio import same_file
    from quadruped_dyn.trajectory import Trajectory

    if args.out and same_file(args.trajectory, args.out):
        raise InvalidInput(
            "--out", f"{args.out} is the input trajectory; write the simulation to another file"
        )
    traj = Trajectory.load(args.trajectory)
    robot = _robot_for(traj)
    if not np.all(np.isfinite(traj.u)):
        bad = int(np.sum(~np.all(np.isfinite(traj.u), axis=1)))
        raise InvalidInput(
            "trajectory", f"{bad} infeasible samples without torques; nothing to simulate"
        )
    cycles = args.cycles
    if cycles is not None:
        period, ds = traj.meta.get("period"), float(traj.t[1] - traj.t[0])
        ratio = period / ds if isinstance(period, int | float) and period > 0 else math.nan
        per_cycle = round(ratio) if math.isfinite(ratio) and ratio >= 1 else traj.n_samples
        if cycles * per_cycle > MAX_SIMULATED_SAMPLES:
            raise InvalidInput(
                "--cycles",
                f"{cycles} cycles of {per_cycle} samples exceed the limit of "
                f"{MAX_SIMULATED_SAMPLES} simulated samples",
            )
    if args.engine == "pinocchio":
        from quadruped_dyn.replay import replay

        ds = float(traj.t[1] - traj.t[0])
        dt = args.dt if args.dt is not None else (2 * ds if args.method == "rk4" else ds / 4)
        res = replay(robot, traj, dt=dt, method=args.method, cycles=cycles)
        e = res.errors
        print(
            f"exact replay ({args.method}, dt = {dt:.3g} s, {e.n_compared} samples compared, "
            f"{len(res.t)} nodes)"
        )
        print(
            f"  base position  max {e.base_position_max:.3e} m    rms {e.base_position_rms:.3e} m"
        )
        print(
            f"  base attitude  max {e.base_attitude_max:.3e} rad  rms {e.base_attitude_rms:.3e} rad"
        )
        print(f"  joints         max {e.joint_max:.3e} rad  rms {e.joint_rms:.3e} rad")
        print(f"  contact force  max {e.force_max:.3e} N    rms {e.force_rms:.3e} N (vs planned)")
        print(f"  contact moment max {e.moment_max:.3e} N·m  rms {e.moment_rms:.3e} N·m")
        print(f"  stance feet    max {e.foot_max:.3e} m from the planned footholds")
        out = res.to_trajectory()
    else:
        from quadruped_dyn.mujoco_sim import PDGains, simulate_mujoco

        cycles = cycles if cycles is not None else 5
        rep = simulate_mujoco(
            robot, traj, cycles=cycles, base=args.base,
            gains=PDGains.scaled(robot, stiffness=args.stiffness), timestep=args.timestep,
            progress=True,
        )  # fmt: skip
        print(f"MuJoCo contact simulation ({args.base} base, {cycles} cycles)")
        for line in rep.describe().splitlines():
            print("  " + line)
        out = rep.trajectory
    if args.out:
        path = out.save(args.out)
        print(f"wrote {path}")
    fell = bool(out.meta["simulation"].get("fell", False))
    return 1 if fell else 0


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``simulate`` subcommand to the ``quadruped-dyn`` sub-parsers."""
    s = subparsers.add_parser(
        "simulate",
        help="replay a trajectory's torques in forward dynamics (exact) or in MuJoCo (contacts)",
        description=(
            "Drive the robot with the trajectory's torques. --engine pinocchio integrates the "
            "forward dynamics with the planned stance feet held (exact replay: errors against "
            "the plan shrink with the step); --engine mujoco simulates floor contacts with "
            "friction, the torques plus a small joint PD, and reports whether it walks."
        ),
    )
    s.add_argument("trajectory", help="trajectory file (.npz) written by 'quadruped-dyn plan'")
    s.add_argument("--engine", choices=["pinocchio", "mujoco"], default="pinocchio")
    s.add_argument(
        "--cycles", type=count, default=None,
        help="periods to simulate (walk repeated periodically); default: the file's samples "
        "(pinocchio) or 5 (mujoco)",
    )  # fmt: skip
    s.add_argument(
        "--out",
        type=output_file(".npz"),
        default=None,
        help="write the simulated trajectory (.npz; not the input file)",
    )
    s.add_argument(
        "--method", choices=["rk4", "euler"], default="rk4", help="pinocchio: integration scheme"
    )
    s.add_argument(
        "--dt", type=positive(float), default=None,
        help="pinocchio: step [s], a multiple or fraction of the sample spacing (default 2 "
        "spacings for rk4, 1/4 for euler)",
    )  # fmt: skip
    s.add_argument(
        "--base", choices=["paper", "free"], default="paper",
        help="mujoco: 5-DoF paper base or a free-floating base",
    )  # fmt: skip
    s.add_argument(
        "--stiffness", type=float, default=3.0,
        help="mujoco: PD stiffness as a fraction of each joint's torque limit per rad (0: none)",
    )  # fmt: skip
    s.add_argument("--timestep", type=positive(float), default=5e-4, help="mujoco: step [s]")
    s.set_defaults(func=_cmd_simulate)
