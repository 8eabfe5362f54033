"""Static stability margin of planned walks (planners.static_margin): crawl's criterion."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
import quadprog
from scipy.spatial import ConvexHull

from planners.static_margin import (
    polygon_margin,
    static_margin,
    support_points,
    support_polygon,
)
from planners.wholebody import WalkSpec, plan_and_solve, plan_walk
from quadruped_dyn import get_robot
from quadruped_dyn.exceptions import InvalidInput, UnknownGait


def _distance_to_hull(p: np.ndarray, pts: np.ndarray) -> float:
    """Distance from p to conv(pts) by a QP over the convex weights (quadprog), independent of
    any hull: min |sum l_i x_i - p|^2, l >= 0, sum l = 1."""
    X = pts.T  # (2, K)
    G = X.T @ X + 1e-12 * np.eye(len(pts))
    a = X.T @ p
    C = np.column_stack([np.ones(len(pts)), np.eye(len(pts))])
    b = np.concatenate([[1.0], np.zeros(len(pts))])
    lam = quadprog.solve_qp(G, a, C, b, meq=1)[0]
    return float(np.linalg.norm(X @ lam - p))


def test_polygon_and_margin_against_qhull_and_a_qp():
    rng = np.random.default_rng(7)
    for _ in range(40):
        pts = rng.uniform(-0.3, 0.3, size=(int(rng.integers(3, 13)), 2))
        hull = support_polygon(pts)
        ref = ConvexHull(pts)
        assert {tuple(v) for v in hull} == {tuple(v) for v in pts[ref.vertices]}
        area = 0.5 * np.sum(
            hull[:, 0] * np.roll(hull[:, 1], -1) - np.roll(hull[:, 0], -1) * hull[:, 1]
        )
        assert area == pytest.approx(ref.volume, rel=1e-12)  # counter-clockwise: positive area
        for p in rng.uniform(-0.4, 0.4, size=(10, 2)):
            m = polygon_margin(p, hull)
            inside = -(ref.equations[:, :2] @ p + ref.equations[:, 2])  # qhull's facet distances
            if inside.min() > 0:
                assert m == pytest.approx(inside.min(), rel=1e-12, abs=1e-15)
            else:
                # outside: minus the distance to the polygon, from the QP (its accuracy ~1e-9)
                assert m == pytest.approx(-_distance_to_hull(p, pts), abs=1e-8)


def test_degenerate_polygons_and_bad_inputs():
    seg = support_polygon([[0.0, 0.0], [1.0, 0.0], [0.5, 0.0]])
    assert seg.shape == (2, 2)  # collinear points: a segment, nothing is inside it
    assert polygon_margin([0.5, 0.0], seg) == 0.0
    assert polygon_margin([0.5, 0.2], seg) == pytest.approx(-0.2, rel=1e-14)
    with pytest.raises(InvalidInput, match="points"):
        support_polygon(np.zeros((0, 2)))
    with pytest.raises(InvalidInput, match="points"):
        support_polygon([[0.0, np.nan]])
    with pytest.raises(InvalidInput, match="shapes"):
        polygon_margin([0.0, 0.0, 0.0], seg)


def test_planned_configurations_depend_on_the_phase_only(collie2):
    """The margin is computed at T = 1 s for every period: the planned crawl is the same
    function of t / T at any period (base S/alpha per period, swing cubics in normalised time)."""
    plans = [
        plan_walk(collie2, WalkSpec(gait="crawl", period=T, stride=0.1, samples_per_cycle=24))
        for T in (0.6, 2.5)
    ]
    np.testing.assert_array_equal(plans[0].contact, plans[1].contact)
    np.testing.assert_allclose(plans[0].q, plans[1].q, rtol=0, atol=1e-12)


def test_margin_of_the_planned_crawl_against_a_dense_recomputation(collie2):
    """Four times the samples, margins by qhull on the same planner: the minimum may only be
    lower, and by no more than the stated resolution."""
    m = static_margin(collie2, 0.1, samples_per_cycle=48)
    assert m.stable and m.margin > 0.01  # Collie-2's soles: ~17 mm
    assert m.gait == "crawl" and m.duty_factor == 0.75 and m.samples == 48
    plan = plan_walk(collie2, WalkSpec(gait="crawl", period=1.0, stride=0.1, samples_per_cycle=192))
    model, data = collie2.model, collie2.model.createData()
    dense = []
    for k in range(len(plan.t)):
        pin.centerOfMass(model, data, plan.q[k])
        pin.updateFramePlacements(model, data)
        c = data.com[0][:2]
        for stance in {tuple(plan.contact[k]), tuple(plan.contact[k - 1])}:
            hull = ConvexHull(support_points(collie2, data, np.array(stance)))
            dense.append(np.min(-(hull.equations[:, :2] @ c + hull.equations[:, 2])))
    assert min(dense) <= m.margin + 1e-12
    assert min(dense) >= m.margin - m.resolution
    # the minimum is just before a touch-down, on the support about to change
    assert m.phase in (0.0, 0.25, 0.5, 0.75) and len(m.support) == 3


def test_margin_sign_agrees_with_the_full_dynamics_of_a_slow_crawl():
    """Go2 (point feet) crawls with its CoM ~0.8 mm outside the support triangle for half of each
    cycle: at T = 20 s (accelerations ~1e-4 of gravity) the torque QP must fail exactly at those
    samples, on a unilateral condition, and succeed at the others."""
    go2 = get_robot("go2")
    n = 48
    res = plan_and_solve(
        go2, WalkSpec(gait="crawl", period=20.0, stride=0.0, samples_per_cycle=n, cycles=1)
    )
    m = static_margin(go2, 0.0, samples_per_cycle=n)
    assert not m.stable and m.margin < -5 * m.resolution
    model, data = go2.model, go2.model.createData()
    for k in range(n):
        pin.centerOfMass(model, data, res.plan.q[k])
        pin.updateFramePlacements(model, data)
        pts = support_points(go2, data, res.plan.contact[k])
        margin = polygon_margin(data.com[0][:2], support_polygon(pts))
        assert abs(margin) > 5e-4  # no sample is borderline
        assert bool(res.solution.feasible[k]) == (margin > 0)
    # the binding condition is the unilateral contact (the QP's nearest point also strains the
    # friction cone a little at some of those samples)
    failed = {f["condition"] for f in res.summary.failures if f["condition"] != "friction"}
    assert failed == {"unilateral"}


def test_static_margin_bad_inputs(collie2):
    with pytest.raises(UnknownGait, match="gallop"):
        static_margin(collie2, 0.1, gait="gallop")
    with pytest.raises(InvalidInput, match="stride"):
        static_margin(collie2, -0.1)
    with pytest.raises(InvalidInput, match="duty factor"):
        static_margin(collie2, 0.1, duty_factor=0.5)


def test_mirror_image_minima_name_the_first_instant(collie2):
    """The crawl's minimum recurs at mirror-image instants (phases 0.25 and 0.75, agreeing to
    round-off); the reported phase and support are the first instant's, not the last bits'."""
    m = static_margin(collie2, 0.02)  # 96 samples per cycle
    plan = plan_walk(collie2, WalkSpec(gait="crawl", period=1.0, stride=0.02, samples_per_cycle=96))
    model, data = collie2.model, collie2.model.createData()
    margins = []
    for k in range(len(plan.t)):
        pin.centerOfMass(model, data, plan.q[k])
        pin.updateFramePlacements(model, data)
        for stance in (plan.contact[k], plan.contact[k - 1]):
            pts = support_points(collie2, data, stance)
            margins.append((polygon_margin(data.com[0][:2], support_polygon(pts)), k))
    low = min(v for v, _ in margins)
    ties = sorted({k for v, k in margins if v <= low + 1e-12})
    assert len(ties) >= 2  # the mirror images
    assert abs(m.margin - low) <= 1e-15 and m.phase == plan.t[ties[0]] / 1.0


def _reference_margin(robot, plan) -> tuple[float, int, tuple[bool, ...]]:
    """The margin of a plan by independent code: each sole corner from the foot placement
    (translation + rotation @ corner), qhull's facet distances inside, the QP's distance outside;
    the minimum over the samples and their supports, the first of tied instants."""
    model, data = robot.model, robot.model.createData()
    worst = (np.inf, 0, ())
    for k in range(plan.spec.samples_per_cycle):
        pin.centerOfMass(model, data, plan.q[k])
        pin.updateFramePlacements(model, data)
        c = np.array(data.com[0][:2])
        for stance in dict.fromkeys([tuple(plan.contact[k]), tuple(plan.contact[k - 1])]):
            pts = []
            for j in np.flatnonzero(stance):
                M = data.oMf[robot.foot_frame_ids[j]]
                hx, hy = robot.sole or (0.0, 0.0)
                for sx, sy in ((-1, -1), (-1, 1), (1, -1), (1, 1)):
                    pts.append((M.translation + M.rotation @ np.array([sx * hx, sy * hy, 0]))[:2])
            pts = np.unique(np.array(pts), axis=0)
            inside = -np.inf
            if len(pts) >= 3 and np.linalg.matrix_rank(pts[1:] - pts[0], tol=1e-12) == 2:
                hull = ConvexHull(pts)
                inside = np.min(-(hull.equations[:, :2] @ c + hull.equations[:, 2]))
            m = inside if inside > 0 else -_distance_to_hull(c, pts)
            if m < worst[0] - 1e-12:
                worst = (m, k, stance)
    return worst


@pytest.mark.parametrize(
    ("name", "gait", "stride"),
    [("collie2", "crawl", 0.0), ("collie2", "crawl", 0.12), ("collie2", "trot", 0.06),
     ("go2", "crawl", 0.0), ("solo12", "crawl", 0.05)],
)  # fmt: skip
def test_plan_margin_against_an_independent_loop(name, gait, stride):
    """The margin's vectorised geometry (all feet's corners at once, all edges at once) against
    qhull and a QP on corners placed one by one: 1e-12 inside (round-off of the facet
    equations), 1e-8 outside (the QP's accuracy); the same sample and support."""
    robot = get_robot(name)
    m = static_margin(robot, stride, gait=gait, samples_per_cycle=48)
    plan = plan_walk(robot, WalkSpec(gait=gait, period=1.0, stride=stride, samples_per_cycle=48))
    ref, k, stance = _reference_margin(robot, plan)
    assert m.margin == pytest.approx(ref, abs=1e-12 if ref > 0 else 1e-8)
    if abs(ref) > 1e-9:  # solo12's crawl has the CoM on the diagonal: any instant is the minimum
        assert m.phase == plan.t[k] and m.support == tuple(
            leg for leg, down in zip(robot.legs, stance, strict=True) if down
        )
