r"""Compare quadrupeds on the paper's three criteria: stability, maximum speed, energy.

For each robot, with the same recipe for every one (Collie-2 included), at its default standing
posture (level body, hip pitch axes at 0.85 × leg length ``l``, feet under the hips; ``l`` is the
leg's maximal reach, :func:`planners.wholebody.leg_length`):

* **Stability (sec. 4).** The pace roll pendulum of App. B (eq. 8, 44, 45; hip roll = the leg's
  first joint, :func:`planners.wholebody.pace_pendulum`) and its maximum period for the limit
  angle :math:`\xi_{1limit} = 10°` (the paper's experimental value for Collie-2, an assumed input
  for the other robots): :math:`T_{max} = \sqrt{32\xi_{1limit}/b}` (eq. 10) and the exact
  steady solution. The trot pendulum of sec. 4.2 needs the soles' width (its pivot line is
  uncertain by the sole) and an experimental :math:`T_{max}` at S = 0 to calibrate: it is given
  for robots with soles (Collie-2, calibrated to the paper's 0.8 s, predicted at S = 6 cm) and
  is not computable for point feet.
* **Maximum speed (sec. 5).** :func:`planners.swing.max_speed_analysis` with
  :math:`U_{limit}` = the fore-right hip pitch joint's torque limit, :math:`J` = the swinging
  leg's inertia about its hip pitch axis (joint-space inertia of ``crba`` at the standing
  posture), :math:`l`, and :math:`T_{max}` = the pace :math:`T_{max}` of eq. (10) above (the
  paper's criterion; the exact one is not defined when the saddle :math:`b/a` lies below
  :math:`\xi_{1limit}`, eq. 9). Its
  dimensionless form, the Froude number :math:`V_{Gmax}^2/(g l)`, compares robots of
  different sizes.
* **Energy (sec. 6).** Trots at the common Froude number :math:`Fr = V_G^2/(g l) = 0.1`, i.e.
  :math:`V_G = \sqrt{0.1\,g\,l}`, over periods :math:`T = \tau\sqrt{l/g}` (the same
  dimensionless periods τ for every robot) with strides :math:`S = \alpha V_G T`, swing height
  0.1 l, planned and solved with the Joule objective (eq. 21) by
  :func:`planners.wholebody.plan_and_solve`. :math:`E_e` (eq. 21) and
  :math:`P = E_e/(V_G T)` (eq. 22) come from :func:`quadruped_dyn.energy.cycle_energy`. With
  four or more feasible periods, eq. (23) at fixed :math:`V_G`,
  :math:`P(T) = c_1/T^2 + c_2/T^4 + c_3T^2 + c_4` (:math:`c_i \ge 0`, non-negative least
  squares), is fitted and minimised over the periods' range for :math:`T_{opt}`; with fewer,
  :math:`T_{opt}` is the best feasible period. Motors that are assumed
  (``robot.motors[i].assumed``) make :math:`E_e` and :math:`P` relative numbers.

Point feet in trot: two diagonal point contacts cannot resist a moment about the line through
them, so a trot whose body is held level (the planner's trot, the paper's choice with
Collie-2's soles) is dynamically impossible for point-foot robots unless the CoM motion
balances that moment exactly. Such robots' trots come out infeasible with the failing condition
reported (``trot_failure``), never hidden.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence

import numpy as np
import pinocchio as pin
from scipy.optimize import nnls

from quadruped_dyn.exceptions import InvalidInput, QuadrupedDynError
from quadruped_dyn.robot import Robot
from quadruped_dyn.validation import positive_real

__all__ = ["FROUDE", "compare_robots", "format_table", "robot_criteria"]

FROUDE = 0.1
"""Common Froude number :math:`V_G^2/(g l)` of the energy comparison [-]."""

_TAU_QUICK = (2.0, 3.0, 4.0, 5.0)
_TAU_FULL = (1.5, 2.0, 2.5, 3.0, 3.5, 4.0, 5.0)
_TROT_STRIDE_PAPER = 0.06  # [m] the paper's second trot experiment (sec. 4.2)


def _reason(exc: Exception) -> str:
    return f"{type(exc).__name__}: {exc}"


def _hip_pitch_index(robot: Robot, leg: str) -> tuple[str, int, int]:
    name = robot.leg_joints[leg][1]
    return name, robot.actuated_joints.index(name), robot.model.joints[robot.joint_id(name)].idx_v


def _fit_t_opt(periods: np.ndarray, P: np.ndarray) -> tuple[float, float]:
    """T_opt and P(T_opt) from eq. (23) at fixed speed, fitted with c_i >= 0."""
    A = np.column_stack([periods**-2, periods**-4, periods**2, np.ones_like(periods)])
    scale = np.max(np.abs(A), axis=0)
    coef, _ = nnls(A / scale, P)
    coef = coef / scale
    grid = np.linspace(periods.min(), periods.max(), 2001)
    fit = np.column_stack([grid**-2, grid**-4, grid**2, np.ones_like(grid)]) @ coef
    i = int(np.argmin(fit))
    return float(grid[i]), float(fit[i])


def robot_criteria(
    robot: Robot, *, quick: bool = False, mu: float = 0.6, froude: float = FROUDE
) -> dict:
    r"""The three criteria of one robot (module docstring for the recipe).

    Kept in one piece: one row of criteria filled section by section (stability, maximum speed,
    energy), each section guarded so that a failing criterion leaves a note and the next sections
    still use what the earlier ones found (T_max, the standing pose).

    Args:
        robot: A registered or user robot with 4 walkable legs
            (:func:`planners.wholebody.check_walkable`).
        quick: Fewer periods (4) and samples (24 per cycle) for the energy sweep; default 7
            periods, 48 samples per cycle.
        mu: Friction coefficient of the trots [-].
        froude: Froude number :math:`V_G^2/(g l)` of the energy trots [-], > 0.

    Returns:
        A dict: ``robot``, ``mass`` [kg], ``leg_length`` l [m], ``hip_height`` [m],
        ``U_limit`` [N·m], ``J_swing`` [kg m²], ``pace_T_max_eq10`` and ``pace_T_max_exact`` [s],
        ``trot_T_max`` [s] (at S = 6 cm, or None), ``S_max`` [m], ``V_Gmax`` [m/s],
        ``speed_type`` ("a"/"b"), ``Fr_max`` [-], ``froude``, ``speed`` V_G [m/s] of the energy
        trots, ``periods`` [s], ``P`` [J/m] per period (NaN if infeasible), ``T_opt`` [s],
        ``P_opt`` [J/m], ``trot_feasible`` (periods feasible / tried), ``trot_failure`` (first
        failing condition or ""), ``motors_assumed``, ``torque_limits_assumed`` and ``notes``
        (why a value is missing). Values that cannot be computed are None.
    """
    from planners.pendulum import (
        PACE_XI1_LIMIT_PAPER,
        TROT_T_MAX_S0_PAPER,
        trot_pendulum_parameters,
    )
    from planners.swing import max_speed_analysis
    from planners.wholebody import (
        WalkSpec,
        check_walkable,
        leg_length,
        pace_pendulum,
        plan_and_solve,
        standing_configuration,
    )
    from quadruped_dyn.energy import cycle_energy
    from quadruped_dyn.registry import ROBOTS

    froude = positive_real("froude", froude)
    check_walkable(robot)
    notes: list[str] = []
    g = -float(robot.model.gravity.linear[2])
    fr, hr, fl, hl = robot.legs
    l_ = leg_length(robot, fr)
    h_hip = 0.85 * l_
    q = standing_configuration(robot, height=h_hip)
    spec = ROBOTS.get(robot.name)
    row: dict = {
        "robot": robot.name,
        "mass": robot.mass,
        "leg_length": l_,
        "hip_height": h_hip,
        "motors_assumed": any(m.assumed for m in robot.motors),
        "torque_limits_assumed": bool(spec and spec.assumed_torque_limits),
    }
    # ---- stability (sec. 4)
    T_max = None
    row["pace_T_max_eq10"] = row["pace_T_max_exact"] = row["trot_T_max"] = None
    try:
        pend = pace_pendulum(robot, q, (fr, hr))
        row["pace_T_max_eq10"] = T_max = pend.t_max_eq10(PACE_XI1_LIMIT_PAPER)
    except QuadrupedDynError as exc:
        notes.append(f"pace pendulum: {_reason(exc)}")
    else:
        try:
            row["pace_T_max_exact"] = pend.t_max_exact(PACE_XI1_LIMIT_PAPER)
        except QuadrupedDynError as exc:
            notes.append(f"pace T_max exact: {_reason(exc)}")
    if robot.sole is not None:
        try:
            model = robot.model
            trot = trot_pendulum_parameters(model, q, (fr, hl), sole=robot.sole)
            row["trot_T_max"] = trot.calibrate(TROT_T_MAX_S0_PAPER).t_max(_TROT_STRIDE_PAPER)
        except QuadrupedDynError as exc:
            notes.append(f"trot pendulum: {_reason(exc)}")
    else:
        notes.append("trot T_max: point feet (no sole width, no experiment to calibrate)")
    # ---- maximum speed (sec. 5)
    name, iu, iv = _hip_pitch_index(robot, fr)
    U = float(robot.torque_limits[iu])
    M = pin.crba(robot.model, robot.model.createData(), q)
    J = float(M[iv, iv])
    row.update(U_limit=U, J_swing=J, S_max=None, V_Gmax=None, speed_type=None, Fr_max=None)
    if T_max is not None:
        ms = max_speed_analysis(U, J, l_, T_max)
        row.update(
            S_max=ms.S_max, V_Gmax=ms.V_Gmax, speed_type=ms.type, Fr_max=ms.V_Gmax**2 / (g * l_)
        )
    else:
        notes.append("V_Gmax: no T_max")
    # ---- energy (sec. 6) at a common Froude number
    V = math.sqrt(froude * g * l_)
    taus = _TAU_QUICK if quick else _TAU_FULL
    n = 24 if quick else 48
    periods = np.array(taus) * math.sqrt(l_ / g)
    P = np.full(len(periods), np.nan)
    failure = ""
    for k, T in enumerate(periods):
        walk = WalkSpec(
            gait="trot",
            period=float(T),
            stride=float(0.5 * V * T),
            samples_per_cycle=n,
            cycles=1,
            swing_height=0.1 * l_,
            hip_height=h_hip,
        )
        try:
            res = plan_and_solve(robot, walk, mu=mu, objective="joule")
        except QuadrupedDynError as exc:
            failure = failure or f"T = {T:.3f} s: {_reason(exc)}"
            continue
        if res.summary.feasible:
            P[k] = cycle_energy(robot, res.trajectory).P
        elif not failure:
            f = res.summary.failures[0]
            where = f["leg"] + (f":{f['joint']}" if f["joint"] else "")
            failure = (
                f"T = {T:.3f} s: {res.summary.n_infeasible}/{res.summary.n_samples} samples "
                f"infeasible, first: {f['condition']} on {where or 'body'} ({f['value']:.3g})"
            )
    ok = np.isfinite(P)
    row.update(
        froude=froude,
        speed=V,
        periods=periods.tolist(),
        P=P.tolist(),
        trot_feasible=f"{int(ok.sum())}/{len(P)}",
        trot_failure=failure,
        T_opt=None,
        P_opt=None,
    )
    if ok.sum() >= 4:
        row["T_opt"], row["P_opt"] = _fit_t_opt(periods[ok], P[ok])
    elif ok.any():
        i = int(np.nanargmin(P))
        row["T_opt"], row["P_opt"] = float(periods[i]), float(P[i])
        notes.append("T_opt: best feasible period (fewer than 4 feasible for the eq. 23 fit)")
    else:
        notes.append(f"T_opt: no feasible trot at Fr = {froude:g}")
    row["notes"] = notes
    return row


def compare_robots(
    names: Iterable[str | Robot], *, quick: bool = False, froude: float = FROUDE
) -> list[dict]:
    """The criteria of several robots, one row each (see :func:`robot_criteria`).

    Args:
        names: Registry names (:func:`quadruped_dyn.registry.robot_names`) or robots.
        quick: Fewer periods and samples in the energy sweep.
        froude: Froude number of the energy trots [-] (default 0.1).

    Returns:
        One dict per robot, in the given order.

    Raises:
        UnknownRobot: A name that is not registered.
        InvalidInput: No robots, or a robot the planners cannot walk.
    """
    from quadruped_dyn.registry import get_robot

    items = list(names)
    if not items:
        raise InvalidInput("names", "no robots to compare")
    robots = [r if isinstance(r, Robot) else get_robot(r) for r in items]
    return [robot_criteria(r, quick=quick, froude=froude) for r in robots]


_COLUMNS: Sequence[tuple[str, str, str]] = (
    ("robot", "robot", "{}"),
    ("mass", "mass [kg]", "{:.2f}"),
    ("leg_length", "l [m]", "{:.3f}"),
    ("U_limit", "U_limit [N·m]", "{:.3g}"),
    ("J_swing", "J [kg m²]", "{:.3g}"),
    ("pace_T_max_eq10", "T_max pace eq.10 [s]", "{:.3f}"),
    ("pace_T_max_exact", "T_max pace exact [s]", "{:.3f}"),
    ("trot_T_max", "T_max trot S=6cm [s]", "{:.3f}"),
    ("V_Gmax", "V_Gmax [m/s]", "{:.3f}"),
    ("speed_type", "type", "{}"),
    ("Fr_max", "Fr at V_Gmax", "{:.3g}"),
    ("speed", "V_G energy trots [m/s]", "{:.3f}"),
    ("trot_feasible", "trots feasible", "{}"),
    ("T_opt", "T_opt [s]", "{:.3f}"),
    ("P_opt", "P [J/m]", "{:.4g}"),
)


def _cell(value, fmt: str) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "n/a"
    return fmt.format(value)


def format_table(rows: Sequence[dict]) -> str:
    """A markdown table of :func:`compare_robots` rows, with notes on what is missing/assumed.

    Args:
        rows: Rows from :func:`compare_robots`.

    Returns:
        The table and, below it, one line per robot with notes (infeasible trots, assumed
        motors or torque limits, values that could not be computed).
    """
    head = "| " + " | ".join(title for _, title, _ in _COLUMNS) + " |"
    rule = "|" + "|".join("---" for _ in _COLUMNS) + "|"
    lines = [head, rule]
    for row in rows:
        lines.append("| " + " | ".join(_cell(row.get(key), fmt) for key, _, fmt in _COLUMNS) + " |")
    foot = []
    for row in rows:
        extra = list(row.get("notes", ()))
        if row.get("trot_failure"):
            extra.append(f"trot infeasible at {row['trot_failure']}")
        if row.get("motors_assumed"):
            extra.append("motor R, G, K assumed: P is relative")
        if row.get("torque_limits_assumed"):
            extra.append("torque limits assumed from the public spec")
        if extra:
            foot.append(f"- **{row['robot']}**: " + "; ".join(extra))
    if foot:
        lines += ["", *foot]
    return "\n".join(lines)
