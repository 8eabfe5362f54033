"""Walk figures: the data drawn is the trajectory's, the bounds the engine's, valid PNG files."""

from __future__ import annotations

import copy
import dataclasses
import struct

import numpy as np
import pytest

from planners.wholebody import WalkSpec, plan_and_solve
from quadruped_dyn import plots
from quadruped_dyn.contact import ContactSettings, contact_inequalities
from quadruped_dyn.exceptions import InvalidInput
from quadruped_dyn.registry import get_robot
from quadruped_dyn.robot import Robot

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def collie():
    return Robot.collie2()


@pytest.fixture(scope="module")
def trot(collie):
    """A feasible QP trot (CoP and friction limits enforced)."""
    spec = WalkSpec(gait="trot", period=0.8, stride=0.1, samples_per_cycle=40, cycles=1)
    return plan_and_solve(collie, spec).trajectory


@pytest.fixture(scope="module")
def mixed(collie):
    """Eq. 27 torques of the same trot: most samples violate the sole's CoP limit (NaN there)."""
    spec = WalkSpec(gait="trot", period=0.8, stride=0.1, samples_per_cycle=40, cycles=1)
    traj = plan_and_solve(collie, spec, solver="lagrange").trajectory
    assert 0 < traj.feasible.sum() < traj.n_samples  # both kinds of sample present
    return traj


@pytest.fixture(scope="module")
def solo():
    robot = get_robot("solo12")
    spec = WalkSpec(gait="trot", period=0.5, stride=0.05, samples_per_cycle=30, cycles=1)
    return robot, plan_and_solve(robot, spec).trajectory


def lines_by_gid(fig) -> dict:
    out = {}
    for ax in fig.axes:
        for line in ax.get_lines():
            gid = line.get_gid()
            if gid:
                out.setdefault(gid, []).append(line)
    return out


def xy(line) -> tuple[np.ndarray, np.ndarray]:
    return np.asarray(line.get_xdata(), float), np.asarray(line.get_ydata(), float)


# ---- data preparation ------------------------------------------------------------------------


def test_centre_of_pressure_is_the_pressure_weighted_mean_of_point_forces():
    """A wrench made of point forces on the sole has its CoP at their fz-weighted mean point."""
    rng = np.random.default_rng(3)
    for _ in range(20):
        n = int(rng.integers(1, 6))
        p = np.column_stack(
            [rng.uniform(-0.02, 0.02, n), rng.uniform(-0.015, 0.015, n), np.zeros(n)]
        )
        f = np.column_stack([rng.normal(0, 3, n), rng.normal(0, 3, n), rng.uniform(0.5, 20, n)])
        w = np.concatenate([f.sum(axis=0), np.cross(p, f).sum(axis=0)])
        expected = (f[:, 2, None] * p[:, :2]).sum(axis=0) / f[:, 2].sum()
        np.testing.assert_allclose(plots.centre_of_pressure(w), expected, rtol=1e-12, atol=1e-15)
    # no push, no CoP; NaN wrench (infeasible sample), no CoP
    cop = plots.centre_of_pressure([[0, 0, 0, 0.1, 0.1, 0], [0, 0, -1, 0, 0, 0], [np.nan] * 6])
    assert np.isnan(cop).all()
    with pytest.raises(InvalidInput, match="wrench"):
        plots.centre_of_pressure(np.zeros((3, 5)))


def test_pyramid_measure_is_the_engines_friction_rows():
    """pyramid_tangential <= mu fz exactly when every friction row of contact_inequalities holds."""
    rng = np.random.default_rng(7)
    rows = [("FR", c) for c in range(3)]
    for facets in (3, 4, 6, 8):
        settings = ContactSettings(mu=0.6, friction_facets=facets)
        G, c, labels = contact_inequalities(rows, settings, None)
        fric = np.array([lab[0] == "friction" for lab in labels])
        for _ in range(200):
            w = np.concatenate([rng.normal(0, 5, 2), [rng.uniform(0.1, 20)], np.zeros(3)])
            measure = plots.pyramid_tangential(w, facets)
            rows_ok = bool(np.all(G[fric] @ w[:3] <= c[fric]))
            assert rows_ok == bool(measure <= settings.mu * w[2])
            ft = np.hypot(w[0], w[1])  # the pyramid lies inside the cone ...
            assert ft * (1 - 1e-12) <= measure <= ft / np.cos(np.pi / facets) * (1 + 1e-12)
    w = np.array([3.0, -4.0, 10.0, 0, 0, 0])  # ... and with 4 facets it is max(|fx|, |fy|)
    assert plots.pyramid_tangential(w, 4) == pytest.approx(4.0 / np.cos(np.pi / 4), rel=1e-14)
    with pytest.raises(InvalidInput, match="facets"):
        plots.pyramid_tangential(w, 2)


def test_contact_series_of_a_qp_trot_respects_the_bounds(trot):
    cs = plots.contact_series(trot)
    w = trot.wrench
    np.testing.assert_array_equal(cs.fz, w[..., 2])
    np.testing.assert_array_equal(cs.ft, np.hypot(w[..., 0], w[..., 1]))
    np.testing.assert_array_equal(cs.friction_bound, trot.meta.mu * w[..., 2])
    assert cs.has_cop and cs.sole == (0.02, 0.015) and cs.facets == 4
    st = trot.contact
    assert np.isnan(cs.cop[~st]).all() and np.isfinite(cs.cop[st]).all()
    # the QP enforced the engine's conditions: fz >= 0, pyramid, CoP inside the sole (solver tol)
    tol = 1e-6
    assert np.all(cs.fz[st] >= -tol)
    assert np.all(cs.ft_pyramid[st] <= cs.friction_bound[st] + tol)
    assert np.all(np.abs(cs.cop[st][:, 0]) <= 0.02 + tol / cs.fz[st])
    assert np.all(np.abs(cs.cop[st][:, 1]) <= 0.015 + tol / cs.fz[st])
    # the sole is reached (the CoP limit is active in this trot): the panel shows a binding bound
    assert np.max(np.abs(cs.cop[st][:, 0])) == pytest.approx(0.02, rel=1e-5)


def test_stance_intervals_and_joint_groups(collie):
    t = np.array([0.0, 0.1, 0.2, 0.3, 0.4, 0.5])
    s = np.array([True, True, False, False, True, True])
    assert plots.stance_intervals(t, s) == [(0.0, 0.15000000000000002), (0.35, 0.5)]
    assert plots.stance_intervals(t, ~s) == [(pytest.approx(0.15), pytest.approx(0.35))]
    groups = plots.joint_groups(collie)
    assert [g.name for g in groups] == [
        "hip_roll",
        "hip_pitch",
        "knee_pitch",
        "ankle_pitch",
        "ankle_roll",
    ]
    assert groups[2].joints == ("FR_knee_pitch", "HR_knee_pitch", "FL_knee_pitch", "HL_knee_pitch")
    a1 = plots.joint_groups(get_robot("a1"))  # legs RR/RL are named HR/HL by the registry
    assert [g.name for g in a1] == ["hip_joint", "thigh_joint", "calf_joint"]
    assert a1[0].joints == ("FR_hip_joint", "RR_hip_joint", "FL_hip_joint", "RL_hip_joint")


# ---- figures: their data is the trajectory's -------------------------------------------------


def test_torque_figure_draws_the_torques_limits_and_infeasible_samples(collie, mixed):
    fig, caption = plots.torque_figure(mixed, collie)
    lines = lines_by_gid(fig)
    for i, joint in enumerate(collie.actuated_joints):
        (u,) = lines[f"u:{joint}"]
        x, y = xy(u)
        np.testing.assert_array_equal(x, mixed.t)
        np.testing.assert_array_equal(y, mixed.u[:, i])  # NaN where infeasible: gaps
        lim = collie.torque_limits[i]
        assert xy(lines[f"limit+:{joint}"][0])[1].tolist() == [lim, lim]
        assert xy(lines[f"limit-:{joint}"][0])[1].tolist() == [-lim, -lim]
    marks = lines["infeasible"]
    assert len(marks) == collie.k  # one set of crosses per panel
    np.testing.assert_array_equal(xy(marks[0])[0], mixed.t[~mixed.feasible])
    n_bad = int((~mixed.feasible).sum())
    assert f"the {n_bad} of {mixed.n_samples} infeasible samples" in caption
    assert "N·m" in caption and "t [s]" in caption
    # stance shading: one span per stance run of the panel's leg
    ax = fig.axes[0]  # FR_hip_roll
    assert ax.get_title() == "FR_hip_roll"
    runs = plots.stance_intervals(mixed.t, mixed.contact[:, 0])
    spans = sorted(
        (float(p.get_x()), float(p.get_x() + p.get_width()))
        for p in ax.patches
        if p.get_width() > 0
    )
    np.testing.assert_allclose(spans, runs, rtol=0, atol=1e-12)
    assert all(a.get_xlabel() == "t [s]" for a in fig.axes[-4:])
    assert fig.axes[0].get_ylabel() == "hip_roll\nu [N·m]"
    # a row of leg joints with limits: one y scale holding every panel's 1.15 limit and torques,
    # its tick labels on the row's first panel only
    ncols = len(collie.legs)
    for r, group in enumerate(plots.joint_groups(collie)):
        row = fig.axes[r * ncols : (r + 1) * ncols]
        bottom, top = row[0].get_ylim()
        assert bottom == -top
        for ax, joint in zip(row, group.joints, strict=True):
            i = collie.actuated_joints.index(joint)
            u = mixed.u[:, i][np.isfinite(mixed.u[:, i])]
            assert ax.get_ylim() == (bottom, top)
            assert 1.15 * collie.torque_limits[i] <= top and np.all(np.abs(u) <= top)
        assert all(t.get_visible() for t in row[0].get_yticklabels())
        assert not any(t.get_visible() for ax in row[1:] for t in ax.get_yticklabels())


def test_a_joint_without_a_torque_limit_draws_none(collie, trot):
    robot = copy.copy(collie)  # the same model, the first joint without an effort limit
    # (a built Robot is frozen and its constructor takes only finite limits: bypass it here to
    # stand for a URDF joint that has no effort)
    limits = np.where(np.arange(collie.k) == 0, np.inf, collie.torque_limits)
    object.__setattr__(robot, "torque_limits", limits)
    fig, caption = plots.torque_figure(trot, robot)
    lines = lines_by_gid(fig)
    assert "limit+:FR_hip_roll" not in lines and "limit+:FR_hip_pitch" in lines
    # the row of the joint without limit keeps a scale per panel; the others share theirs
    ncols = len(collie.legs)
    hip_roll, hip_pitch = fig.axes[:ncols], fig.axes[ncols : 2 * ncols]
    assert not any(hip_roll[0].get_shared_y_axes().joined(hip_roll[0], ax) for ax in hip_roll[1:])
    assert all(hip_pitch[0].get_shared_y_axes().joined(hip_pitch[0], ax) for ax in hip_pitch[1:])
    assert all(t.get_visible() for t in hip_roll[1].get_yticklabels())
    assert "No torque limit in the URDF for FR_hip_roll." in caption


def test_contact_figure_draws_forces_cop_and_bounds(collie, trot):
    fig, caption = plots.contact_figure(trot, collie)
    lines = lines_by_gid(fig)
    w = trot.wrench
    mu = trot.meta.mu
    for r, leg in enumerate(collie.legs):
        st = trot.contact[:, r]
        np.testing.assert_array_equal(xy(lines[f"fz:{leg}"][0])[1], w[:, r, 2])
        np.testing.assert_array_equal(
            xy(lines[f"ft:{leg}"][0])[1], np.hypot(w[:, r, 0], w[:, r, 1])
        )
        np.testing.assert_array_equal(xy(lines[f"mu_fz:{leg}"][0])[1], mu * w[:, r, 2])
        # the CoP drawn is the independent -my/fz, mx/fz in stance, nothing in swing
        cx, cy = xy(lines[f"cop_x:{leg}"][0])[1], xy(lines[f"cop_y:{leg}"][0])[1]
        np.testing.assert_allclose(cx[st], -w[st, r, 4] / w[st, r, 2], rtol=1e-15)
        np.testing.assert_allclose(cy[st], w[st, r, 3] / w[st, r, 2], rtol=1e-15)
        assert np.isnan(cx[~st]).all() and np.isnan(cy[~st]).all()
        assert xy(lines[f"hx+:{leg}"][0])[1].tolist() == [0.02, 0.02]
        assert xy(lines[f"hy-:{leg}"][0])[1].tolist() == [-0.015, -0.015]
        assert xy(lines[f"fz_min:{leg}"][0])[1].tolist() == [0.0, 0.0]
    assert "infeasible" not in lines
    assert len(fig.axes) == 4 * 4
    assert fig.axes[2].get_ylabel() == "CoP x [m]" and fig.axes[0].get_ylabel() == "FR\nf_z [N]"
    assert "x = -m_y/f_z and y = m_x/f_z [m]" in caption and "h_x = 0.02 m" in caption


def test_point_feet_have_no_cop_panel(solo):
    robot, traj = solo
    fig, caption = plots.contact_figure(traj, robot)
    assert len(fig.axes) == 2 * len(robot.legs)
    assert not any(g.startswith("cop") for g in lines_by_gid(fig))
    assert "Point feet carry no moment: no centre-of-pressure panel" in caption


# ---- files -----------------------------------------------------------------------------------


def png_size(path) -> tuple[int, int]:
    data = path.read_bytes()
    assert data[:8] == PNG_SIGNATURE and data[12:16] == b"IHDR"
    return struct.unpack(">II", data[16:24])


def test_walk_figures_write_valid_pngs(collie, mixed, tmp_path):
    out = tmp_path / "figs"  # created: its parent exists
    figs = plots.walk_figures(mixed, collie, out)
    assert set(figs) == {"torques", "contact"}
    import matplotlib.image as mpimg

    for name, fig in figs.items():
        assert fig.path == out / f"{name}.png" and fig.path.is_file()
        width, height = png_size(fig.path)
        assert 800 <= width <= 2500 and 600 <= height <= 2500, (name, width, height)
        assert 20_000 < fig.path.stat().st_size < 3_000_000
        assert mpimg.imread(fig.path).shape[:2] == (height, width)  # decodes
        assert fig.caption
    # a rerun overwrites, bitwise the same (no timestamp in the file)
    before = figs["contact"].path.read_bytes()
    plots.plot_contact(mixed, collie, out / "contact.png")
    assert figs["contact"].path.read_bytes() == before


def test_bad_inputs(collie, trot, solo, tmp_path):
    with pytest.raises(InvalidInput, match="expected a quadruped_dyn Trajectory"):
        plots.plot_torques({"u": 1}, collie, tmp_path / "a.png")
    with pytest.raises(InvalidInput, match="expected a quadruped_dyn Trajectory"):
        plots.contact_series("trot.npz")
    with pytest.raises(InvalidInput, match="expected a quadruped_dyn Robot"):
        plots.walk_figures(trot, "collie2", tmp_path)
    with pytest.raises(InvalidInput, match="planned for"):
        plots.torque_figure(trot, solo[0])  # another robot's trajectory
    with pytest.raises(InvalidInput, match="parent folder .* does not exist"):
        plots.walk_figures(trot, collie, tmp_path / "missing" / "figs")
    (tmp_path / "file").write_text("x")
    with pytest.raises(InvalidInput, match="is a file"):
        plots.walk_figures(trot, collie, tmp_path / "file")
    with pytest.raises(InvalidInput, match=r"\.png"):
        plots.plot_contact(trot, collie, tmp_path / "contact.pdf")
    (tmp_path / "dir.png").mkdir()
    with pytest.raises(InvalidInput, match="is a directory"):
        plots.plot_contact(trot, collie, tmp_path / "dir.png")
    with pytest.raises(InvalidInput, match="does not exist"):
        plots.plot_torques(trot, collie, tmp_path / "nope" / "t.png")
    # a sole model whose meta lost its sole (mu cannot be missing: TrajectoryMeta requires it)
    no_sole = dataclasses.replace(trot, meta=dataclasses.replace(trot.meta, sole=None))
    with pytest.raises(InvalidInput, match="needs meta sole"):
        plots.contact_figure(no_sole, collie)
    assert [p for p in tmp_path.rglob("*.png") if p.is_file()] == []  # nothing half-written
    assert not (tmp_path / "missing").exists()


def assert_layout_fits(fig) -> None:
    """Every panel's labels, ticks and title inside the figure, none over another panel or over
    the legend: what the constrained layout guaranteed, checked on the fixed layout's drawing.
    The figure has no layout engine and is drawn at its own resolution."""
    assert fig.get_layout_engine() is None
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    fig.set_dpi(plots.DPI)
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    renderer = canvas.get_renderer()
    page = fig.bbox
    shown = [ax for ax in fig.axes if ax.get_visible()]
    for ax in shown:  # a title at a fixed height (plots.panel_title) needs no offset text below
        assert not (ax.get_title() and ax.yaxis.offsetText.get_text()), ax.get_title()
    boxes = [ax.get_tightbbox(renderer) for ax in shown]
    boxes += [leg.get_window_extent(renderer) for leg in fig.legends]
    if fig._suptitle is not None:
        boxes.append(fig._suptitle.get_window_extent(renderer))
    for i, a in enumerate(boxes):
        assert page.x0 <= a.x0 and a.x1 <= page.x1 and page.y0 <= a.y0 and a.y1 <= page.y1, a
        for b in boxes[i + 1 :]:
            overlap_x = min(a.x1, b.x1) - max(a.x0, b.x0)
            overlap_y = min(a.y1, b.y1) - max(a.y0, b.y0)
            assert min(overlap_x, overlap_y) <= 0.5, (a, b)  # half a pixel: round-off


def test_fixed_layout_holds_every_label(collie, trot, mixed, solo):
    """The fixed layout (no layout engine) of both figures, sole and point feet, infeasible
    marks and all, keeps every label clear of the other panels."""
    robot, traj = solo
    for draw in (plots.torque_figure, plots.contact_figure):
        for walk, rb in ((trot, collie), (mixed, collie), (traj, robot)):
            fig, _ = draw(walk, rb)
            assert fig.get_layout_engine() is None
            assert_layout_fits(fig)


def test_save_png_writes_the_bytes_of_savefig_and_keeps_the_layout(tmp_path):
    """save_png runs a figure's layout engine itself and saves once: the same bytes as
    matplotlib's own savefig (which runs it in a first, non-rendering draw), and the figure keeps
    its engine; a figure without an engine is saved as savefig saves it."""
    import io

    from matplotlib.figure import Figure

    for layout in ("constrained", None):
        figs = []
        for _ in range(2):
            fig = Figure(figsize=(6, 4), layout=layout)
            for k, ax in enumerate(fig.subplots(2, 2).flat):
                ax.plot([0, 1, 2], [k, -k, 2 * k], label=f"curve {k}")
                ax.set_title(f"panel {k}")
                ax.set_ylabel("y [N]")
            fig.suptitle("four panels")
            figs.append(fig)
        want = io.BytesIO()
        figs[0].savefig(want, format="png", dpi=plots.DPI, metadata=plots.NO_METADATA)
        engine = figs[1].get_layout_engine()
        path = plots.save_png(figs[1], tmp_path / "f.png")
        assert path.read_bytes() == want.getvalue()
        assert figs[1].get_layout_engine() is engine
