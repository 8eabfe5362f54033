r"""Actuator sizing: the smallest torque limits with which a planned walk is torque-feasible.

For a trajectory (``docs/trajectory-file.md``) and a group of joints, the **scale** of the group is
the smallest factor ``s`` by which the group's torque limits can be multiplied (every joint of the
group by the same factor) so that every sample has torques satisfying eq. (3), the contact
conditions and the torque limits. Per sample it is the linear program in ``(u, s)``

.. math::

    \min s \quad\text{s.t.}\quad Q C u = Q (A\ddot x - g)\ \text{(eq. 3)},\quad G u \le c\
    \text{(contact conditions)},\quad |u_j| \le s\,\bar u_j\ (j \in \text{group}),\quad
    |u_j| \le \bar u_j\ (j \notin \text{group}),

the same rows as the torque QP of :func:`quadruped_dyn.solvers.build_problem` (over ``u`` alone,
the floor wrench an affine function of ``u``), with the QP's cost replaced by ``s``: ``s`` is the
smallest possible largest ratio ``|u_j| / ū_j`` over the group. The walk's scale is the maximum of
the samples' scales, attained at the **binding sample**; the **needed torque** of a joint is
``s ū_j`` [N·m]. ``s < 1``: the group's actuators are stronger than the walk needs; ``s > 1``:
they must be that much stronger. ``s = inf``: some sample is infeasible at every scale (a contact
condition, or another group's limit, binds whatever this group can do).

The LP is solved by HiGHS (``scipy.optimize.linprog``, dual simplex; where it stops on numerical
difficulties, as on one sample of a Collie-2 pace at T = 1 s, S = 9 cm, 100 samples per cycle,
the interior point method) with primal and dual feasibility tolerances of :data:`LP_TOL`; eq. (3)
is passed as orthonormal rows (:meth:`~quadruped_dyn.solvers.TorqueProblem.standard_form`), so
that tolerance is in N·m on the torques and the scale is exact to about ``LP_TOL / min ū``
(relative 1e-9 for Collie-2).

**Groups** (:func:`default_groups`): the joints at one position of every leg chain (hip roll, hip
pitch, knee, ankle, ... as :func:`quadruped_dyn.plots.joint_groups` names them), each scaled with
the other joints' limits as they are; ``"all joints"``, every limit scaled together (the scale is
then the walk's smallest possible max ``|u|/ū``); and ``"hip pitch alone"``, the hip pitch joints
(second joint of each leg chain) with the other joints **unlimited**: the single limit of the
paper's maximum-speed analysis (sec. 5, App. C), the hip pitch torque the walk needs when nothing
else binds. See ``docs/sizing.md``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from quadruped_dyn.contact import ContactSettings
from quadruped_dyn.exceptions import InvalidInput
from quadruped_dyn.robot import Robot
from quadruped_dyn.solvers.base import TorqueProblem, build_problem
from quadruped_dyn.trajectory import Trajectory
from quadruped_dyn.typing import FloatArray

__all__ = [
    "ALL_JOINTS",
    "HIP_PITCH_ALONE",
    "LP_TOL",
    "GroupSizing",
    "JointSet",
    "SizingResult",
    "default_groups",
    "sample_scale",
    "size_actuators",
    "trajectory_problems",
]

ALL_JOINTS = "all joints"
HIP_PITCH_ALONE = "hip pitch alone"
LP_TOL = 1e-10
"""Primal and dual feasibility tolerance of the sizing LP [N·m on the torques, and on s]."""


@dataclass(frozen=True)
class JointSet:
    """A group of joints whose torque limits are scaled together.

    Attributes:
        name: Label (``"hip_pitch"``, ``"all joints"``, ...).
        joints: Actuated joint names.
        others_limited: The other joints keep their limits (True) or are unlimited (False).
    """

    name: str
    joints: tuple[str, ...]
    others_limited: bool = True


@dataclass(frozen=True, eq=False)
class GroupSizing:
    """The sizing of one group over a trajectory.

    Attributes:
        name: The group's label.
        joints: Its joints.
        others_limited: Whether the other joints kept their limits.
        scale: Smallest uniform factor of the group's limits that makes every sample feasible [-]
            (``inf``: none does).
        sample: Index of the binding sample (where ``scale`` is attained; the first infeasible one
            when ``scale`` is ``inf``).
        t: Its time [s].
        joint: The joint of the group with the largest ``|u_j| / ū_j`` at the binding sample's
            optimum ("" when no sample has a finite scale).
        limit: That joint's current limit ``ū_j`` [N·m] (NaN when no sample has a finite scale).
        needed: The torque it needs, ``scale · ū_j`` [N·m] (``inf`` when ``scale`` is).
        scales: Per-sample scales, shape (N,) (``inf`` where infeasible at every scale).
        finite_scale: The largest finite per-sample scale (``scale`` itself when finite; NaN if
            no sample has one): what the other samples need when ``scale`` is ``inf``; ``joint``,
            ``limit`` refer to its sample then.
        reason: Why ``scale`` is ``inf`` ("" otherwise).
    """

    name: str
    joints: tuple[str, ...]
    others_limited: bool
    scale: float
    sample: int
    t: float
    joint: str
    limit: float
    needed: float
    scales: FloatArray
    finite_scale: float
    reason: str = ""


@dataclass(frozen=True, eq=False)
class SizingResult:
    """Actuator sizing of a trajectory, one entry per group.

    Attributes:
        robot: Robot name.
        groups: One :class:`GroupSizing` per group, in the order asked.
        n_samples: Number of samples.
    """

    robot: str
    groups: tuple[GroupSizing, ...]
    n_samples: int

    def group(self, name: str) -> GroupSizing:
        """The sizing of the group called ``name``.

        Raises:
            InvalidInput: If no group has that name.
        """
        for g in self.groups:
            if g.name == name:
                return g
        valid = ", ".join(g.name for g in self.groups)
        raise InvalidInput("group", f"{name!r}; valid: {valid}")

    def describe(self) -> str:
        """The sizing table: group, current limit, needed torque, scale, binding sample and time."""
        head = (
            f"{'group':<16} {'limit [N·m]':>12} {'needed [N·m]':>13} {'scale':>8}  "
            f"{'binding sample (t [s], joint)'}"
        )
        lines = [f"actuator sizing of {self.robot} over {self.n_samples} samples:", head]
        for g in self.groups:
            if math.isinf(g.scale):
                rest = (
                    f"; the others need {g.finite_scale:.4f} ({g.finite_scale * g.limit:.4g} N·m, "
                    f"{g.joint})"
                    if math.isfinite(g.finite_scale)
                    else ""
                )
                limit = f"{g.limit:12.4g}" if math.isfinite(g.limit) else f"{'-':>12}"
                lines.append(
                    f"{g.name:<16} {limit} {'-':>13} {'inf':>8}  {g.sample} "
                    f"(t = {g.t:.4f} s): {g.reason}{rest}"
                )
                continue
            lines.append(
                f"{g.name:<16} {g.limit:12.4g} {g.needed:13.4g} {g.scale:8.4f}  {g.sample} "
                f"(t = {g.t:.4f} s, {g.joint})"
            )
        lines.append(
            "scale: smallest factor of the group's limits making every sample torque-feasible "
            "(< 1: stronger than needed); 'hip pitch alone': other joints unlimited"
        )
        return "\n".join(lines)


class _HasTrajectory(Protocol):
    @property
    def trajectory(self) -> Trajectory: ...


def default_groups(robot: Robot) -> tuple[JointSet, ...]:
    """The joint groups of the sizing table (module docstring).

    One per position of the leg chains (named as :func:`quadruped_dyn.plots.joint_groups`, without
    importing matplotlib), then
    ``"all joints"`` and ``"hip pitch alone"`` (the second joint of each chain, others unlimited).

    Args:
        robot: The robot.
    """
    groups = list(_position_groups(robot))
    groups.append(JointSet(ALL_JOINTS, tuple(robot.actuated_joints)))
    hip_pitch = tuple(chain[1] for chain in robot.leg_joints.values() if len(chain) > 1)
    groups.append(JointSet(HIP_PITCH_ALONE, hip_pitch, others_limited=False))
    return tuple(groups)


def _position_groups(robot: Robot) -> tuple[JointSet, ...]:
    """The j-th joint of every leg chain, then the joints of no leg by ``len(robot.legs)``.

    The rows of :func:`quadruped_dyn.plots.joint_groups` (same names, same joints), built here so
    that sizing does not import matplotlib (1.7 s, measured) through :mod:`quadruped_dyn.plots`.
    """
    chains = [robot.leg_joints[leg] for leg in robot.legs]
    groups = []
    for j in range(max(len(c) for c in chains)):
        names = tuple(c[j] for c in chains if j < len(c))
        suffixes = {n.split("_", 1)[1] if "_" in n else n for n in names}
        groups.append(JointSet(suffixes.pop() if len(suffixes) == 1 else f"joint {j + 1}", names))
    in_legs = {n for c in chains for n in c}
    others = [n for n in robot.actuated_joints if n not in in_legs]
    width = len(robot.legs)
    groups += [
        JointSet("other", tuple(others[i : i + width])) for i in range(0, len(others), width)
    ]
    return tuple(groups)


def trajectory_problems(
    robot: Robot, trajectory: Trajectory, *, settings: ContactSettings | None = None
) -> list[TorqueProblem]:
    """The torque problem of every sample of a trajectory, as the planner's QP sets it up.

    Args:
        robot: The robot of the trajectory.
        trajectory: The trajectory (its ``meta`` gives μ, facets, sole, contact model, coriolis).
        settings: Contact settings; default from the trajectory's meta, torque limits enforced.

    Raises:
        InvalidInput: If the trajectory's shapes do not fit the robot.
    """
    from quadruped_dyn.dynamics import compute_terms
    from quadruped_dyn.projection import compute_projection

    tr, meta = trajectory, trajectory.meta
    if tr.q.shape[1] != robot.nq or tr.v.shape[1] != robot.nv:
        raise InvalidInput(
            "trajectory",
            f"q, v have {tr.q.shape[1]}, {tr.v.shape[1]} columns; robot {robot.name} has "
            f"nq = {robot.nq}, nv = {robot.nv}",
        )
    if settings is None:
        settings = ContactSettings(
            mu=meta.mu,
            friction_facets=meta.friction_facets,
            sole=(float(meta.sole[0]), float(meta.sole[1])) if meta.sole is not None else None,
        )
    legs = np.array(robot.legs)
    problems = []
    for i in range(tr.n_samples):
        terms = compute_terms(
            robot,
            tr.q[i],
            tr.v[i],
            stance=tuple(legs[tr.contact[i]]),
            contact_model=meta.contact_model,
            coriolis=meta.coriolis,
        )
        problems.append(build_problem(robot, compute_projection(terms), tr.a[i], settings=settings))
    return problems


def sample_scale(
    problem: TorqueProblem, group: Sequence[int], *, others_limited: bool = True
) -> tuple[float, FloatArray | None]:
    """The smallest scale of one group's limits at one sample: the LP of the module docstring.

    Args:
        problem: The sample's torque problem (:func:`trajectory_problems`).
        group: Indices of the group's joints in the actuated-joint order.
        others_limited: Keep the other joints' limits (True) or drop them (False).

    Returns:
        ``(s, u)``: the scale [-] and the torques [N·m] (k,) attaining it; ``(inf, None)`` if no
        scale makes the sample feasible.

    Raises:
        InvalidInput: If the group is empty or a joint of it has no finite positive limit.
        RuntimeError: If HiGHS fails for another reason than infeasibility (a bug).
    """
    from scipy.optimize import linprog

    idx = np.asarray(sorted(set(int(j) for j in group)), dtype=int)
    limits = problem.robot.torque_limits
    k = problem.robot.k
    if idx.size == 0:
        raise InvalidInput("group", "no joints; give at least one actuated joint")
    lim = limits[idx]
    if not np.all(np.isfinite(lim) & (lim > 0)):
        raise InvalidInput("group", f"joint limits {lim.tolist()}; need finite limits > 0")
    form = problem.standard_form(orthonormal=True)
    n_g = idx.size
    sel = np.zeros((n_g, k))
    sel[np.arange(n_g), idx] = 1.0
    # |u_j| <= s ū_j as two rows each: u_j - ū_j s <= 0, -u_j - ū_j s <= 0
    A_ub = np.vstack(
        [
            np.hstack([form.G, np.zeros((form.G.shape[0], 1))]),
            np.hstack([sel, -lim[:, None]]),
            np.hstack([-sel, -lim[:, None]]),
        ]
    )
    b_ub = np.concatenate([form.h, np.zeros(2 * n_g)])
    A_eq = np.hstack([form.A, np.zeros((form.A.shape[0], 1))])
    bounds: list[tuple[float | None, float | None]] = []
    in_group = set(idx.tolist())
    for j in range(k):
        if j in in_group or not others_limited:
            bounds.append((None, None))
        else:
            lo, hi = float(form.lb[j]), float(form.ub[j])
            bounds.append((lo if math.isfinite(lo) else None, hi if math.isfinite(hi) else None))
    bounds.append((0.0, None))
    cost = np.zeros(k + 1)
    cost[-1] = 1.0
    options: dict[str, Any] = {
        "primal_feasibility_tolerance": LP_TOL,
        "dual_feasibility_tolerance": LP_TOL,
    }
    lp = {
        "A_ub": A_ub,
        "b_ub": b_ub,
        "A_eq": A_eq if A_eq.shape[0] else None,
        "b_eq": form.b if A_eq.shape[0] else None,
        "bounds": bounds,
        "options": options,
    }
    res = linprog(cost, method="highs-ds", **lp)
    if res.status == 4:  # numerical difficulties of the dual simplex: the interior point method
        res = linprog(cost, method="highs-ipm", **lp)
    if res.status == 2:
        return math.inf, None
    if res.status != 0:
        raise RuntimeError(f"HiGHS failed on the sizing LP: {res.message}")
    x = np.asarray(res.x, dtype=float)
    return float(x[-1]), x[:k]


def size_actuators(
    robot: Robot,
    walk: Trajectory | _HasTrajectory,
    *,
    groups: Sequence[JointSet] | None = None,
    settings: ContactSettings | None = None,
    progress: bool = False,
    prune: bool = False,
) -> SizingResult:
    """Actuator sizing of a planned walk: per group, the smallest uniform scale of its limits.

    With ``prune``, the walk's own torques (``trajectory.u``) bound each sample's scale from
    above: a sample whose torques are within every limit and whose ratio
    ``max |u_j|/ū_j`` over the group is below the largest scale found so far cannot be the
    binding sample, and its LP is skipped (samples are taken by decreasing bound). The walk's
    scale, binding sample, joint and needed torque are the same as without pruning (the bound is
    a feasible point of the LP); ``scales`` then holds that upper bound for the skipped samples.

    Args:
        robot: The robot of the walk.
        walk: The trajectory, or anything with a ``trajectory`` (a ``planners.wholebody``
            ``WalkResult``).
        groups: The groups; default :func:`default_groups`.
        settings: Contact settings; default from the trajectory's meta.
        progress: Show a progress bar over the samples.
        prune: Skip the samples that cannot bind (above); exact for the walk's scale.

    Returns:
        One :class:`GroupSizing` per group (module docstring).

    Raises:
        InvalidInput: An unknown joint in a group, an empty group, a trajectory that does not fit
            the robot, or one without samples.
    """
    traj = walk if isinstance(walk, Trajectory) else walk.trajectory
    if traj.n_samples == 0:
        raise InvalidInput("trajectory", "no samples; size a trajectory with at least one")
    sets = tuple(default_groups(robot) if groups is None else groups)
    joints = list(robot.actuated_joints)
    index = []
    for g in sets:
        bad = [j for j in g.joints if j not in joints]
        if bad or not g.joints:
            raise InvalidInput(
                "groups", f"{g.name}: joints {bad or '(none)'}; valid: actuated joints {joints}"
            )
        index.append([joints.index(j) for j in g.joints])
    problems = trajectory_problems(robot, traj, settings=settings)
    N = len(problems)
    scales = np.zeros((len(sets), N))
    optima: list[list[FloatArray | None]] = [[None] * N for _ in sets]
    samples: Any = range(N)
    if progress:
        from tqdm.auto import tqdm

        samples = tqdm(samples, desc="sizing", unit="sample")
    if prune:
        for n, g in enumerate(sets):
            _pruned_scales(problems, traj.u, index[n], g.others_limited, scales[n], optima[n])
        samples = ()
    for i in samples:
        for n, g in enumerate(sets):
            s, u = sample_scale(problems[i], index[n], others_limited=g.others_limited)
            scales[n, i] = s
            optima[n][i] = u
    sized = tuple(
        _group_sizing(g, scales[n], optima[n], index[n], joints, robot.torque_limits, traj.t)
        for n, g in enumerate(sets)
    )
    return SizingResult(robot=robot.name, groups=sized, n_samples=N)


PRUNE_MARGIN = 1e-6
"""Relative margin of the pruning bound of :func:`size_actuators` (the walk's torques satisfy its
limits and contact rows to the QP's tolerance, not exactly)."""


def _pruned_scales(
    problems: Sequence[TorqueProblem],
    u: FloatArray,
    group: list[int],
    others_limited: bool,
    row: FloatArray,
    optima: list[FloatArray | None],
) -> None:
    """Fill ``row`` (N,) and ``optima`` for one group, skipping the samples that cannot bind."""
    limits = problems[0].robot.torque_limits
    idx = np.asarray(group)
    with np.errstate(invalid="ignore"):
        within = np.all(np.abs(u) <= limits + PRUNE_MARGIN * limits, axis=1)
        bound = np.where(within, np.max(np.abs(u[:, idx]) / limits[idx], axis=1), np.inf)
    best = -math.inf
    for i in np.argsort(-bound, kind="stable").tolist():
        if bound[i] * (1.0 + PRUNE_MARGIN) < best:
            row[i] = bound[i]  # the samples left have smaller bounds: none can bind
            continue
        s, x = sample_scale(problems[i], group, others_limited=others_limited)
        row[i], optima[i] = s, x
        if math.isfinite(s):
            best = max(best, s)


def _group_sizing(
    g: JointSet,
    row: FloatArray,
    optima: list[FloatArray | None],
    index: list[int],
    joints: Sequence[str],
    limits: FloatArray,
    t: FloatArray,
) -> GroupSizing:
    """One group's result from its per-sample scales ``row`` (N,) and optimal torques."""
    N = row.size
    finite = np.flatnonzero(np.isfinite(row))
    joint, limit, finite_scale = "", math.nan, math.nan
    i = 0
    if finite.size:
        i = int(finite[np.argmax(row[finite])])
        u = optima[i]
        assert u is not None  # a finite scale has its optimum
        idx = np.asarray(index)
        j = int(idx[np.argmax(np.abs(u[idx]) / limits[idx])])
        joint, limit, finite_scale = joints[j], float(limits[j]), float(row[i])
    reason = ""
    if finite.size < N:
        i = int(np.flatnonzero(~np.isfinite(row))[0])
        what = "the contact conditions" + (
            " and the other joints' limits"
            if g.others_limited and len(g.joints) < len(joints)
            else ""
        )
        reason = (
            f"{N - finite.size} of {N} samples have no torques within {what} at any scale "
            "of this group"
        )
    scale = finite_scale if finite.size == N else math.inf
    return GroupSizing(
        name=g.name,
        joints=g.joints,
        others_limited=g.others_limited,
        scale=scale,
        sample=i,
        t=float(t[i]),
        joint=joint,
        limit=limit,
        needed=math.inf if math.isinf(scale) else scale * limit,
        scales=row.copy(),
        finite_scale=finite_scale,
        reason=reason,
    )
