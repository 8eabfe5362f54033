r"""Sensitivity of a walk's feasibility to the model's assumed inputs: the threshold of each input.

A planned walk (gait, period, stride) is the same motion whatever the total mass scale, the torque
limits, the friction coefficient or the sole size: the planner's kinematics do not depend on them
(the pace roll pendulum's :math:`a, b` are ratios of the mass distribution, unchanged by a uniform
scale; the feet are placed at the sole centres). Only the torque problem of each sample changes, so
for every input the walk's feasibility is a **threshold** on that input, computed once per walk:

* **stance torque scale** :math:`f`: the torque limits of every joint of the legs *in stance at
  the sample* multiplied by :math:`f`, the swing legs' limits as they are. Per sample the smallest
  such :math:`f` is the sizing LP (:func:`quadruped_dyn.sizing.sample_scale`, group = the stance
  legs' joints, the others limited); the walk needs the largest over its samples, and is feasible
  iff :math:`f \ge f^*`. This is a per-sample limit the engine's QP does not have; the LP is exact
  for it (the QP's feasible set with those bounds).
* **total mass scale** :math:`k` (every link's mass and inertia times :math:`k`,
  :func:`mass_scaled_robot`): the mass matrix, the velocity terms and gravity are linear in the
  inertias, so the torques and contact wrenches of a motion scale by :math:`k`; the contact
  conditions are cones (invariant) and the limits are not, so the walk is feasible at mass
  :math:`k` iff it is feasible with every limit divided by :math:`k`: :math:`k \le 1/s^*_{all}`
  with :math:`s^*_{all}` the all-joints sizing scale. (Exact for ``fz_min = 0``, the report's
  setting; checked against a robot built with scaled inertias in the tests.) The Joule-optimal
  torques scale by :math:`k` where no limit binds, so P scales by :math:`k^2` and comparisons of P
  are unchanged.
* **friction coefficient** :math:`\mu` and **sole scale** :math:`\sigma` (both half-lengths times
  :math:`\sigma`): feasibility is monotone in each (a larger cone or sole only adds torques), but
  they multiply the normal force in the rows, so the threshold is found by bisection on the input,
  each step a feasibility test of the samples (:func:`contact_threshold`): a sample whose nominal
  torques satisfy the rows at the new value is feasible, any other is tested by LP; samples
  feasible at the nominal value are not re-tested above it, and a sample found feasible
  (infeasible) at one value is so at every larger (smaller) value without another LP.

Thresholds are clamped to the input's stated range: a walk feasible at the range's low end has
the low end as its threshold, one infeasible at
the top has ``inf``.

:func:`threshold_point` is the sweep point function (:mod:`quadruped_dyn.analysis.sweep`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import replace
from typing import Any

import numpy as np

from quadruped_dyn.exceptions import InvalidInput, QuadrupedDynError
from quadruped_dyn.robot import Robot
from quadruped_dyn.sizing import Rows
from quadruped_dyn.solvers.base import TorqueProblem

__all__ = [
    "FEASIBILITY_TOL",
    "MASS",
    "MU",
    "SOLE",
    "STANCE",
    "THRESHOLD_INPUTS",
    "contact_threshold",
    "mass_scaled_robot",
    "scale_threshold",
    "sole_scaled_robot",
    "threshold_params",
    "threshold_point",
    "walk_thresholds",
]

STANCE = "stance_torque_scale"
MASS = "mass_scale"
MU = "mu"
SOLE = "sole_scale"
THRESHOLD_INPUTS = (STANCE, MASS, MU, SOLE)
"""The inputs with a per-walk threshold, in report order."""

FEASIBILITY_TOL = 1e-9
"""A sample is LP-feasible at an input value when its all-joints sizing scale is <= 1 + this."""


def mass_scaled_robot(robot: Robot, k: float) -> Robot:
    """The robot with every link's mass and rotational inertia multiplied by ``k``.

    The centres of mass, geometry, legs, sole, motors and limits are the robot's.

    Args:
        robot: The robot.
        k: Scale [-], finite and > 0.

    Raises:
        InvalidInput: If k is not finite and positive.
    """
    import pinocchio as pin

    from quadruped_dyn.validation import positive_real

    k = positive_real("k", k)
    model = pin.Model(robot.model)
    for i in range(model.njoints):
        inertia = model.inertias[i]
        model.inertias[i] = pin.Inertia(
            k * inertia.mass, inertia.lever.copy(), k * inertia.inertia.copy()
        )
    return _rebuilt(robot, model, robot.sole)


def sole_scaled_robot(robot: Robot, sigma: float) -> Robot:
    """The robot with both sole half-lengths multiplied by ``sigma`` (a robot with soles).

    Args:
        robot: The robot (``robot.sole`` not None).
        sigma: Scale [-], finite and > 0.

    Raises:
        InvalidInput: If the robot has point feet or sigma is not finite and positive.
    """
    from quadruped_dyn.validation import positive_real

    sigma = positive_real("sigma", sigma)
    if robot.sole is None:
        raise InvalidInput("sole", f"{robot.name} has point feet; no sole to scale")
    hx, hy = robot.sole
    return _rebuilt(robot, robot.model, (sigma * hx, sigma * hy))


def _rebuilt(robot: Robot, model: Any, sole: tuple[float, float] | None) -> Robot:
    """A robot like ``robot`` on ``model`` with ``sole`` (limits and motors kept)."""
    return Robot.from_model(
        model,
        legs=dict(zip(robot.legs, robot.foot_frames, strict=True)),
        contact_model=robot.contact_model,
        sole=sole,
        name=robot.name,
        knee_forward=dict(robot.knee_forward),
        torque_limits=dict(zip(robot.actuated_joints, robot.torque_limits.tolist(), strict=True)),
        motors=dict(zip(robot.actuated_joints, robot.motors, strict=True)),
    )


def _stance_group(robot: Robot, stance: Sequence[str]) -> list[int]:
    """Indices (actuated order) of the joints of a sample's stance legs."""
    return [int(j) for leg in stance for j in robot.leg_u_indices(leg)]


def scale_threshold(
    robot: Robot,
    problems: Sequence[TorqueProblem],
    u_nominal: np.ndarray,
    groups: Sequence[list[int]],
) -> float:
    """The walk's smallest scale of a per-sample group of limits (the others as they are).

    The maximum over the samples of :func:`quadruped_dyn.sizing.sample_scale`. A sample whose
    nominal QP torques ``u_nominal[i]`` are finite (feasible) needs at most the largest
    ``|u_j| / ū_j`` over its group, so samples whose bound is below the maximum found so far are
    skipped (their LP cannot raise it, and their problem is not indexed); the others are
    screened by :func:`quadruped_dyn.sizing.fast_scale` (:func:`quadruped_dyn.sizing.
    pruned_scales`: the maximum is a :func:`~quadruped_dyn.sizing.sample_scale` value).

    Args:
        robot: The robot.
        problems: The samples' torque problems (nominal limits).
        u_nominal: The nominal QP torques [N·m], shape (N, k); NaN rows where infeasible.
        groups: Per sample, the indices of its group's joints (empty: the sample needs 0).

    Returns:
        The scale [-] (``inf`` if a sample is infeasible at every scale).
    """
    from quadruped_dyn.sizing import OnDemand, pruned_scales

    limits = robot.torque_limits
    bounds = np.array(
        [
            float(np.max(np.abs(u[g]) / limits[g])) if g and np.all(np.isfinite(u)) else math.inf
            for u, g in zip(u_nominal, groups, strict=True)
        ]
    )
    some = [i for i, g in enumerate(groups) if g]  # an empty group needs 0
    if not some:
        return 0.0
    row, _ = pruned_scales(
        OnDemand(lambda j: problems[some[j]], len(some)),
        bounds[some],
        [groups[i] for i in some],
        True,
        stop_at_inf=True,
    )
    return max(0.0, float(np.max(row)))


def _contact_rows(problem: TorqueProblem, settings: Any, memo: dict) -> Rows:
    """The sample's contact rows ``(G, c)`` on u with the contact ``settings``.

    The rows of :func:`quadruped_dyn.solvers.build_problem` (``G = G_f F``, ``c = c_f - G_f f0``):
    only the rows on the wrench depend on μ and the sole, not the sample's projection, so they
    are built once per stance rows and settings (``memo``) and the sample's problem is reused.
    """
    from quadruped_dyn.contact import contact_inequalities

    proj = problem.projection
    rows = proj.terms.rows
    sole = settings.sole if settings.sole is not None else problem.robot.sole
    key = (rows, settings, sole)
    if key not in memo:
        memo[key] = contact_inequalities(rows, settings, sole)[:2]
    Gf, cf = memo[key]
    return Gf @ proj.F, cf - Gf @ proj.f0


def _nominal_fits(rows: Rows, u: np.ndarray) -> bool:
    """Whether the nominal torques ``u`` satisfy the contact rows ``(G, c)``.

    ``u`` is NaN where the nominal QP had no solution; it is within the limits by construction.
    """
    G, c = rows
    return bool(np.all(np.isfinite(u)) and np.all(G @ u <= c + FEASIBILITY_TOL * (1 + np.abs(c))))


def _lp_feasible(problem: TorqueProblem, rows: Rows) -> bool:
    """Whether the sample has torques within every limit and the contact ``rows``.

    That is, its all-joints sizing scale is <= 1 + :data:`FEASIBILITY_TOL`: by
    :func:`quadruped_dyn.sizing.fast_scale`; where that value is within
    :data:`~quadruped_dyn.sizing.SCREEN_MARGIN` of the limit (or HiGHS stops short), by
    :func:`quadruped_dyn.sizing.sample_scale`, so the verdict is the latter's.
    """
    from quadruped_dyn.sizing import SCREEN_MARGIN, fast_scale, sample_scale

    every = range(problem.robot.k)
    limit = 1.0 + FEASIBILITY_TOL
    s = fast_scale(problem, every, rows=rows)
    if math.isnan(s) or abs(s - limit) <= SCREEN_MARGIN * limit:
        s = sample_scale(problem, every, rows=rows)[0]
    return s <= limit


def contact_threshold(
    robot: Robot,
    problems: Sequence[TorqueProblem],
    u_nominal: np.ndarray,
    settings_at: Callable[[float], Any],
    *,
    nominal: float,
    lo: float,
    hi: float,
    tol: float,
) -> float:
    """Smallest value in ``[lo, hi]`` of a contact input at which every sample is feasible.

    Bisection on the input (feasibility is monotone in it: a larger cone or sole only adds
    torques), to a bracket of ``tol``. Each step tests the samples, the one that failed last
    first (then those infeasible at the nominal value), and stops at the first infeasible one
    (the problems of the samples never tested are not built). A sample is feasible at the
    step's value when it is known feasible at a value below it (monotone), infeasible when known
    infeasible at a value above it; else when its nominal torques satisfy the new contact rows;
    else by its LP (:func:`_lp_feasible`). Above the nominal value, samples feasible there are
    not tested.

    Args:
        robot: The robot.
        problems: The samples' torque problems (nominal settings).
        u_nominal: The nominal QP torques [N·m], shape (N, k); NaN rows where infeasible.
        settings_at: Input value -> the samples' ``ContactSettings``.
        nominal: The nominal value.
        lo: Bottom of the range (returned when feasible there).
        hi: Top of the range (``inf`` returned when infeasible there).
        tol: Bracket width, > 0.

    Returns:
        The threshold (the top of the final bracket), ``lo`` or ``inf``.
    """
    N = len(problems)
    nominal_ok = np.all(np.isfinite(u_nominal), axis=1)
    order = np.argsort(nominal_ok, kind="stable").tolist()  # the likeliest to fail first
    feasible_from = np.full(N, math.inf)  # smallest value where the sample was found feasible
    infeasible_to = np.full(N, -math.inf)  # largest value where it was found infeasible
    memo: dict = {}

    def sample_ok(i: int, x: float, settings: Any) -> bool:
        if x >= feasible_from[i]:
            return True
        if x <= infeasible_to[i]:
            return False
        rows = _contact_rows(problems[i], settings, memo)
        ok = _nominal_fits(rows, u_nominal[i]) or _lp_feasible(problems[i], rows)
        if ok:
            feasible_from[i] = x
        else:
            infeasible_to[i] = x
        return ok

    def feasible(x: float) -> bool:
        settings = settings_at(x)
        for i in order:
            if x >= nominal and nominal_ok[i]:
                continue
            if not sample_ok(i, x, settings):
                order.insert(0, order.pop(order.index(i)))  # it is tested first next time
                return False
        return True

    if feasible(lo):
        return lo
    if not feasible(hi):
        return math.inf
    a, b = lo, hi
    while b - a > tol:
        mid = 0.5 * (a + b)
        if feasible(mid):
            b = mid
        else:
            a = mid
    return b


def walk_thresholds(
    robot: Robot,
    result: Any,
    ranges: dict[str, tuple[float, float]],
    tol: dict[str, float],
) -> dict[str, float]:
    """The four thresholds of a solved walk (module docstring).

    Args:
        robot: The robot of the walk.
        result: Its ``planners.wholebody.WalkResult`` (nominal settings).
        ranges: ``MU`` and ``SOLE`` -> (lo, hi) of the bisections.
        tol: ``MU`` and ``SOLE`` -> bracket width of the bisections.

    Returns:
        ``STANCE`` (smallest stance-limit scale, ``inf`` if none), ``MASS`` (largest mass scale,
        0 if none), ``MU`` and ``SOLE`` (smallest value in range, ``lo``, or ``inf``).
    """
    from quadruped_dyn.sizing import sample_problems

    traj = result.trajectory
    problems = sample_problems(robot, traj)  # built when a threshold needs them
    u = np.asarray(traj.u, dtype=float)
    ok = np.asarray(result.solution.feasible, dtype=bool)
    u = np.where(ok[:, None], u, np.nan)
    legs = np.array(robot.legs)
    stances = [_stance_group(robot, tuple(legs[c])) for c in np.asarray(traj.contact, dtype=bool)]
    stance = scale_threshold(robot, problems, u, stances)
    every = scale_threshold(robot, problems, u, [list(range(robot.k))] * traj.n_samples)
    base = problems[0].settings
    out = {STANCE: stance, MASS: 0.0 if math.isinf(every) else 1.0 / every}
    out[MU] = contact_threshold(
        robot,
        problems,
        u,
        lambda x: replace(base, mu=x),
        nominal=base.mu,
        lo=ranges[MU][0],
        hi=ranges[MU][1],
        tol=tol[MU],
    )
    sole = base.sole if base.sole is not None else robot.sole
    if sole is None:
        out[SOLE] = ranges[SOLE][0]  # point feet: no centre-of-pressure rows to scale
    else:
        out[SOLE] = contact_threshold(
            robot,
            problems,
            u,
            lambda x: replace(base, sole=(x * sole[0], x * sole[1])),
            nominal=1.0,
            lo=ranges[SOLE][0],
            hi=ranges[SOLE][1],
            tol=tol[SOLE],
        )
    return out


def threshold_params(
    walk: dict, *, ranges: dict[str, tuple[float, float]], tol: dict[str, float]
) -> dict:
    """The parameters of a threshold sweep point (:func:`threshold_point`).

    Args:
        walk: The walk (:func:`quadruped_dyn.analysis.sweep.walk_params`).
        ranges: ``MU`` and ``SOLE`` -> (lo, hi).
        tol: ``MU`` and ``SOLE`` -> bracket width of their bisections.

    Raises:
        InvalidInput: If a range is not finite with 0 < lo < hi or a tolerance not > 0.
    """
    for name in (MU, SOLE):
        lo, hi = ranges[name]
        if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 < lo < hi):
            raise InvalidInput(f"ranges[{name!r}]", f"({lo!r}, {hi!r}); need 0 < lo < hi, finite")
        if not (math.isfinite(tol[name]) and tol[name] > 0):
            raise InvalidInput(f"tol[{name!r}]", f"{tol[name]!r}; must be finite and > 0")
    return {
        **walk,
        "task": "sensitivity",
        "ranges": {k: [float(ranges[k][0]), float(ranges[k][1])] for k in (MU, SOLE)},
        "tol": {k: float(tol[k]) for k in (MU, SOLE)},
    }


def threshold_point(params: dict) -> dict:
    """Sweep point function: a walk's nominal feasibility and P, and its four thresholds.

    A planning error (e.g. an unreachable foot target) makes the walk infeasible at every input
    value (thresholds ``inf``, mass 0).

    Args:
        params: A point of :func:`threshold_params`.

    Returns:
        ``feasible``, ``P`` [J/m] (NaN unless feasible), ``failure``, and ``thresholds``:
        :data:`THRESHOLD_INPUTS` -> value (JSON: ``inf`` is written as ``Infinity``).
    """
    from quadruped_dyn.analysis.sweep import describe_failure, evaluate_walk, point_robot
    from quadruped_dyn.energy import cycle_energy

    robot = point_robot(params)
    walk = {**params, "task": "walk"}
    try:
        res = evaluate_walk(walk)
    except QuadrupedDynError as exc:
        never = {STANCE: math.inf, MASS: 0.0, MU: math.inf, SOLE: math.inf}
        return {
            "feasible": False,
            "P": math.nan,
            "failure": f"{type(exc).__name__}: {str(exc).splitlines()[0]}",
            "thresholds": never,
        }
    ranges = {k: (v[0], v[1]) for k, v in params["ranges"].items()}
    feasible = bool(res.summary.feasible)
    return {
        "feasible": feasible,
        "P": cycle_energy(robot, res.trajectory).P if feasible else math.nan,
        "failure": describe_failure(res.summary),
        "thresholds": walk_thresholds(robot, res, ranges, params["tol"]),
    }


def _check_threshold_params(params: dict) -> None:
    """``threshold_point.check_params``: the walk's checks and the ranges'."""
    from quadruped_dyn.analysis.sweep import check_walk_params

    check_walk_params({**params, "task": "walk"})
    threshold_params(
        {},
        ranges={k: tuple(params["ranges"][k]) for k in (MU, SOLE)},
        tol=params["tol"],
    )


threshold_point.check_params = _check_threshold_params  # type: ignore[attr-defined]
