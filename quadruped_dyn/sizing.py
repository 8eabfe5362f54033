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
(relative 1e-9 for Collie-2). :func:`size_actuators` screens a group's samples with
:func:`fast_scale` (the same LP on one reused ``highspy`` model, warm-started from the last
sample's basis) and decides the binding candidates and the infeasible samples by
:func:`sample_scale` (:func:`pruned_scales`), so its scale, binding sample and joint are those of
:func:`sample_scale` on every sample.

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
import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from quadruped_dyn.contact import ContactSettings
from quadruped_dyn.exceptions import InvalidInput
from quadruped_dyn.robot import Robot, joint_rows
from quadruped_dyn.solvers.base import TorqueProblem, build_problem
from quadruped_dyn.trajectory import Trajectory
from quadruped_dyn.typing import FloatArray

__all__ = [
    "ALL_JOINTS",
    "HIP_PITCH_ALONE",
    "LP_TOL",
    "SCREEN_MARGIN",
    "TIE_RTOL",
    "GroupSizing",
    "JointSet",
    "OnDemand",
    "SizingResult",
    "default_groups",
    "fast_scale",
    "pruned_scales",
    "sample_problems",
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
            when ``scale`` is ``inf``). Samples within :data:`TIE_RTOL` of the largest scale are
            tied and the first is taken, ``scale`` being its own (a symmetric gait's legs bind
            alike, half a period apart, and round-off alone told them apart).
        t: Its time [s].
        joint: The joint of the group with the largest ``|u_j| / ū_j`` at the binding sample's
            optimum, the first of the group's order among those within :data:`TIE_RTOL` of it
            ("" when no sample has a finite scale).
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
    """The rows of :func:`quadruped_dyn.robot.joint_rows` as joint sets (padding dropped)."""
    return tuple(JointSet(name, tuple(n for n in names if n)) for name, names in joint_rows(robot))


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
    return list(sample_problems(robot, trajectory, settings=settings))


class OnDemand(Sequence[TorqueProblem]):
    """A sequence of N torque problems, each built on first use (``build(i)``) and then kept.

    For callers that need only some samples' problems (pruned LPs never index the others).
    """

    def __init__(self, build: Callable[[int], TorqueProblem], n: int):
        self._build = build
        self._items: list[TorqueProblem | None] = [None] * n

    def __len__(self) -> int:
        return len(self._items)

    def __getitem__(self, i: int) -> TorqueProblem:  # type: ignore[override]  # no slices
        if not -len(self._items) <= i < len(self._items):
            raise IndexError(i)
        p = self._items[i]
        if p is None:
            p = self._items[i] = self._build(i % len(self._items))
        return p


def sample_problems(
    robot: Robot, trajectory: Trajectory, *, settings: ContactSettings | None = None
) -> OnDemand:
    """:func:`trajectory_problems` as an :class:`OnDemand` sequence: each built when indexed.

    Args:
        robot: The robot of the trajectory.
        trajectory: The trajectory.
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

    def build(i: int) -> TorqueProblem:
        terms = compute_terms(
            robot,
            tr.q[i],
            tr.v[i],
            stance=tuple(legs[tr.contact[i]]),
            contact_model=meta.contact_model,
            coriolis=meta.coriolis,
        )
        return build_problem(robot, compute_projection(terms), tr.a[i], settings=settings)

    return OnDemand(build, tr.n_samples)


@dataclass(frozen=True, eq=False)
class _ScaleLP:
    """The sizing LP of one sample in ``linprog``'s form, variables ``(u, s)``, shape (k + 1,)."""

    A_ub: FloatArray
    b_ub: FloatArray
    A_eq: FloatArray
    b_eq: FloatArray
    bounds: FloatArray  # (k + 1, 2), ±inf where unbounded


Rows = tuple[FloatArray, FloatArray]
"""Contact rows ``(G, c)`` on u (``G u <= c``), shapes (r, k) and (r,), replacing a problem's."""


def _scale_lp(
    problem: TorqueProblem, group: Sequence[int], others_limited: bool, rows: Rows | None = None
) -> _ScaleLP:
    """The LP of :func:`sample_scale` (module docstring); validates the group."""
    idx = np.asarray(sorted(set(int(j) for j in group)), dtype=int)
    limits = problem.robot.torque_limits
    k = problem.robot.k
    if idx.size == 0:
        raise InvalidInput("group", "no joints; give at least one actuated joint")
    lim = limits[idx]
    if not np.all(np.isfinite(lim) & (lim > 0)):
        raise InvalidInput("group", f"joint limits {lim.tolist()}; need finite limits > 0")
    form = problem.standard_form(orthonormal=True)
    G, h = (form.G, form.h) if rows is None else rows
    n_g, r = idx.size, G.shape[0]
    # |u_j| <= s ū_j as two rows each: u_j - ū_j s <= 0, -u_j - ū_j s <= 0
    A_ub = np.zeros((r + 2 * n_g, k + 1))
    A_ub[:r, :k] = G
    A_ub[r + np.arange(n_g), idx] = 1.0
    A_ub[r + n_g + np.arange(n_g), idx] = -1.0
    A_ub[r:, k] = -np.concatenate([lim, lim])
    bounds = np.empty((k + 1, 2))
    bounds[:k, 0], bounds[:k, 1] = (form.lb, form.ub) if others_limited else (-np.inf, np.inf)
    bounds[idx] = (-np.inf, np.inf)
    bounds[k] = (0.0, np.inf)
    return _ScaleLP(
        A_ub=A_ub,
        b_ub=np.concatenate([h, np.zeros(2 * n_g)]),
        A_eq=np.hstack([form.A, np.zeros((form.A.shape[0], 1))]),
        b_eq=form.b,
        bounds=bounds,
    )


def _linprog(cost: FloatArray, lp: dict[str, Any], presolve: bool = True) -> Any:
    """HiGHS on ``lp`` (``linprog`` keywords): dual simplex, else interior point.

    The interior point method where the dual simplex stops on numerical difficulties (status 4).
    """
    from scipy.optimize import linprog

    lp = {
        **lp,
        "options": {
            "primal_feasibility_tolerance": LP_TOL,
            "dual_feasibility_tolerance": LP_TOL,
            "presolve": presolve,
        },
    }
    res = linprog(cost, method="highs-ds", **lp)
    if res.status == 4:
        res = linprog(cost, method="highs-ipm", **lp)
    return res


def sample_scale(
    problem: TorqueProblem,
    group: Sequence[int],
    *,
    others_limited: bool = True,
    rows: Rows | None = None,
) -> tuple[float, FloatArray | None]:
    """The smallest scale of one group's limits at one sample: the LP of the module docstring.

    Args:
        problem: The sample's torque problem (:func:`trajectory_problems`).
        group: Indices of the group's joints in the actuated-joint order.
        others_limited: Keep the other joints' limits (True) or drop them (False).
        rows: Contact rows ``(G, c)`` replacing the problem's (other contact settings on the
            same sample, :data:`Rows`); None: the problem's.

    Returns:
        ``(s, u)``: the scale [-] and the torques [N·m] (k,) attaining it; ``(inf, None)`` if no
        scale makes the sample feasible.

    Raises:
        InvalidInput: If the group is empty or a joint of it has no finite positive limit.
        RuntimeError: If HiGHS fails for another reason than infeasibility (a bug).
    """
    lp = _scale_lp(problem, group, others_limited, rows)
    k = problem.robot.k
    cost = np.zeros(k + 1)
    cost[-1] = 1.0
    eq = lp.A_eq.shape[0] > 0
    res = _linprog(
        cost,
        {
            "A_ub": lp.A_ub,
            "b_ub": lp.b_ub,
            "A_eq": lp.A_eq if eq else None,
            "b_eq": lp.b_eq if eq else None,
            "bounds": [
                (lo if math.isfinite(lo) else None, hi if math.isfinite(hi) else None)
                for lo, hi in lp.bounds.tolist()
            ],
        },
    )
    if res.status == 2:
        return math.inf, None
    if res.status != 0:
        raise RuntimeError(f"HiGHS failed on the sizing LP: {res.message}")
    x = np.asarray(res.x, dtype=float)
    return float(x[-1]), x[:k]


SCREEN_MARGIN = 1e-7
"""Relative margin of the screening by :func:`fast_scale`: where its value decides something
within this margin (the largest scale of a walk, a scale against a feasibility limit), the
sample's :func:`sample_scale` decides instead. The two agree to HiGHS' absolute tolerance
:data:`LP_TOL` (at most 4e-13 on Collie-2 walks' scales, measured; the margin is 1e5 times
that)."""


class _FastLP:
    """One HiGHS instance (``highspy``) solving sizing LPs one after the other.

    The model is passed whole (no presolve, dual simplex, :data:`LP_TOL`) and started from the
    optimal basis of the last LP of the same shape: consecutive samples of a walk have nearly the
    same LP, so the simplex takes a few iterations instead of tens. The basis changes the path,
    not the optimum.
    """

    def __init__(self) -> None:
        import highspy

        self._hs = highspy
        self._h = highspy.Highs()  # type: ignore[no-untyped-call]
        for name, value in (
            ("output_flag", False),
            ("presolve", "off"),
            ("simplex_strategy", 1),  # dual simplex, as ``linprog(method="highs-ds")``
            ("primal_feasibility_tolerance", LP_TOL),
            ("dual_feasibility_tolerance", LP_TOL),
        ):
            self._h.setOptionValue(name, value)
        self._basis: dict[Any, Any] = {}

    def scale(self, lp: _ScaleLP, kind: Any = None) -> float:
        """The LP's optimal ``s``; ``inf`` if infeasible; NaN if HiGHS stops short of either.

        ``kind`` (hashable) tells LPs of the same structure apart (group, stance): the basis is
        carried between LPs of the same kind and shape.
        """
        hs, h = self._hs, self._h
        inf = hs.kHighsInf
        A = np.vstack([lp.A_ub, lp.A_eq])
        m, n = A.shape
        col, row = np.nonzero(A.T)  # column-wise, rows ascending within a column
        cost = np.zeros(n)
        cost[-1] = 1.0
        start = np.zeros(n + 1, dtype=np.int32)
        np.cumsum(np.bincount(col, minlength=n), out=start[1:])
        h.passModel(  # the arrays as buffers (a HighsLp's fields copy them element by element)
            n,
            m,
            row.size,
            int(hs.MatrixFormat.kColwise),
            int(hs.ObjSense.kMinimize),
            0.0,
            cost,
            np.maximum(lp.bounds[:, 0], -inf),  # ±inf as HiGHS' infinity
            np.minimum(lp.bounds[:, 1], inf),
            np.concatenate([np.full(lp.A_ub.shape[0], -inf), lp.b_eq]),
            np.concatenate([lp.b_ub, lp.b_eq]),
            start[:n],
            row.astype(np.int32),
            A[row, col],
            np.zeros(n, dtype=np.int32),  # every column continuous
        )
        key = (m, n, kind)
        basis = self._basis.get(key)
        if basis is not None:
            h.setBasis(basis)
        h.run()
        status = h.getModelStatus()
        if status == hs.HighsModelStatus.kInfeasible:
            return math.inf
        if status != hs.HighsModelStatus.kOptimal:
            self._basis.pop(key, None)
            return math.nan
        self._basis[key] = h.getBasis()
        return float(h.getSolution().col_value[n - 1])


_FAST = threading.local()
"""This thread's :class:`_FastLP` (``_FAST.lp``): a HiGHS instance is not shared between threads."""


def fast_scale(
    problem: TorqueProblem,
    group: Sequence[int],
    *,
    others_limited: bool = True,
    rows: Rows | None = None,
) -> float:
    """:func:`sample_scale`'s value by a reused HiGHS model (:class:`_FastLP`), 5-10x faster.

    The same LP and tolerances; the value agrees with :func:`sample_scale`'s to :data:`LP_TOL`
    (callers decide anything within :data:`SCREEN_MARGIN` by :func:`sample_scale`). One model
    per thread; its warm start makes the value depend on the LPs the thread solved before, at
    the level of :data:`LP_TOL` (1e-13 measured), never the verdicts that callers take from it.

    Args:
        problem: The sample's torque problem.
        group: Indices of the group's joints (actuated order), non-empty.
        others_limited: Keep the other joints' limits (True) or drop them (False).
        rows: Contact rows replacing the problem's (:data:`Rows`), or None.

    Returns:
        The scale [-]; ``inf`` if no scale makes the sample feasible; NaN if HiGHS stops on
        numerical difficulties (the caller then asks :func:`sample_scale`).

    Raises:
        InvalidInput: If the group is empty or a joint of it has no finite positive limit.
    """
    fast = getattr(_FAST, "lp", None)
    if fast is None:
        fast = _FAST.lp = _FastLP()
    kind = (tuple(group), others_limited, problem.projection.terms.stance)
    return fast.scale(_scale_lp(problem, group, others_limited, rows), kind)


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
    The samples' LPs are screened by :func:`fast_scale` (:func:`pruned_scales`), the binding
    candidates solved again by :func:`sample_scale`: ``scales`` agree with the single LPs to
    HiGHS' tolerance (about 1e-10 relative), the scale, binding sample, joint and needed torque
    exactly.

    Args:
        robot: The robot of the walk.
        walk: The trajectory, or anything with a ``trajectory`` (a ``planners.wholebody``
            ``WalkResult``).
        groups: The groups; default :func:`default_groups`.
        settings: Contact settings; default from the trajectory's meta.
        progress: Show a progress bar over the groups.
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
    problems = sample_problems(robot, traj, settings=settings)  # pruned samples: never built
    N = len(problems)
    scales = np.zeros((len(sets), N))
    optima: list[list[FloatArray | None]] = [[] for _ in sets]
    with np.errstate(invalid="ignore"):
        lim = robot.torque_limits
        within = np.all(np.abs(traj.u) <= lim + PRUNE_MARGIN * lim, axis=1)
    todo: Any = list(enumerate(sets))
    if progress:
        from tqdm.auto import tqdm

        todo = tqdm(todo, desc="sizing", unit="group")
    for n, g in todo:
        with np.errstate(invalid="ignore"):
            ratio = np.max(np.abs(traj.u[:, index[n]]) / robot.torque_limits[index[n]], axis=1)
        bound = np.where(within, ratio, np.inf)
        scales[n], optima[n] = pruned_scales(
            problems, bound, [index[n]] * N, g.others_limited, prune=prune
        )
    sized = tuple(
        _group_sizing(g, scales[n], optima[n], index[n], joints, robot.torque_limits, traj.t)
        for n, g in enumerate(sets)
    )
    return SizingResult(robot=robot.name, groups=sized, n_samples=N)


TIE_RTOL = 1e-9
"""Relative difference under which two samples' scales (or two joints' ``|u_j| / ū_j``) are a tie
for the binding sample and joint of :class:`GroupSizing` (the LPs are solved to about 1e-10)."""

PRUNE_MARGIN = 1e-6
"""Relative margin of the pruning bound of :func:`size_actuators` (the walk's torques satisfy its
limits and contact rows to the QP's tolerance, not exactly)."""


def pruned_scales(
    problems: Sequence[TorqueProblem],
    bound: FloatArray,
    groups: Sequence[Sequence[int]],
    others_limited: bool,
    *,
    prune: bool = True,
    stop_at_inf: bool = False,
) -> tuple[FloatArray, list[FloatArray | None]]:
    """Per-sample scales of a group, skipping the samples that cannot bind.

    ``bound[i]`` is an upper bound of sample i's scale (``inf``: none known), a feasible point
    where finite. The samples are taken by decreasing bound; one whose bound is below the largest
    scale found (by :data:`PRUNE_MARGIN`) cannot bind and keeps its bound, and so do all after
    it. The others are solved by :func:`fast_scale` (where HiGHS stops short, by
    :func:`sample_scale`), and at the end those within :data:`SCREEN_MARGIN` of the largest scale
    found by :func:`sample_scale` again: the largest scale, its sample (the first where tied)
    and its torques are those of :func:`sample_scale` on every sample; the infeasible samples
    are those of the same LP (tests: the same as :func:`sample_scale`'s).

    Args:
        problems: The samples' torque problems, N >= 1.
        bound: Upper bounds of the scales [-], shape (N,).
        groups: Per sample, the indices of its group's joints (actuated order), each non-empty.
        others_limited: Keep the other joints' limits (True) or drop them (False).
        prune: Skip the samples that cannot bind (False: every sample is solved).
        stop_at_inf: Return at the first sample infeasible at every scale (the largest scale is
            then ``inf``; the samples not solved keep their bounds).

    Returns:
        ``(scales, optima)``: shape (N,) (the bound where skipped, ``inf`` where infeasible) and
        per sample the torques [N·m] (k,) of its optimum (None where skipped, infeasible, or
        solved only by :func:`fast_scale`).
    """
    N = len(problems)
    row = np.asarray(bound, dtype=float).copy()
    if not prune:
        bound = np.full(N, math.inf)  # no sample skipped
    optima: list[FloatArray | None] = [None] * N
    best = -math.inf
    screened = []
    for i in np.argsort(-row, kind="stable").tolist():
        if bound[i] * (1.0 + PRUNE_MARGIN) < best:
            break  # the samples left have smaller bounds: none can bind
        s = fast_scale(problems[i], groups[i], others_limited=others_limited)
        if math.isnan(s):  # HiGHS stopped short: the reference decides
            s, optima[i] = sample_scale(problems[i], groups[i], others_limited=others_limited)
        row[i] = s
        if math.isinf(s):
            if stop_at_inf:
                return row, optima
            continue
        best = max(best, s)
        if optima[i] is None:
            screened.append(i)
    for i in screened:
        if row[i] >= best * (1.0 - SCREEN_MARGIN):
            row[i], optima[i] = sample_scale(problems[i], groups[i], others_limited=others_limited)
    return row, optima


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
        top = float(np.max(row[finite]))
        i = int(finite[np.flatnonzero(row[finite] >= top * (1.0 - TIE_RTOL))[0]])
        u = optima[i]
        assert u is not None  # a scale within the tie tolerance of the largest has its optimum
        idx = np.asarray(index)
        ratio = np.abs(u[idx]) / limits[idx]
        j = int(idx[np.flatnonzero(ratio >= float(np.max(ratio)) * (1.0 - TIE_RTOL))[0]])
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
