r"""Compare quadrupeds on the paper's three criteria: stability, maximum speed, energy.

For each robot, with the same recipe for every one (Collie-2 included), in the robot's **own
standing posture** (:func:`~quadruped_dyn.analysis.criteria.posture.own_posture`: its SRDF
"standing" state, else legs straight at zero angles as Collie-2's, else 0.85 × the leg length
``l``; ``l`` is the leg's maximal reach, :func:`planners.wholebody.leg_length`) and with **its
own torque limits**:

* **Stability (sec. 4).** The pace roll pendulum of App. B (eq. 8, 44, 45; hip roll = the leg's
  first joint, :func:`planners.wholebody.pace_pendulum`) and its maximum period for the limit
  angle :math:`\xi_{1limit} = 10°` (the paper's experimental value for Collie-2, **borrowed**
  for the other robots): :math:`T_{max} = \sqrt{32\xi_{1limit}/b}` (eq. 10) and the exact
  steady solution. The trot pendulum of sec. 4.2 needs the soles' width (its pivot line is
  uncertain by the sole) and an experimental :math:`T_{max}` at S = 0 to calibrate: it is given
  for robots with soles (Collie-2, calibrated to the paper's 0.8 s, predicted at S = 6 cm) and
  is not computable for point feet (``not_applicable``).
* **Maximum speed (sec. 5), analytic.** :func:`planners.swing.max_speed_analysis` with
  :math:`U_{limit}` = the fore-right hip pitch joint's torque limit, :math:`J` = the swinging
  leg's inertia about its hip pitch axis (joint-space inertia of ``crba`` in the posture),
  :math:`l`, and eq. (14)'s :math:`T_{max}` as in the report's sec. 5: trot's :math:`T_{max}`
  at S = 0 (the paper's 0.8 s) for robots with soles, the pace :math:`T_{max}` of eq. (10) for
  point feet (their trot stability cap). Its dimensionless form, the Froude number
  :math:`Fr = V_{Gmax}^2/(g l)`, compares robots of different sizes; where it exceeds 1
  (:data:`FROUDE_WALK_LIMIT`) eq. (17) is not a walking speed (``not_applicable``).
* **Maximum speed, full dynamics** (``V_Gmax_full``, filled by the report's comparison sweep,
  :func:`full_speed_caps` and :func:`full_speed`): the report's bisection on the stride
  (:func:`~quadruped_dyn.analysis.criteria.max_speed.max_stride_point`) for trot and pace over the
  report preset's periods scaled to the robot, walks in the posture, every QP sample within the
  torque limits and contact conditions, strides capped by stability.
* **Energy (sec. 6).** Trots at the common Froude number :math:`Fr = V_G^2/(g l)`
  (:data:`FROUDE`), i.e. :math:`V_G = \sqrt{Fr\,g\,l}`, over periods :math:`T = \tau\sqrt{l/g}`
  (the same dimensionless periods τ for every robot) with strides :math:`S = \alpha V_G T`,
  swing height 0.1 l, planned in the posture and solved with the Joule objective (eq. 21) by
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

__all__ = [
    "FROUDE",
    "FROUDE_WALK_LIMIT",
    "FULL_SPEED_GAITS",
    "compare_robots",
    "format_table",
    "full_speed",
    "full_speed_caps",
    "robot_criteria",
]

FROUDE = 0.01
"""Common Froude number :math:`V_G^2/(g l)` of the energy comparison [-]: 0.17 m/s for Collie-2,
inside its full-dynamics maximum speed (Fr ≈ 0.024) and the report's speed grid; the former 0.1
(0.54 m/s) is beyond what its hip pitch limit allows, so no trot was feasible."""

FROUDE_WALK_LIMIT = 1.0
"""Froude number beyond which a speed is not a walk [-]: at :math:`V^2 > g l` the centripetal
acceleration of the body vaulting over a stance leg exceeds gravity, the foot would leave the
floor, while the paper's walks (duty factor ≥ 0.5) keep a foot on it at all times."""

FULL_SPEED_GAITS = ("trot", "pace")
"""Gaits of the full-dynamics :math:`V_{Gmax}` (the paper's sec. 5 gaits, duty factor 0.5)."""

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


def _borrowed(robot: Robot) -> list[str]:
    """The inputs taken from Collie-2's experiments for another robot, in words."""
    if robot.name == "collie2":
        return []
    out = ["xi1limit = 10° (Collie-2's experiment; pace T_max of eq. 10)"]
    if robot.sole is not None:
        out.append("trot T_max(S = 0) = 0.8 s (Collie-2's experiment; trot pendulum, eq. 14)")
    else:
        out.append("through xi1limit: the trot stability cap and eq. 14's T_max (point feet)")
    return out


def robot_criteria(
    robot: Robot, *, quick: bool = False, mu: float = 0.6, froude: float = FROUDE
) -> dict:
    r"""The three criteria of one robot (module docstring for the recipe).

    Kept in one piece: one row of criteria filled section by section (posture, stability,
    maximum speed, energy), each section guarded so that a failing criterion leaves a note and
    the next sections still use what the earlier ones found (T_max, the posture).

    Args:
        robot: A registered or user robot with 4 walkable legs
            (:func:`planners.wholebody.check_walkable`).
        quick: Fewer periods (4) and samples (24 per cycle) for the energy sweep; default 7
            periods, 48 samples per cycle.
        mu: Friction coefficient of the trots [-].
        froude: Froude number :math:`V_G^2/(g l)` of the energy trots [-], > 0.

    Returns:
        A dict: ``robot``, ``mass`` [kg], ``leg_length`` l [m], ``posture`` (its rule, in
        words), ``hip_height`` [m] (of the posture), ``walk_hip_height`` [m] (of its walks),
        ``U_limit`` [N·m], ``J_swing`` [kg m²], ``pace_T_max_eq10`` and ``pace_T_max_exact``
        [s], ``trot_T_max`` [s] (at S = 6 cm, or None), ``T_max_eq14`` [s] and
        ``T_max_eq14_source``, ``S_max`` [m], ``V_Gmax`` [m/s] (eq. 17/19), ``speed_type``
        ("a"/"b"), ``Fr_max`` [-] (its Froude number), ``froude``, ``speed`` V_G [m/s] of the
        energy trots, ``periods`` [s], ``P`` [J/m] per period (NaN if infeasible), ``T_opt`` [s],
        ``P_opt`` [J/m], ``trot_feasible`` (periods feasible / tried), ``trot_failure`` (first
        failing condition or ""), ``motors_assumed``, ``torque_limits_assumed``, ``borrowed``
        (inputs taken from Collie-2, in words), ``not_applicable`` (criterion -> why the paper's
        criterion does not apply to this robot) and ``notes`` (why a value is missing). Values
        that cannot be computed are None. The full-dynamics keys (``V_Gmax_full``, ...) are
        added by :func:`full_speed`.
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
    )
    from quadruped_dyn.analysis.criteria.posture import own_posture
    from quadruped_dyn.energy import cycle_energy
    from quadruped_dyn.registry import ROBOTS
    from quadruped_dyn.solvers import make_solver

    froude = positive_real("froude", froude)
    check_walkable(robot)
    notes: list[str] = []
    not_applicable: dict[str, str] = {}
    g = -float(robot.model.gravity.linear[2])
    fr, hr, fl, hl = robot.legs
    l_ = leg_length(robot, fr)
    posture = own_posture(robot)
    q = posture.q
    h_walk = 0.85 * l_ if posture.walk_hip_height is None else posture.walk_hip_height
    spec = ROBOTS.get(robot.name)
    row: dict = {
        "robot": robot.name,
        "mass": robot.mass,
        "leg_length": l_,
        "posture": posture.source,
        "hip_height": posture.hip_height,
        "walk_hip_height": h_walk,
        "motors_assumed": any(m.assumed for m in robot.motors),
        "torque_limits_assumed": bool(spec and spec.assumed_torque_limits),
        "borrowed": _borrowed(robot),
    }
    # ---- stability (sec. 4)
    T_pace = None
    row["pace_T_max_eq10"] = row["pace_T_max_exact"] = row["trot_T_max"] = None
    try:
        pend = pace_pendulum(robot, q, (fr, hr))
        row["pace_T_max_eq10"] = T_pace = pend.t_max_eq10(PACE_XI1_LIMIT_PAPER)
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
        not_applicable["trot_stability"] = (
            "point feet: the diagonal pendulum of sec. 4.2 pivots on the soles' width and is "
            "calibrated on a measured T_max(S = 0); with point contacts it has neither"
        )
    # ---- maximum speed (sec. 5)
    name, iu, iv = _hip_pitch_index(robot, fr)
    U = float(robot.torque_limits[iu])
    M = pin.crba(robot.model, robot.model.createData(), q)
    J = float(M[iv, iv])
    T14 = TROT_T_MAX_S0_PAPER if robot.sole is not None else T_pace
    row.update(
        U_limit=U,
        J_swing=J,
        T_max_eq14=T14,
        T_max_eq14_source="trot T_max at S = 0 (input)"
        if robot.sole is not None
        else "trot stability cap for point feet: the pace T_max of eq. 10",
        S_max=None,
        V_Gmax=None,
        speed_type=None,
        Fr_max=None,
    )
    if T14 is not None:
        ms = max_speed_analysis(U, J, l_, T14)
        row.update(
            S_max=ms.S_max, V_Gmax=ms.V_Gmax, speed_type=ms.type, Fr_max=ms.V_Gmax**2 / (g * l_)
        )
        if row["Fr_max"] > FROUDE_WALK_LIMIT:
            not_applicable["V_Gmax_eq17"] = (
                f"eq. 17 gives Fr = {row['Fr_max']:.3g} > {FROUDE_WALK_LIMIT:g}: beyond the "
                "walking limit V² = g l (the body vaulting over a stance leg would lift the "
                "foot off), so the swing leg's torque never binds a walk; the stance legs' "
                "torques and the contacts do (V_Gmax_full)"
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
            hip_height=h_walk,
        )
        try:
            # ProxSuite capped at the sweeps' 1000 iterations (analysis.sweep.evaluate_walk):
            # an infeasible sample would otherwise iterate to its default 10 000
            res = plan_and_solve(
                robot,
                walk,
                mu=mu,
                objective="joule",
                solver=make_solver("proxsuite", max_iter=1000),
            )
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
        if robot.sole is None:
            not_applicable["energy_trot"] = (
                "point feet: two diagonal point contacts cannot resist the moment about the "
                "line through them, so a level-body trot (sec. 6's) is not a feasible walk"
            )
    row["not_applicable"] = not_applicable
    row["notes"] = notes
    return row


def full_speed_caps(
    robot: Robot, gaits: Sequence[str], periods: Sequence[float]
) -> dict[tuple[str, float], float]:
    """Largest stable stride [m] of each (gait, period) of the full-dynamics bisection.

    Robots with soles: the report's stability models
    (:func:`~quadruped_dyn.analysis.criteria.stability.gait_stability`, in Collie-2's posture).
    Point feet: the report's cap, every gait stable up to the pace :math:`T_{max}` of eq. (10)
    in the robot's own posture (as :func:`robot_criteria`'s ``pace_T_max_eq10``) at any stride
    (``inf``), beyond it at none (-1).

    Args:
        robot: The robot.
        gaits: Gaits of the bisection.
        periods: Periods [s].
    """
    if robot.sole is not None:
        from quadruped_dyn.analysis.criteria.stability import gait_stability

        stab = gait_stability(robot)
        return {(g, float(T)): stab.max_stable_stride(g, float(T)) for g in gaits for T in periods}
    from planners.pendulum import PACE_XI1_LIMIT_PAPER
    from planners.wholebody import pace_pendulum
    from quadruped_dyn.analysis.criteria.posture import own_posture

    legs = robot.legs
    T_max = pace_pendulum(robot, own_posture(robot).q, (legs[0], legs[1])).t_max_eq10(
        PACE_XI1_LIMIT_PAPER
    )
    return {(g, float(T)): math.inf if T <= T_max else -1.0 for g in gaits for T in periods}


def full_speed(row: dict, results: dict[tuple[str, float], dict], g: float) -> dict:
    """The full-dynamics keys of a row from its bisections' results (``max_stride_point``).

    Args:
        row: The :func:`robot_criteria` row (its ``leg_length``).
        results: (gait, period) -> :func:`~quadruped_dyn.analysis.criteria.max_speed.
            max_stride_point` result.
        g: Gravity [m/s²].

    Returns:
        ``V_Gmax_full`` [m/s] (the largest speed of a feasible, stable walk with stride > 0,
        None if there is none), ``Fr_full`` [-], ``V_Gmax_full_gait``, ``V_Gmax_full_T`` [s],
        ``V_Gmax_full_S`` [m], ``V_Gmax_full_limited_by`` and ``V_Gmax_full_failure`` (what
        stopped the bisection there), and ``V_Gmax_full_by_gait`` (gait -> [m/s] or None).
    """
    ok = {k: r for k, r in results.items() if r["stride"] > 0.0 and math.isfinite(r["P"])}
    by_gait: dict[str, float | None] = {}
    for gait, _ in results:
        speeds = [r["speed"] for (gg, _), r in ok.items() if gg == gait]
        by_gait[gait] = max(speeds) if speeds else None
    out: dict = {"V_Gmax_full_by_gait": by_gait}
    if not ok:
        why = "; ".join(
            sorted({f"{k[0]}: {r['failure'] or r['limited_by']}" for k, r in results.items()})
        )
        return out | {
            "V_Gmax_full": None,
            "Fr_full": None,
            "V_Gmax_full_gait": None,
            "V_Gmax_full_T": None,
            "V_Gmax_full_S": None,
            "V_Gmax_full_limited_by": None,
            "V_Gmax_full_failure": f"no feasible, stable stride > 0 ({why})",
        }
    (gait, T), r = max(ok.items(), key=lambda kv: kv[1]["speed"])
    return out | {
        "V_Gmax_full": r["speed"],
        "Fr_full": r["speed"] ** 2 / (g * row["leg_length"]),
        "V_Gmax_full_gait": gait,
        "V_Gmax_full_T": T,
        "V_Gmax_full_S": r["stride"],
        "V_Gmax_full_limited_by": r["limited_by"],
        "V_Gmax_full_failure": r["failure"],
    }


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
    ("hip_height", "stand h [m]", "{:.3f}"),
    ("U_limit", "U_limit [N·m]", "{:.3g}"),
    ("J_swing", "J [kg m²]", "{:.3g}"),
    ("pace_T_max_eq10", "T_max pace eq.10 [s]", "{:.3f}"),
    ("pace_T_max_exact", "T_max pace exact [s]", "{:.3f}"),
    ("trot_T_max", "T_max trot S=6cm [s]", "{:.3f}"),
    ("V_Gmax", "V_Gmax eq.17 [m/s]", "{:.3f}"),
    ("speed_type", "type", "{}"),
    ("Fr_max", "Fr", "{:.3g}"),
    ("V_Gmax_full", "V_Gmax full [m/s]", "{:.3f}"),
    ("V_Gmax_full_gait", "gait", "{}"),
    ("Fr_full", "Fr", "{:.3g}"),
    ("speed", "V_G energy trots [m/s]", "{:.3f}"),
    ("froude", "Fr", "{:.3g}"),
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

    Every speed has its Froude number :math:`V^2/(g l)` in the next ``Fr`` column.

    Args:
        rows: Rows from :func:`compare_robots` (with or without the full-dynamics keys of
            :func:`full_speed`).

    Returns:
        The table and, below it, one line per robot with notes (its posture, where the
        full-dynamics maximum speed is and what limits it, inputs borrowed from Collie-2,
        criteria of the paper that do not apply and why, infeasible trots, assumed motors or
        torque limits, values that could not be computed).
    """
    head = "| " + " | ".join(title for _, title, _ in _COLUMNS) + " |"
    rule = "|" + "|".join("---" for _ in _COLUMNS) + "|"
    lines = [head, rule]
    for row in rows:
        lines.append("| " + " | ".join(_cell(row.get(key), fmt) for key, _, fmt in _COLUMNS) + " |")
    foot = []
    for row in rows:
        extra = [f"posture: {row['posture']}"] if row.get("posture") else []
        if row.get("V_Gmax_full") is not None:
            extra.append(
                f"V_Gmax full at T = {row['V_Gmax_full_T']:.3f} s, S = {row['V_Gmax_full_S']:.3f} m"
                f" (limited by {row['V_Gmax_full_limited_by']}"
                + (f": {row['V_Gmax_full_failure']}" if row.get("V_Gmax_full_failure") else "")
                + ")"
            )
        elif row.get("V_Gmax_full_failure"):
            extra.append(f"V_Gmax full: {row['V_Gmax_full_failure']}")
        if row.get("borrowed"):
            extra.append("borrowed from Collie-2: " + ", ".join(row["borrowed"]))
        extra += [
            f"the paper's criterion does not apply ({k}): {v}"
            for k, v in row.get("not_applicable", {}).items()
        ]
        extra += list(row.get("notes", ()))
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
