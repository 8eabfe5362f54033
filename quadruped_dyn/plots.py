r"""Figures of one walk: joint torques and contact wrenches against the bounds the solver enforces.

Each figure is drawn from a :class:`~quadruped_dyn.trajectory.Trajectory` (its arrays and its
``meta``: friction coefficient, pyramid facets, sole, contact model, as the torques were solved)
and the :class:`~quadruped_dyn.robot.Robot` it was planned for (torque limits, leg chains), with
matplotlib's Agg renderer into a PNG (docs/figures.md):

* :func:`plot_torques`: each actuated joint's torque :math:`u_i` [N·m] against time [s], one row per
  joint of the leg chain (hip roll, hip pitch, knee, ...; :func:`joint_groups`), one column per
  leg, with the torque limits :math:`\pm` URDF ``effort``, the leg's stance phases shaded and the
  infeasible samples (no valid torque: NaN, a gap in the curve) marked; a row whose joints all
  have a limit shares one y scale, labelled on its first panel;
* :func:`plot_contact`: per leg, the normal force :math:`f_z` [N] against its bound
  :math:`f_z \ge 0` (condition b.1); the tangential force against the friction bound
  :math:`\mu f_z` (b.2, :func:`contact_series`); for sole models (``paper``, ``flat``) the centre of
  pressure against the sole half-lengths;
* :func:`walk_figures`: both, into one folder.

Friction as the engine defines it (:mod:`quadruped_dyn.contact`): the QP enforces the inscribed
pyramid of N facets :math:`c_k f_x + s_k f_y \le \mu\cos(\pi/N) f_z` with
:math:`(c_k, s_k) = (\cos 2\pi k/N, \sin 2\pi k/N)`, which implies the Coulomb cone
:math:`|f_t| = \sqrt{f_x^2 + f_y^2} \le \mu f_z`. Both are drawn against the one bound
:math:`\mu f_z`: the cone's :math:`|f_t|`, and the pyramid's
:math:`f_{t,pyr} = \max_k (c_k f_x + s_k f_y) / \cos(\pi/N)`, which is :math:`\ge |f_t|` and
reaches :math:`\mu f_z` exactly when a facet is active.

Centre of pressure. The wrench ``[fx, fy, fz, mx, my, mz]`` is the floor's on the foot at the sole
centre, world-aligned axes (docs/trajectory-file.md). A pure normal force :math:`f_z` at the point
:math:`(p_x, p_y, 0)` of the sole has moment :math:`p \times f = (p_y f_z, -p_x f_z, 0)`, so

.. math:: p_x = -m_y / f_z, \qquad p_y = m_x / f_z,

and the engine's sole conditions :math:`|m_y| \le h_x f_z`, :math:`|m_x| \le h_y f_z` are
:math:`|p_x| \le h_x`, :math:`|p_y| \le h_y` (:func:`centre_of_pressure`). It is defined in stance
with :math:`f_z > 0` only (NaN elsewhere). Point feet carry no moment: no centre-of-pressure panel.

Every figure builder (:func:`torque_figure`, :func:`contact_figure`) returns the matplotlib
:class:`~matplotlib.figure.Figure` (no pyplot state, no global backend switch) and a caption; the
``plot_*`` functions save it. Curves carry a ``gid`` (``"u:<joint>"``, ``"fz:<leg>"``, ...) so that
their data can be read back.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from numpy.typing import ArrayLike, NDArray

from quadruped_dyn.contact import friction_bound as cone_bound
from quadruped_dyn.exceptions import InvalidInput
from quadruped_dyn.fileio import atomic_write
from quadruped_dyn.robot import CONTACT_COMPONENTS, Robot, joint_rows
from quadruped_dyn.trajectory import Trajectory

__all__ = [
    "ContactSeries",
    "JointGroup",
    "Margins",
    "WalkFigure",
    "centre_of_pressure",
    "check_directory",
    "check_png_path",
    "contact_figure",
    "contact_series",
    "grid_figure",
    "joint_groups",
    "plot_contact",
    "plot_torques",
    "pyramid_tangential",
    "panel_title",
    "save_png",
    "stance_intervals",
    "torque_figure",
    "walk_figures",
]

#: Resolution of the saved PNGs [dots per inch].
DPI = 100
#: PNG metadata: none, so the same data give the same bytes.
NO_METADATA: dict[str, str | None] = {"Software": None}
_STANCE_COLOR = "0.88"
_BOUND_COLOR = "tab:red"
_INFEASIBLE_COLOR = "red"
#: Figures narrower than this [inches] set the legend below the panels in two rows.
_WIDE_FIGURE = 9.0


@dataclass(frozen=True)
class WalkFigure:
    """A saved figure and its caption.

    Attributes:
        path: The PNG file written.
        caption: What the figure shows, its units and bounds (one paragraph, for report.md).
    """

    path: Path
    caption: str


@dataclass(frozen=True)
class JointGroup:
    """The joints at one position of the leg chains (a row of the torque figure).

    Attributes:
        name: The joints' common name without the leg prefix (``"hip_roll"``), or ``"joint j"``
            when the legs name them differently, or ``"other"`` for joints of no leg.
        joints: Per column, the joint name, or ``""`` where that leg has no joint here.
        legs: The column labels (the robot's legs, or ``""`` for the joints of no leg).
    """

    name: str
    joints: tuple[str, ...]
    legs: tuple[str, ...]


@dataclass(frozen=True)
class ContactSeries:
    r"""Contact quantities of a trajectory against their bounds, per sample and leg.

    Every array has shape (N, L) (samples, legs in ``meta.legs`` order) unless stated; NaN where
    the trajectory's wrench is NaN (infeasible samples).

    Attributes:
        t: Time [s], shape (N,).
        legs: Leg names, length L.
        stance: Stance flag, bool.
        fz: Normal force :math:`f_z` [N] (bound: :math:`\ge 0`).
        ft: Tangential force :math:`|f_t| = \sqrt{f_x^2 + f_y^2}` [N] (Coulomb cone).
        ft_pyramid: :math:`\max_k(c_k f_x + s_k f_y)/\cos(\pi/N)` [N] (the inscribed pyramid).
        friction_bound: :math:`\mu f_z` [N], the bound of both ``ft`` and ``ft_pyramid``.
        cop: Centre of pressure :math:`(p_x, p_y)` [m] relative to the sole centre, world-aligned,
            shape (N, L, 2); NaN in swing, where :math:`f_z \le 0`, and for point feet.
        feasible: Per sample, whether its torques and wrenches are valid, shape (N,).
        mu: Friction coefficient μ [-].
        facets: Facets N of the pyramid.
        sole: Sole half-lengths ``(hx, hy)`` [m], or None (point feet).
        has_cop: Whether the contact model carries moments (``paper``, ``flat``).
    """

    t: NDArray[np.float64]
    legs: tuple[str, ...]
    stance: NDArray[np.bool_]
    fz: NDArray[np.float64]
    ft: NDArray[np.float64]
    ft_pyramid: NDArray[np.float64]
    friction_bound: NDArray[np.float64]
    cop: NDArray[np.float64]
    feasible: NDArray[np.bool_]
    mu: float
    facets: int
    sole: tuple[float, float] | None
    has_cop: bool


# ---- data ----------------------------------------------------------------------------------------


def centre_of_pressure(wrench: ArrayLike) -> NDArray[np.float64]:
    r"""Centre of pressure :math:`(p_x, p_y) = (-m_y/f_z, m_x/f_z)` [m] of floor wrenches.

    Args:
        wrench: Wrenches ``[fx, fy, fz, mx, my, mz]`` [N, N·m] at the sole centre, world-aligned
            axes, shape (..., 6).

    Returns:
        Shape (..., 2), relative to the sole centre along world x, y; NaN where :math:`f_z \le 0`
        or the wrench is not finite.

    Raises:
        InvalidInput: If the last axis is not of length 6.
    """
    w = np.asarray(wrench, dtype=float)
    if w.ndim == 0 or w.shape[-1] != 6:
        raise InvalidInput("wrench", f"shape {w.shape}; expected (..., 6)")
    fz = w[..., 2]
    ok = np.isfinite(w).all(axis=-1) & (fz > 0)
    safe = np.where(ok, fz, 1.0)
    cop = np.stack([-w[..., 4] / safe, w[..., 3] / safe], axis=-1)
    cop[~ok] = np.nan
    return cop


def pyramid_tangential(wrench: ArrayLike, facets: int) -> NDArray[np.float64]:
    r"""The pyramid's tangential measure :math:`\max_k(c_k f_x + s_k f_y)/\cos(\pi/N)` [N].

    The engine's friction rows (:func:`quadruped_dyn.contact.contact_inequalities`) hold exactly
    when this is :math:`\le \mu f_z`.

    Args:
        wrench: Wrenches [N, N·m], shape (..., 6), world-aligned axes.
        facets: Facets N of the inscribed pyramid, >= 3.

    Returns:
        Shape (...,).

    Raises:
        InvalidInput: On fewer than 3 facets or a last axis not of length 6.
    """
    if isinstance(facets, bool) or int(facets) != facets or facets < 3:
        raise InvalidInput("facets", f"{facets!r}; need an integer >= 3")
    w = np.asarray(wrench, dtype=float)
    if w.ndim == 0 or w.shape[-1] != 6:
        raise InvalidInput("wrench", f"shape {w.shape}; expected (..., 6)")
    ang = 2.0 * np.pi * np.arange(int(facets)) / int(facets)
    proj = w[..., 0, None] * np.cos(ang) + w[..., 1, None] * np.sin(ang)
    bound: NDArray[np.float64] = proj.max(axis=-1) / np.cos(np.pi / int(facets))
    return bound


def contact_series(trajectory: Trajectory) -> ContactSeries:
    """The contact quantities that :func:`contact_figure` draws.

    Args:
        trajectory: A trajectory whose ``meta`` holds ``legs``, ``mu``, ``friction_facets``,
            ``contact_model`` and ``sole`` (every planned trajectory does).

    Raises:
        InvalidInput: Not a trajectory, or a sole contact model without a sole in its meta.
    """
    _check_trajectory(trajectory)
    meta = trajectory.meta
    legs, mu, facets, model = tuple(meta.legs), meta.mu, meta.friction_facets, meta.contact_model
    sole = (float(meta.sole[0]), float(meta.sole[1])) if meta.sole else None
    has_cop = 3 in CONTACT_COMPONENTS[model]
    if has_cop and sole is None:
        raise InvalidInput("trajectory", f"contact model {model!r} needs meta sole [hx, hy]")
    w = trajectory.wrench
    cop = centre_of_pressure(w)
    cop[~trajectory.contact] = np.nan
    if not has_cop:
        cop[:] = np.nan
    return ContactSeries(
        t=trajectory.t,
        legs=legs,
        stance=trajectory.contact,
        fz=w[..., 2].copy(),
        ft=np.hypot(w[..., 0], w[..., 1]),
        ft_pyramid=pyramid_tangential(w, facets),
        friction_bound=cone_bound(mu, w[..., 2]),
        cop=cop,
        feasible=trajectory.feasible,
        mu=mu,
        facets=int(facets),
        sole=sole if has_cop else None,
        has_cop=has_cop,
    )


def joint_groups(robot: Robot) -> tuple[JointGroup, ...]:
    """The rows of the torque figure: the j-th joint of every leg chain, then joints of no leg.

    The rows of :func:`quadruped_dyn.robot.joint_rows` (also the actuator sizing's groups): a row
    is named by what its joints' names share after the leg prefix (the text up to the first
    ``_``: ``FR_hip_roll`` and ``HL_hip_roll`` give ``hip_roll``), else ``joint j``.

    Args:
        robot: The robot.
    """
    if not isinstance(robot, Robot):
        raise InvalidInput("robot", f"{type(robot).__name__}; expected a quadruped_dyn Robot")
    depth = max(len(chain) for chain in robot.leg_joints.values())  # the leg rows come first
    return tuple(
        JointGroup(name, names, robot.legs if i < depth else ("",) * len(robot.legs))
        for i, (name, names) in enumerate(joint_rows(robot))
    )


def stance_intervals(t: ArrayLike, stance: ArrayLike) -> list[tuple[float, float]]:
    """Time intervals [s] of the runs of stance samples, edges midway between samples.

    Args:
        t: Sample times [s], shape (N,), increasing.
        stance: Stance flags, shape (N,).

    Returns:
        ``(start, end)`` per run; the first and last edges are the first and last sample times.
    """
    t = np.asarray(t, dtype=float)
    s = np.asarray(stance, dtype=bool)
    if t.shape != s.shape or t.ndim != 1:
        raise InvalidInput("stance", f"shape {s.shape}; expected {t.shape} like t")
    if t.size == 0:
        return []
    edges = np.concatenate([[t[0]], 0.5 * (t[1:] + t[:-1]), [t[-1]]])
    d = np.diff(np.concatenate([[0], s.astype(int), [0]]))
    starts, ends = np.flatnonzero(d == 1), np.flatnonzero(d == -1)
    return [(float(edges[a]), float(edges[b])) for a, b in zip(starts, ends, strict=True)]


# ---- checks --------------------------------------------------------------------------------------


def _check_trajectory(trajectory: object) -> None:
    if not isinstance(trajectory, Trajectory):
        raise InvalidInput(
            "trajectory", f"{type(trajectory).__name__}; expected a quadruped_dyn Trajectory"
        )


def _check_pair(trajectory: Trajectory, robot: Robot) -> None:
    _check_trajectory(trajectory)
    if not isinstance(robot, Robot):
        raise InvalidInput("robot", f"{type(robot).__name__}; expected a quadruped_dyn Robot")
    joints = tuple(trajectory.meta.actuated_joints)
    if joints != robot.actuated_joints or trajectory.u.shape[1] != robot.k:
        raise InvalidInput(
            "robot",
            f"{robot.name} has actuated joints {list(robot.actuated_joints)}, the trajectory "
            f"{list(joints)}: plot a trajectory with the robot it was planned for",
        )
    legs = tuple(trajectory.meta.legs)
    if legs != robot.legs:
        raise InvalidInput("robot", f"{robot.name} has legs {robot.legs}, the trajectory {legs}")


def check_png_path(path: str | Path) -> Path:
    """Check that a PNG figure can be written at ``path``.

    Args:
        path: A file name ending in ``.png`` in an existing folder.

    Returns:
        The path as a :class:`~pathlib.Path`.

    Raises:
        InvalidInput: Not a ``.png`` name, an existing directory, or a missing folder.
    """
    path = Path(path)
    if path.suffix.lower() != ".png":
        raise InvalidInput("path", f"{path}: figures are written as .png files")
    if path.is_dir():
        raise InvalidInput("path", f"{path} is a directory; give a .png file name")
    if not path.parent.is_dir():
        raise InvalidInput("path", f"{path}: folder {path.parent} does not exist")
    return path


def check_directory(directory: str | Path) -> Path:
    """Check that figures can be written into ``directory`` (it may not exist yet).

    Args:
        directory: A folder, existing or whose parent exists.

    Returns:
        The directory as a :class:`~pathlib.Path` (not created).

    Raises:
        InvalidInput: The path is a file, or neither it nor its parent folder exists.
    """
    directory = Path(directory)
    if directory.exists() and not directory.is_dir():
        raise InvalidInput("directory", f"{directory} is a file, not a folder for figures")
    if not directory.exists() and not directory.parent.is_dir():
        raise InvalidInput(
            "directory", f"{directory}: its parent folder {directory.parent} does not exist"
        )
    return directory


# ---- drawing -------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Margins:
    """A fixed figure layout [inches]: the margins around a grid of panels and the gaps between.

    Attributes:
        left: Left of the first column (its tick labels and two-line y label).
        right: Right of the last column.
        top: Above the first row (the figure title and the panels' titles).
        bottom: Below the last row (tick labels, x label and the legend below the panels).
        wspace: Between columns (tick labels, and y labels where every column has one).
        hspace: Between rows (the panels' titles).
    """

    left: float = 0.8
    right: float = 0.2
    top: float = 0.6
    bottom: float = 0.55
    wspace: float = 0.5
    hspace: float = 0.35


def grid_figure(
    size: tuple[float, float], nrows: int, ncols: int, margins: Margins, *, sharex: bool = True
) -> tuple[Figure, NDArray[np.object_]]:
    """A figure of ``nrows`` x ``ncols`` panels in a layout fixed in inches (no layout engine).

    A layout engine (constrained layout) measures every tick label and title at each save, which
    was about 40 % of the walk figures' time; the labels these figures carry have a known size
    (10 pt ticks, 9-10 pt titles), so margins fixed in inches hold them at any grid size.

    Args:
        size: Figure (width, height) [inches].
        nrows: Rows of panels.
        ncols: Columns of panels.
        margins: The margins and gaps [inches].
        sharex: Whether the panels share their x axis.

    Returns:
        ``(figure, axes)``, the axes of shape (nrows, ncols).
    """
    w, h = size
    m = margins
    panel_w = (w - m.left - m.right - (ncols - 1) * m.wspace) / ncols
    panel_h = (h - m.top - m.bottom - (nrows - 1) * m.hspace) / nrows
    fig = Figure(figsize=size)
    axes = fig.subplots(
        nrows,
        ncols,
        sharex=sharex,
        squeeze=False,
        gridspec_kw={
            "left": m.left / w,
            "right": 1.0 - m.right / w,
            "top": 1.0 - m.top / h,
            "bottom": m.bottom / h,
            "wspace": m.wspace / panel_w,
            "hspace": m.hspace / panel_h,
        },
    )
    return fig, axes


def panel_title(ax: Axes, text: str, **kwargs: Any) -> None:
    """Set a panel's title at a fixed height: 1.0 in axes coordinates plus matplotlib's pad.

    An automatically placed title (matplotlib's default) is lifted at each draw over the
    axis above the panel and over the y axis' offset text, which measures every tick label of
    the panel's y axis once more; these panels have their x ticks below and no offset text
    (tests/test_plots.py checks), so the title lands where the automatic one would (the same
    bytes) for about a third less drawing time of a 20-panel figure.

    Args:
        ax: The panel.
        text: The title.
        **kwargs: Text properties (e.g. ``fontsize``), as :meth:`~matplotlib.axes.Axes.set_title`.
    """
    ax.set_title(text, y=1.0, **kwargs)


def _walk_label(trajectory: Trajectory, robot: Robot) -> str:
    m = trajectory.meta
    return (
        f"{robot.name}, {m.gait}, T = {m.period:g} s, S = {m.stride:g} m, "
        f"{m.solver} solver, {m.objective} objective"
    )


def _span(values: NDArray[np.float64], bound: float) -> tuple[float, float]:
    """Symmetric axis limits showing ``±bound`` and every finite value."""
    finite = np.abs(values[np.isfinite(values)])
    top = max(bound, 1.05 * float(finite.max())) if finite.size else bound
    return -top, top


def _shade(ax: Axes, t: NDArray[np.float64], stance: NDArray[np.bool_]) -> None:
    for a, b in stance_intervals(t, stance):
        ax.axvspan(a, b, color=_STANCE_COLOR, zorder=0, lw=0)


def _legend(fig: Figure, curves: list[tuple[str, str, str]], infeasible: bool) -> None:
    """One legend below the panels: the curves' styles, stance shading and infeasible marks."""
    from matplotlib.artist import Artist
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    handles: list[Artist] = [Line2D([], [], ls=ls, color=c, label=text) for ls, c, text in curves]
    handles.append(Patch(color=_STANCE_COLOR, label="stance"))
    if infeasible:
        handles.append(
            Line2D([], [], ls="", marker="x", color=_INFEASIBLE_COLOR, label="infeasible sample")
        )
    fig.legend(
        handles=handles,
        loc="lower center",
        bbox_to_anchor=(0.5, 0.0),
        bbox_transform=fig.transFigure,
        ncols=len(handles) if fig.get_figwidth() >= _WIDE_FIGURE else -(-len(handles) // 2),
        fontsize=8,
    )


def _mark_infeasible(ax: Axes, t: NDArray[np.float64], feasible: NDArray[np.bool_]) -> None:
    bad = ~feasible
    if bad.any():
        ax.plot(
            t[bad],
            np.zeros(int(bad.sum())),
            "x",
            color=_INFEASIBLE_COLOR,
            ms=4,
            gid="infeasible",
            label="infeasible sample",
        )


def _share_row_y(
    row: NDArray[np.object_],
    group: JointGroup,
    u: NDArray[np.float64],
    index: dict[str, int],
    limits: dict[str, float],
) -> bool:
    """One torque scale for a row of leg joints whose every joint has a torque limit.

    The row's panels share their y axis, symmetric, holding every panel's ± 1.15 limit and
    torques (:func:`_span`), so only the row's first panel needs y tick labels. A row of joints
    of no leg, or one with a joint without limit, keeps a scale per panel.

    Returns:
        Whether the row shares its y axis.
    """
    shown = [(ax, joint) for ax, joint in zip(row, group.joints, strict=True) if joint]
    lims = [limits[joint] for _, joint in shown]
    if not shown or not all(group.legs) or not all(np.isfinite(x) and x > 0 for x in lims):
        return False
    top = max(_span(u[:, index[joint]], 1.15 * limits[joint])[1] for _, joint in shown)
    first = shown[0][0]
    for ax, _ in shown[1:]:
        ax.sharey(first)
    first.set_ylim(-top, top)
    return True


def torque_figure(trajectory: Trajectory, robot: Robot) -> tuple[Figure, str]:
    """The joint-torque figure of a walk (module docstring) and its caption; not saved.

    Args:
        trajectory: The walk; ``u`` in the order of ``robot.actuated_joints``.
        robot: The robot it was planned for (torque limits, leg chains).

    Returns:
        ``(figure, caption)``. Curves: ``gid`` ``"u:<joint>"`` (t, u), ``"limit+:<joint>"`` and
        ``"limit-:<joint>"`` (the ± limit lines), ``"infeasible"`` (crosses at u = 0).

    Raises:
        InvalidInput: Not a trajectory or a robot, or a trajectory of another robot.
    """
    _check_pair(trajectory, robot)
    groups = joint_groups(robot)
    ncols = len(robot.legs)
    # an inner row whose next row is empty carries its own t axis: room for its labels
    inner_x = any(not groups[r + 1].joints[c] for r in range(len(groups) - 1) for c in range(ncols))
    fig, axes = grid_figure(
        (3.2 * ncols, 2.1 * len(groups) + 0.8),
        len(groups),
        ncols,
        Margins(left=0.95, top=0.6, bottom=0.8, wspace=0.55, hspace=0.8 if inner_x else 0.35),
    )
    t, feasible = trajectory.t, trajectory.feasible
    index = {name: i for i, name in enumerate(robot.actuated_joints)}
    limits = {joint: float(robot.torque_limits[i]) for joint, i in index.items()}
    unlimited: list[str] = []
    for r, group in enumerate(groups):
        shared = _share_row_y(axes[r], group, trajectory.u, index, limits)
        for c, joint in enumerate(group.joints):
            ax = axes[r, c]
            if not joint:
                ax.set_visible(False)
                continue
            i = index[joint]
            lim = limits[joint]
            if group.legs[c]:
                _shade(ax, t, trajectory.contact[:, robot.leg_index(group.legs[c])])
            ax.plot(t, trajectory.u[:, i], "-", color="tab:blue", lw=1.2, gid=f"u:{joint}")
            _mark_infeasible(ax, t, feasible)
            if np.isfinite(lim) and lim > 0:  # a URDF without effort has no limit to draw
                ax.axhline(lim, color=_BOUND_COLOR, ls="--", lw=1, gid=f"limit+:{joint}")
                ax.axhline(-lim, color=_BOUND_COLOR, ls="--", lw=1, gid=f"limit-:{joint}")
                if not shared:
                    ax.set_ylim(*_span(trajectory.u[:, i], 1.15 * lim))
            else:
                unlimited.append(joint)
            panel_title(ax, joint, fontsize=9)
            ax.grid(True, alpha=0.3)
            if c == 0 or not group.joints[c - 1]:
                ax.set_ylabel(f"{group.name}\nu [N·m]")
            elif shared:
                ax.tick_params(labelleft=False)  # the row's scale is labelled on its left
            if r == len(groups) - 1 or not groups[r + 1].joints[c]:
                ax.set_xlabel("t [s]")
                ax.tick_params(labelbottom=True)
    _legend(
        fig,
        [("-", "tab:blue", "torque u"), ("--", _BOUND_COLOR, "± torque limit (URDF effort)")],
        bool((~feasible).any()),
    )
    n_bad = int((~feasible).sum())
    fig.suptitle(f"Joint torques: {_walk_label(trajectory, robot)}")
    caption = (
        f"Joint torques u [N·m] against time t [s] of the walk ({_walk_label(trajectory, robot)}): "
        f"one row per joint of the leg chain ({', '.join(g.name for g in groups)}), one column "
        f"per leg ({', '.join(robot.legs)}). Dashed red lines: ± the joint's torque limit (URDF "
        "effort); grey: stance phases of the leg. "
        + (f"No torque limit in the URDF for {', '.join(unlimited)}. " if unlimited else "")
        + (
            f"Red crosses at u = 0: the {n_bad} of {trajectory.n_samples} infeasible samples, "
            "which have no valid torque (gaps in the curves)."
            if n_bad
            else f"All {trajectory.n_samples} samples are feasible."
        )
    )
    return fig, caption


def contact_figure(trajectory: Trajectory, robot: Robot) -> tuple[Figure, str]:
    """The contact-wrench figure of a walk (module docstring) and its caption; not saved.

    Kept in one piece: one figure whose grid of axes (one row per leg, one column per condition) is
    filled in one pass; the lines per axis are the plot itself.

    Columns: normal force, friction, and for sole models the centre of pressure along x and y.

    Args:
        trajectory: The walk.
        robot: The robot it was planned for.

    Returns:
        ``(figure, caption)``. Curves by ``gid`` (``<leg>`` a leg name): ``"fz:<leg>"``,
        ``"ft:<leg>"`` (cone), ``"ft_pyramid:<leg>"``, ``"mu_fz:<leg>"`` (the bound),
        ``"cop_x:<leg>"``, ``"cop_y:<leg>"`` and the bound lines ``"hx+:<leg>"``, ``"hx-:<leg>"``,
        ``"hy+:<leg>"``, ``"hy-:<leg>"``, ``"infeasible"``.

    Raises:
        InvalidInput: Not a trajectory or a robot, a trajectory of another robot, or missing meta.
    """
    _check_pair(trajectory, robot)
    cs = contact_series(trajectory)
    ncols = 4 if cs.has_cop else 2
    width = 3.4 * ncols
    fig, axes = grid_figure(
        (width, 2.2 * len(cs.legs) + 0.8),
        len(cs.legs),
        ncols,
        Margins(left=0.95, top=0.6, bottom=0.8 if width >= _WIDE_FIGURE else 1.0, wspace=0.85),
    )
    t = cs.t
    for r, leg in enumerate(cs.legs):
        stance = cs.stance[:, r]
        for ax in axes[r]:
            _shade(ax, t, stance)
            ax.grid(True, alpha=0.3)
        ax = axes[r, 0]
        ax.plot(t, cs.fz[:, r], "-", color="tab:blue", lw=1.2, gid=f"fz:{leg}")
        ax.axhline(0.0, color=_BOUND_COLOR, ls="--", lw=1, gid=f"fz_min:{leg}")
        _mark_infeasible(ax, t, cs.feasible)
        ax.set_ylabel(f"{leg}\nf_z [N]")
        ax = axes[r, 1]
        ax.plot(t, cs.friction_bound[:, r], "--", color=_BOUND_COLOR, lw=1, gid=f"mu_fz:{leg}")
        ax.plot(t, cs.ft_pyramid[:, r], "-", color="tab:orange", lw=1, gid=f"ft_pyramid:{leg}")
        ax.plot(t, cs.ft[:, r], "-", color="tab:blue", lw=1.2, gid=f"ft:{leg}")
        _mark_infeasible(ax, t, cs.feasible)
        ax.set_ylabel("tangential [N]")
        if cs.has_cop:
            assert cs.sole is not None
            for k, (name, h) in enumerate((("x", cs.sole[0]), ("y", cs.sole[1]))):
                ax = axes[r, 2 + k]
                ax.plot(t, cs.cop[:, r, k], "-", color="tab:blue", lw=1.2, gid=f"cop_{name}:{leg}")
                hname = f"h{name}"
                ax.axhline(h, color=_BOUND_COLOR, ls="--", lw=1, gid=f"{hname}+:{leg}")
                ax.axhline(-h, color=_BOUND_COLOR, ls="--", lw=1, gid=f"{hname}-:{leg}")
                _mark_infeasible(ax, t, cs.feasible)
                ax.set_ylim(*_span(cs.cop[:, r, k], 1.3 * h))
                ax.set_ylabel(f"CoP {name} [m]")
    titles = ["normal force f_z ≥ 0", f"|f_t| ≤ μ f_z (μ = {cs.mu:g})"]
    if cs.has_cop:
        assert cs.sole is not None
        titles += [
            f"CoP x = -m_y/f_z, |x| ≤ h_x = {cs.sole[0]:g} m",
            f"CoP y = m_x/f_z, |y| ≤ h_y = {cs.sole[1]:g} m",
        ]
    for ax, title in zip(axes[0], titles, strict=True):
        panel_title(ax, title, fontsize=9)
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    _legend(
        fig,
        [
            ("-", "tab:blue", "force (f_z, |f_t| of the cone, CoP)"),
            ("-", "tab:orange", f"pyramid measure, N = {cs.facets}"),
            ("--", _BOUND_COLOR, "bound (0, μ f_z, ± sole half-length)"),
        ],
        bool((~cs.feasible).any()),
    )
    label = _walk_label(trajectory, robot)
    fig.suptitle(f"Contact forces: {label}", fontsize=12 if width >= _WIDE_FIGURE else 9)
    n_bad = int((~cs.feasible).sum())
    caption = (
        f"Floor wrench on each foot against its bounds ({label}), one row per leg, against time "
        "t [s]; grey: stance phases. Normal force f_z [N] with the bound f_z ≥ 0 (b.1). "
        f"Friction (b.2, μ = {cs.mu:g}): the tangential force |f_t| = sqrt(f_x² + f_y²) [N] "
        f"(Coulomb cone) and the measure of the solver's inscribed pyramid of {cs.facets} facets, "
        f"max_k(cos(2πk/N) f_x + sin(2πk/N) f_y) / cos(π/N) [N], both bounded by μ f_z "
        "(dashed). "
    )
    if cs.has_cop:
        assert cs.sole is not None
        caption += (
            "Centre of pressure relative to the sole centre, world axes, in stance only: "
            f"x = -m_y/f_z and y = m_x/f_z [m] against the sole half-lengths ± h_x = "
            f"{cs.sole[0]:g} m and ± h_y = {cs.sole[1]:g} m (dashed). "
        )
    else:
        caption += "Point feet carry no moment: no centre-of-pressure panel. "
    caption += (
        f"Red crosses at 0: the {n_bad} infeasible samples (no valid wrench)."
        if n_bad
        else f"All {trajectory.n_samples} samples are feasible."
    )
    return fig, caption


def save_png(fig: Figure, path: Path, *, dpi: float = DPI) -> Path:
    """Write the figure as PNG atomically (a full disk leaves no half-written file).

    ``savefig`` of a figure with a layout engine draws it twice: a pass with rendering disabled
    that runs the layout, then the drawing. The engine is run here once at the saving
    resolution and the figure saved with it off: the same bytes (tests/test_plots.py), one
    drawing pass less (~15 % of the walk figures' time).

    Args:
        fig: The figure.
        path: The ``.png`` file.
        dpi: Resolution [dots per inch], :data:`DPI` unless given.

    Returns:
        ``path``.
    """
    engine = fig.get_layout_engine()
    if engine is not None:
        fig.set_dpi(dpi)
        engine.execute(fig)
        fig.set_layout_engine("none")
    try:
        atomic_write(path, lambda fh: fig.savefig(fh, format="png", dpi=dpi, metadata=NO_METADATA))
    finally:
        if engine is not None:
            fig.set_layout_engine(engine)
    return path


def plot_torques(trajectory: Trajectory, robot: Robot, path: str | Path) -> WalkFigure:
    """Draw :func:`torque_figure` into a PNG file.

    Args:
        trajectory: The walk.
        robot: The robot it was planned for.
        path: The ``.png`` file to write; its folder must exist.

    Raises:
        InvalidInput: Bad trajectory or robot, not a ``.png`` path, or a missing folder.
    """
    path = check_png_path(path)
    fig, caption = torque_figure(trajectory, robot)
    return WalkFigure(save_png(fig, path), caption)


def plot_contact(trajectory: Trajectory, robot: Robot, path: str | Path) -> WalkFigure:
    """Draw :func:`contact_figure` into a PNG file.

    Args:
        trajectory: The walk.
        robot: The robot it was planned for.
        path: The ``.png`` file to write; its folder must exist.

    Raises:
        InvalidInput: Bad trajectory or robot, not a ``.png`` path, or a missing folder.
    """
    path = check_png_path(path)
    fig, caption = contact_figure(trajectory, robot)
    return WalkFigure(save_png(fig, path), caption)


#: Figures of :func:`walk_figures`: name -> (file name, drawing function).
WALK_FIGURES = {
    "torques": ("torques.png", plot_torques),
    "contact": ("contact.png", plot_contact),
}


def walk_figures(
    trajectory: Trajectory, robot: Robot, directory: str | Path
) -> dict[str, WalkFigure]:
    """Every figure of a walk, as PNG files in ``directory`` (created if its parent exists).

    Args:
        trajectory: The walk.
        robot: The robot it was planned for.
        directory: The output folder.

    Returns:
        Name (``"torques"``, ``"contact"``) -> the figure's path and caption.

    Raises:
        InvalidInput: Bad trajectory or robot, or a directory that is a file or whose parent
            does not exist.
    """
    _check_pair(trajectory, robot)
    directory = check_directory(directory)
    directory.mkdir(exist_ok=True)
    return {
        name: draw(trajectory, robot, directory / filename)
        for name, (filename, draw) in WALK_FIGURES.items()
    }
