r"""Static stability margin of a planned walk: the stability criterion of a static walk (sec. 1).

A walk is **static** when the ground projection of the centre of gravity stays inside the polygon
formed by the supporting legs (sec. 1 a). Here:

* **Centre of mass**: the whole robot's, from Pinocchio at every sample of the walk that
  :func:`planners.wholebody.plan_walk` plans (swinging legs included), projected on the floor.
* **Support polygon**: the convex hull of the stance feet's contact areas: the sole rectangles
  (``robot.sole``, half lengths :math:`h_x, h_y` along each foot frame's x and y; the planner keeps
  the soles level) or, for point feet (no sole), the foot points.
* **Margin** at an instant: the signed distance from the projected centre of mass to the polygon's
  boundary, positive inside (the distance to the nearest edge), negative outside (minus the
  distance to the polygon). The margin of the walk is its minimum over one cycle.

**Sampling.** The support changes at touch-downs and lift-offs, and just before a change the old
support still holds (it is where the margin of a crawl is smallest: the centre of mass is then
closest to the diagonal about which the robot would tip). Every sample is therefore evaluated with
its own support and, where the support differs, with the support of the sample before it, on the
same configuration: the planned motion is continuous, so this is the exact limit from the left when
the change falls on the sample (all changes of the default crawl, :math:`\alpha = 0.75`, with a
multiple of 4 samples per cycle). Between samples the margin changes no faster than the centre of
mass moves horizontally, so the true minimum is within the **resolution**
:math:`\max_k |\dot c_{xy}(t_k)|\,T/N` (the largest sampled speed) of the sampled one. A walk is
called statically stable when its margin exceeds that resolution.

**Period.** The planned configurations are functions of the phase :math:`t/T` alone (the base
moves by :math:`S/\alpha` per period, the swing cubics run in normalised time), so the margin does
not depend on the period: a static walk is stable at every period or at none. It is computed at
:math:`T = 1` s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from quadruped_dyn.exceptions import InvalidInput
from quadruped_dyn.robot import Robot

if TYPE_CHECKING:
    from planners.wholebody import WalkPlan

__all__ = [
    "StaticMargin",
    "plan_margin",
    "polygon_margin",
    "static_margin",
    "support_points",
    "support_polygon",
]

_PERIOD = 1.0  # [s] the margin does not depend on it (module docstring)
# [m] margins closer than this are one value: the crawl's mirror-image instants (left and right
# halves of the cycle) agree to ~1e-17 m, and the last bits must not pick the phase and support
_TIE = 1e-12


@dataclass(frozen=True)
class StaticMargin:
    r"""The static stability margin of one planned walk over a cycle.

    Attributes:
        gait: Gait name.
        stride: Stride S relative to the body [m].
        duty_factor: Duty factor :math:`\alpha`.
        margin: Smallest signed distance over the cycle from the centre of mass's ground
            projection to the support polygon's boundary [m], positive inside.
        resolution: Bound on how far the true minimum may lie below ``margin`` between samples
            [m] (module docstring).
        phase: Phase (fraction of the period, in ``[0, 1)``) of the sample where the minimum is.
        support: Legs of the support polygon at that sample.
        samples: Samples per cycle.
    """

    gait: str
    stride: float
    duty_factor: float
    margin: float
    resolution: float
    phase: float
    support: tuple[str, ...]
    samples: int

    @property
    def stable(self) -> bool:
        """Whether the walk is statically stable: ``margin > resolution``."""
        return self.margin > self.resolution


def support_polygon(points: ArrayLike) -> NDArray[np.float64]:
    """Convex hull of points in the floor plane (Andrew's monotone chain).

    Args:
        points: Points [m], shape (K, 2) (world x, y), K >= 1.

    Returns:
        The hull's vertices counter-clockwise, shape (H, 2), without repeated or collinear
        vertices (H = 1 or 2 for coincident or collinear points).

    Raises:
        InvalidInput: If ``points`` is not a finite array of shape (K, 2) with K >= 1.
    """
    pts = np.asarray(points, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) == 0 or not np.all(np.isfinite(pts)):
        raise InvalidInput("points", f"must be finite with shape (K, 2), K >= 1; got {pts.shape}")
    return _hull(pts)


def _hull(pts: np.ndarray) -> NDArray[np.float64]:
    """:func:`support_polygon` of checked points, shape (K, 2)."""
    uniq = sorted(set(map(tuple, pts.tolist())))
    if len(uniq) <= 2:
        return np.array(uniq)
    chain: list[tuple[float, float]] = []  # the lower hull, then the upper one
    for half in (uniq, uniq[::-1]):
        start = len(chain)
        for p in half:
            # pop while the last two vertices and p do not turn counter-clockwise
            while len(chain) >= start + 2:
                (ox, oy), (ax, ay) = chain[-2], chain[-1]
                if (ax - ox) * (p[1] - oy) - (ay - oy) * (p[0] - ox) > 0.0:
                    break
                chain.pop()
            chain.append(p)
        chain.pop()  # each half's last vertex is the other half's first
    return np.array(chain)


def polygon_margin(point: ArrayLike, vertices: ArrayLike) -> float:
    """Signed distance from a point to the boundary of a convex polygon, positive inside [m].

    Args:
        point: The point [m], shape (2,).
        vertices: The polygon's vertices counter-clockwise [m], shape (H, 2) (as
            :func:`support_polygon` returns them); H < 3 is a degenerate polygon (a point or a
            segment), outside which every point lies.

    Returns:
        Inside: the distance to the nearest edge (> 0). Outside or on the boundary: minus the
        distance to the polygon (<= 0).

    Raises:
        InvalidInput: If the shapes are wrong or a value is not finite.
    """
    p = np.asarray(point, dtype=float)
    v = np.asarray(vertices, dtype=float)
    if p.shape != (2,) or v.ndim != 2 or v.shape[1] != 2 or len(v) == 0:
        raise InvalidInput("point, vertices", f"shapes {p.shape}, {v.shape}; need (2,), (H, 2)")
    if not (np.all(np.isfinite(p)) and np.all(np.isfinite(v))):
        raise InvalidInput("point, vertices", "must be finite")
    return _signed_distance(p, v)


def _signed_distance(p: np.ndarray, v: np.ndarray) -> float:
    """:func:`polygon_margin` of a checked point (2,) and polygon (H, 2), all edges at once."""
    d = v[np.arange(1, len(v) + 1) % len(v)] - v  # edge i: v[i] to v[i + 1], cyclic
    r = p - v
    length2 = d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1]
    if len(v) >= 3:  # inside: the distance to the nearest edge's line
        inside = float(np.min((d[:, 0] * r[:, 1] - d[:, 1] * r[:, 0]) / np.sqrt(length2)))
        if inside > 0.0:
            return inside
    # outside or on the boundary: minus the distance to the nearest point of an edge
    along = np.divide(
        r[:, 0] * d[:, 0] + r[:, 1] * d[:, 1],
        length2,
        out=np.zeros(len(v)),
        where=length2 > 0.0,
    )
    gap = r - np.clip(along, 0.0, 1.0)[:, None] * d
    return -float(np.sqrt(np.min(gap[:, 0] * gap[:, 0] + gap[:, 1] * gap[:, 1])))


def support_points(robot: Robot, data: pin.Data, stance: ArrayLike) -> NDArray[np.float64]:
    """Floor-plane points of the stance feet's contact areas: sole corners, or the feet.

    Args:
        robot: The robot; ``robot.sole`` (hx, hy) gives the sole rectangles, None point feet.
        data: Pinocchio data with the frame placements of the configuration (world frame).
        stance: Stance flags, shape (L,), robot leg order.

    Returns:
        World x, y [m] of the four corners of every stance sole (or of every stance foot),
        shape (K, 2).
    """
    return _foot_points(robot, data)[np.asarray(stance, dtype=bool)].reshape(-1, 2)


def _foot_points(robot: Robot, data: pin.Data) -> NDArray[np.float64]:
    """World x, y [m] of every foot's contact points, shape (L, C, 2).

    C = 4 sole corners (x, y signs --, -+, +-, ++, the order of :func:`support_points`) or C = 1
    foot point; ``data`` holds the frame placements of the configuration.
    """
    feet = [data.oMf[fid] for fid in robot.foot_frame_ids]
    origin = np.array([M.translation[:2] for M in feet])[:, None, :]
    if robot.sole is None:
        return origin
    hx, hy = robot.sole
    corners = np.array([[-hx, -hy], [-hx, hy], [hx, -hy], [hx, hy]])
    # the corner (cx, cy, 0) of the foot frame: the x, y rows of the first two rotation columns
    axes = np.array([M.rotation[:2, :2] for M in feet])
    return origin + np.einsum("lij,cj->lci", axes, corners)


def static_margin(
    robot: Robot,
    stride: float,
    *,
    gait: str = "crawl",
    duty_factor: float | None = None,
    samples_per_cycle: int = 96,
    swing_height: float = 0.03,
    hip_height: float | None = None,
) -> StaticMargin:
    r"""The static stability margin of the walk the planner plans (module docstring).

    Args:
        robot: The robot (one the planners can walk).
        stride: Stride S relative to the body [m], >= 0.
        gait: A registered gait name (default the static ``crawl``).
        duty_factor: :math:`\alpha`; default the gait's.
        samples_per_cycle: Samples of the cycle N, >= 8 (a multiple of 4 puts every support change
            of the default crawl on a sample).
        swing_height: Lift of a swinging foot [m] (it moves the centre of mass a little).
        hip_height: Hip height [m]; default the planner's (0.85 leg length).

    Returns:
        The margin, its resolution and where the minimum is.

    Raises:
        InvalidInput: On out-of-range arguments or a robot the planners cannot walk.
        UnknownGait: If the gait is not registered.
        UnreachableTarget: If the legs cannot make the stride.
    """
    from planners.wholebody import WalkSpec, plan_walk

    spec = WalkSpec(
        gait=gait,
        period=_PERIOD,
        stride=stride,
        duty_factor=duty_factor,
        samples_per_cycle=samples_per_cycle,
        cycles=1,
        swing_height=swing_height,
        hip_height=hip_height,
    )
    return plan_margin(robot, plan_walk(robot, spec))


def plan_margin(robot: Robot, plan: WalkPlan) -> StaticMargin:
    r"""The static stability margin of a given planned walk over its first cycle.

    As :func:`static_margin` (module docstring), on a plan already made: e.g. a crawl whose centre
    of mass is shifted (``roll="shift"``, :mod:`planners.shift`), whose margin depends on the
    period. The resolution is :math:`\max_k |\dot c_{xy}(t_k)|\,T/N` with the plan's period.

    Args:
        robot: The robot the plan is for.
        plan: The planned walk (:func:`planners.wholebody.plan_walk`).

    Returns:
        The margin, its resolution and where the minimum is.
    """
    model = robot.model
    data = model.createData()
    worst = (math.inf, 0, plan.contact[0])
    period = float(plan.spec.period)
    speed = 0.0
    N = plan.spec.samples_per_cycle
    for k in range(N):
        pin.centerOfMass(model, data, plan.q[k], plan.v[k])
        pin.updateFramePlacements(model, data)
        com = np.array(data.com[0][:2])
        speed = max(speed, float(np.linalg.norm(data.vcom[0][:2])))
        supports = [plan.contact[k]]
        if not np.array_equal(plan.contact[k - 1], plan.contact[k]):
            supports.append(plan.contact[k - 1])  # the support that ends here (cyclic: k = 0)
        points = _foot_points(robot, data)
        for stance in supports:
            m = _signed_distance(com, _hull(points[stance].reshape(-1, 2)))
            if m < worst[0] - _TIE:  # mirror-image instants tie: the first one is named
                worst = (m, k, stance)
    m, k, stance = worst
    return StaticMargin(
        gait=plan.gait.name,
        stride=float(plan.spec.stride),
        duty_factor=plan.gait.duty_factor,
        margin=float(m),
        resolution=speed * period / N,
        phase=float(plan.t[k] / period),
        support=tuple(leg for leg, down in zip(robot.legs, stance, strict=True) if down),
        samples=N,
    )
