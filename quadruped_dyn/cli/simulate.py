"""The ``simulate`` subcommand: replay a trajectory file's torques (Pinocchio or MuJoCo).

``quadruped-dyn simulate TRAJ.npz [--engine pinocchio|mujoco] [--cycles N] [--out SIM.npz]``
prints the tracking errors, the horizon of validity and the error's growth rate (exact replay,
docs/simulation.md) or the walking figures (contact simulation) and can write the simulated
motion in the trajectory file format (docs/trajectory-file.md). Exit 0; 1 when the replay
diverged or the MuJoCo walk fell (computed, but the motion left the plan); 2 on bad input.
``--out`` is checked before the simulation starts, and may not name the input file (by any
path: a hard or symbolic link, ``sub/../TRAJ.npz``): the input is never overwritten in place.
"""

from __future__ import annotations

import argparse
import math
from typing import TYPE_CHECKING

import numpy as np

from quadruped_dyn.cli.args import count, output_file, positive
from quadruped_dyn.validation import MAX_SIMULATED_SAMPLES  # the work limit, docs/limits.md

if TYPE_CHECKING:
    from quadruped_dyn.replay import TrackingErrors
    from quadruped_dyn.robot import Robot
    from quadruped_dyn.trajectory import Trajectory

__all__ = ["MAX_SIMULATED_SAMPLES", "register"]


def _torques(robot: Robot, traj: Trajectory, choice: str) -> np.ndarray | None:
    """The torques to drive with: None (the file's, all finite) or the filled closest ones."""
    from quadruped_dyn.exceptions import InvalidInput

    bad = int(np.sum(~traj.feasible))
    if bad == 0:
        return None
    if choice == "refuse":
        raise InvalidInput(
            "trajectory",
            f"{bad} of {traj.n_samples} samples are infeasible (NaN torques); choose "
            "--infeasible closest to drive them with the solver's closest torques",
        )
    from quadruped_dyn.torques import closest_torques

    filled = closest_torques(robot, traj)
    print(
        f"filled {filled.filled.size} infeasible samples with the closest torques (ProxSuite "
        "elastic QP: eq. 3 exact, least total violation); they violate:"
    )
    for line in filled.describe().splitlines():
        print("  " + line)
    return filled.u


def _print_errors(e: TrackingErrors, indent: str = "  ") -> None:
    rows = (
        ("base position ", e.base_position_max, e.base_position_rms, "m  "),
        ("base attitude ", e.base_attitude_max, e.base_attitude_rms, "rad"),
        ("joints        ", e.joint_max, e.joint_rms, "rad"),
        ("contact force ", e.force_max, e.force_rms, "N  "),
        ("contact moment", e.moment_max, e.moment_rms, "N·m"),
    )
    for name, mx, rms, unit in rows:
        print(f"{indent}{name} max {mx:.3e} {unit}  rms {rms:.3e} {unit.strip()}")
    print(f"{indent}stance feet    max {e.foot_max:.3e} m from the planned footholds")


def _replay(
    args: argparse.Namespace, robot: Robot, traj: Trajectory, u: np.ndarray | None
) -> tuple[Trajectory | None, bool]:
    """Run and print the exact replay; returns the output trajectory (or None) and diverged."""
    from quadruped_dyn.replay import floquet_analysis, replay

    ds = float(traj.t[1] - traj.t[0])
    dt = args.dt if args.dt is not None else (2 * ds if args.method == "rk4" else ds / 4)
    res = replay(
        robot, traj, dt=dt, method=args.method, cycles=args.cycles, u=u,
        threshold=args.threshold, bound=args.bound,
    )  # fmt: skip
    T = traj.meta.period
    print(
        f"exact replay ({args.method}, dt = {dt:.3g} s, {res.end:.4g} s = {res.end / T:.3g} "
        f"periods, {res.errors.n_compared} samples compared, {len(res.t)} nodes)"
    )
    exact = round(dt / ds) >= 1 and abs(dt / ds - round(dt / ds)) < 1e-9
    if args.method == "rk4":
        exact = exact and round(dt / ds) % 2 == 0
    if not exact:
        print(
            "  torques between samples are interpolated (dt not a multiple of "
            f"{'2 sample spacings' if args.method == 'rk4' else 'the sample spacing'}): the "
            "replay converges to the motion of the interpolated torques (docs/simulation.md)"
        )
    if res.diverged:
        print(f"  DIVERGED: stopped at t = {res.stop_time:.4g} s: {res.stop_reason}")
    if res.horizon is None:
        print(
            f"  valid over the whole replay: angular error <= {res.threshold:g} rad "
            f"(max {res.error.max(initial=0.0):.3e} rad)"
        )
    else:
        print(
            f"  horizon of validity: t = {res.horizon:.4g} s ({res.horizon / T:.3g} periods), "
            f"where the angular error passes {res.threshold:g} rad"
        )
    g = res.growth
    if math.isfinite(g.rate):
        double = f", doubling every {math.log(2) / g.rate:.3g} s" if g.rate > 0 else ""
        print(
            f"  error growth: rate {g.rate:.3g} 1/s (fit of ln error over {g.start:.3g}-"
            f"{g.end:.3g} s, x{g.growth:.3g}){double}; open loop the walk is unstable"
        )
    else:
        print(
            "  error growth: not measured (the error grew by less than 100x over the replay; "
            "--floquet gives the linearised rate)"
        )
    if args.floquet:
        fl = floquet_analysis(robot, traj if u is None else traj.with_torques(u), dt=dt,
                              method=args.method)  # fmt: skip
        mu = np.abs(fl.multipliers[:3])
        print(
            f"  linearised over one period: |multipliers| {', '.join(f'{m:.4g}' for m in mu)}; "
            f"dominant growth rate {fl.rate:.4g} 1/s"
        )
    valid = res.valid_until
    print(f"  errors up to t = {valid:.4g} s (within the horizon):")
    _print_errors(res.errors_until(valid), indent="    ")
    if res.stop_time > valid:
        e = res.errors
        print(
            f"  beyond the horizon, up to t = {res.stop_time:.4g} s, the open-loop motion leaves "
            f"the plan: attitude max {e.base_attitude_max:.3e} rad, joints max "
            f"{e.joint_max:.3e} rad"
        )
    out = res.to_trajectory() if int(np.sum(res.plan_index >= 0)) >= 2 else None
    return out, res.diverged


def _cmd_simulate(args: argparse.Namespace) -> int:
    """Run the replay or the contact simulation of a trajectory file and print the figures.

    Returns 0, or 1 when the replay diverged or the MuJoCo walk fell.
    """
    from quadruped_dyn.exceptions import InvalidInput
    from quadruped_dyn.fileio import same_file
    from quadruped_dyn.registry import robot_for_trajectory
    from quadruped_dyn.trajectory import Trajectory

    if args.out and same_file(args.trajectory, args.out):
        raise InvalidInput(
            "--out", f"{args.out} is the input trajectory; write the simulation to another file"
        )
    traj = Trajectory.load(args.trajectory)
    robot = robot_for_trajectory(traj)
    cycles = args.cycles
    if cycles is not None:
        per_cycle = max(1, round(traj.meta.period / float(traj.t[1] - traj.t[0])))
        if cycles * per_cycle > MAX_SIMULATED_SAMPLES:
            raise InvalidInput(
                "--cycles",
                f"{cycles} cycles of {per_cycle} samples exceed the limit of "
                f"{MAX_SIMULATED_SAMPLES} simulated samples",
            )
    out: Trajectory | None
    if args.engine == "pinocchio":
        from quadruped_dyn.replay import check_replay_step

        ds = float(traj.t[1] - traj.t[0])
        dt = args.dt if args.dt is not None else (2 * ds if args.method == "rk4" else ds / 4)
        span = traj.n_samples * ds if args.cycles is None else args.cycles * traj.meta.period
        check_replay_step(dt, ds, args.method, span)  # limits before any work
        u = _torques(robot, traj, args.infeasible)
        out, failed = _replay(args, robot, traj, u)
    else:
        from quadruped_dyn.mujoco_sim import PDGains, check_simulation_steps, simulate_mujoco

        cycles = args.cycles if args.cycles is not None else 5
        check_simulation_steps(
            traj, cycles=cycles, timestep=args.timestep
        )  # limits before any work
        u = _torques(robot, traj, args.infeasible)
        rep = simulate_mujoco(
            robot, traj, cycles=cycles, base=args.base, u=u,
            gains=PDGains.scaled(robot, stiffness=args.stiffness), timestep=args.timestep,
            progress=True,
        )  # fmt: skip
        print(f"MuJoCo contact simulation ({args.base} base, {cycles} cycles)")
        for line in rep.describe().splitlines():
            print("  " + line)
        out = rep.trajectory
        failed = rep.fell
    if args.out:
        if out is None:
            print("nothing written: the replay diverged before 2 samples")
        else:
            path = out.save(args.out)
            print(f"wrote {path} ({out.n_samples} samples)")
    return 1 if failed else 0


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``simulate`` subcommand to the ``quadruped-dyn`` sub-parsers."""
    s = subparsers.add_parser(
        "simulate",
        help="replay a trajectory's torques in forward dynamics (exact) or in MuJoCo (contacts)",
        description=(
            "Drive the robot with the trajectory's torques, open loop. --engine pinocchio "
            "integrates the forward dynamics with the planned stance feet held (exact replay). "
            "The walk is open-loop unstable: the error against the plan grows exponentially "
            "(about 10-15 1/s for Collie-2), so the replay reports the horizon of validity (when "
            "the angular error passes --threshold), the growth rate, and stops as diverged "
            "beyond --bound (exit 1). Within the horizon the errors shrink with the step at "
            "the scheme's order (rk4: 4, euler: 1) down to a floor set by the torque samples; "
            "steps finer than 2 sample spacings (rk4) converge to the motion of the "
            "interpolated torques, which more samples per cycle bring closer to the plan. "
            "--engine mujoco simulates floor contacts with friction, the torques plus a small "
            "joint PD, and reports whether it walks (exit 1 if it falls). See "
            "docs/simulation.md."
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
        "--infeasible", choices=["refuse", "closest"], default="refuse",
        help="samples without torques (NaN, infeasible): refuse (default), or fill each with "
        "the solver's closest torques (eq. 3 exact, least violation of the contact conditions "
        "and torque limits) and list what they violate",
    )  # fmt: skip
    s.add_argument(
        "--method", choices=["rk4", "euler"], default="rk4", help="pinocchio: integration scheme"
    )
    s.add_argument(
        "--dt", type=positive(float), default=None,
        help="pinocchio: step [s], an integer multiple or fraction of the sample spacing, "
        "from 1/1000 to 16 spacings, at most 1e5 steps (default 2 spacings for rk4, the finest "
        "step that uses only torque samples; 1/4 for euler)",
    )  # fmt: skip
    s.add_argument(
        "--threshold", type=positive(float), default=1e-2,
        help="pinocchio: angular error [rad] (attitude and joints) that ends the horizon of "
        "validity (default 0.01)",
    )  # fmt: skip
    s.add_argument(
        "--bound", type=positive(float), default=0.5,
        help="pinocchio: angular error [rad] at which the replay stops as diverged (default 0.5)",
    )  # fmt: skip
    s.add_argument(
        "--floquet", action="store_true",
        help="pinocchio: also linearise one period (4 nv replays) and print its Floquet "
        "multipliers and dominant growth rate",
    )  # fmt: skip
    s.add_argument(
        "--base", choices=["paper", "free"], default="paper",
        help="mujoco: 5-DoF paper base or a free-floating base",
    )  # fmt: skip
    s.add_argument(
        "--stiffness", type=float, default=3.0,
        help="mujoco: PD stiffness as a fraction of each joint's torque limit per rad (0: none)",
    )  # fmt: skip
    s.add_argument(
        "--timestep", type=positive(float), default=5e-4,
        help="mujoco: step [s], 1/n of the sample spacing, at most 1e6 steps",
    )  # fmt: skip
    s.set_defaults(func=_cmd_simulate)
